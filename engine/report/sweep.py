"""Sweeping an integrator over step sizes: error, the method's time, and the asymptotic order.

Timing measures the method, not the launches: each run steps ``copies``
independent copies of the problem (:class:`engine.System`, ``copies=``) all
its steps in one launch on one thread. The launch floor, the median time of
a launch that takes no step (:func:`launch_floor`), is measured on the same
system and subtracted, and the time plotted is per copy-step,
``(seconds − floor) / (copies · steps)``. One system (one compilation) serves
every step size of an integrator on a problem, so its copies are fixed: as
many as share :data:`COPY_STEPS` copy-steps over the whole sweep, within
[:data:`FEWEST_COPIES`, :data:`MOST_COPIES`]. A timed run takes at least
:data:`TIMED_COPY_STEPS` copy-steps at the run's step size (running past the
final time where the problem has fewer), so that the floor is a few percent
of it at most; the error comes from a run of exactly the problem's steps.

The error is that of the first copy, which starts exactly at the problem's
initial state.

Order fits (:func:`asymptotic_points`, the rule): a point can be used if its
error is finite, below :data:`ASYMPTOTIC_CEILING` of the problem's size (not
blown up or still far from converging) and above the rounding floor
``ROUNDING_MARGIN · √N · ε · scale`` of its precision (ε of float32 or
float64; N steps of rounding add like a random walk). From the finest usable
point the range grows toward coarser steps, one neighbour in the sweep at a
time, while each new local slope log(e₁/e₂) / log(h₁/h₂) is within
:data:`RATIO_TOLERANCE` (25 %) of the range's first (finest) slope; the order is the
least-squares slope of log error on log h over that range, fitted if it
holds at least :data:`FIT_MIN_POINTS` points.
"""

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

from engine.build.system import System
from engine.sim import precision
from engine.sim.integrate import INTEGRATORS

#: Errors below ROUNDING_MARGIN · √N · ε · scale are rounding, not truncation.
ROUNDING_MARGIN = 10.0
#: Errors above this times the scale are outside the asymptotic range.
ASYMPTOTIC_CEILING = 0.1
#: Successive local slopes of the fitted range agree within this fraction.
RATIO_TOLERANCE = 0.25
#: Fewest points a fitted order uses.
FIT_MIN_POINTS = 3
#: Copy-steps a timed run aims at, and the bounds on its copies.
COPY_STEPS, FEWEST_COPIES, MOST_COPIES = 400_000, 16, 4096
#: Fewest copy-steps of a timed run.
TIMED_COPY_STEPS = 100_000


@dataclass
class Run:
    problem: str
    integrator: str
    precision: str  # "f32" or "f64"
    dt: float
    steps: int
    force_evaluations: int  # per copy
    error: float
    seconds: float  # one launch of every copy's every timed step (median)
    copies: int
    floor: float  # the launch floor [s] on the same system
    timed_steps: int  # steps of the timed run (at least ``steps``)
    in_fit: bool = False

    @property
    def seconds_per_copy_step(self) -> float:
        """(seconds − floor) / (copies · timed_steps); at least 1 % of seconds / (copies · timed_steps),
        where noise would leave nothing above the floor."""
        return max(self.seconds - self.floor, 0.01 * self.seconds) / (self.copies * self.timed_steps)


def copies_for(steps, budget: int = COPY_STEPS) -> int:
    """Copies of a sweep over the step counts ``steps``: ``budget`` copy-steps in all, within
    [FEWEST_COPIES, MOST_COPIES]."""
    return int(min(MOST_COPIES, max(FEWEST_COPIES, budget // sum(steps))))


def timed_run(system: System, steps: int, repeats: int) -> float:
    """Median wall time [s] of ``repeats`` (at least one) one-launch runs of ``steps`` steps from the
    initial state (compiled already)."""
    times = []
    for _ in range(max(repeats, 1)):
        system.reset()
        system.sync()
        start = time.perf_counter()
        system.advance_in_one_launch(steps)
        system.sync()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def launch_floor(system: System, repeats: int = 21) -> float:
    """Median wall time [s] of a launch of ``system``'s stepping kernel that takes no step."""
    times = []
    for _ in range(repeats + 1):
        system.sync()
        start = time.perf_counter()
        system.stage.run_in_one_launch(system.time, system.dt, 0)
        system.sync()
        times.append(time.perf_counter() - start)
    return statistics.median(times[1:])


def sweep(problem, integrators=None, repeats: int = 3, points: int | None = None,
          budget: int = COPY_STEPS, timed_copy_steps: int = TIMED_COPY_STEPS) -> list[Run]:
    """Every integrator over the problem's step counts (the first ``points`` of them), in the
    running precision; the runs' ``in_fit`` marks the points of each order fit."""
    runs = []
    step_counts = problem.steps[:points]
    copies = copies_for(step_counts, budget)
    for name in integrators or INTEGRATORS:
        integrator = INTEGRATORS[name]()
        mine = []
        system = problem.build(name, problem.final_time / step_counts[0], copies)
        floor = None
        for steps in step_counts:
            system.dt = problem.final_time / steps
            system.reset()
            system.advance_in_one_launch(steps)  # the error's run; the first compiles
            error = problem.error(system)
            if floor is None:
                floor = launch_floor(system)
            seconds = timed_run(system, max(steps, -(-timed_copy_steps // copies)), repeats)
            timed_steps = system.steps
            if not math.isfinite(error) or not np.isfinite(system.positions()).all():
                error = math.inf
            evaluations = integrator.force_evaluations
            if name == "velocity-verlet":
                evaluations = 2 + int(system.stage.velocity_dependent)
            mine.append(Run(problem.name, name, precision.current(), system.dt, steps, evaluations * steps, error,
                            seconds, copies, floor, timed_steps))
        del system
        for run in asymptotic_points(mine, problem.scale):
            run.in_fit = True
        runs += mine
    return runs


def rounding_floor(run: Run, scale: float) -> float:
    """The error [m] that rounding alone reaches in ``run``'s steps and precision."""
    eps = float(np.finfo(np.float64 if run.precision == "f64" else np.float32).eps)
    return ROUNDING_MARGIN * math.sqrt(run.steps) * eps * scale


def usable(run: Run, scale: float) -> bool:
    """Finite, below the asymptotic ceiling and above the rounding floor."""
    return math.isfinite(run.error) and rounding_floor(run, scale) < run.error < ASYMPTOTIC_CEILING * scale


def local_slope(a: Run, b: Run) -> float:
    return math.log(a.error / b.error) / math.log(a.dt / b.dt)


def asymptotic_points(runs: list[Run], scale: float) -> list[Run]:
    """The points of the fit by the module's rule (fewer than FIT_MIN_POINTS: no fit, an empty list)."""
    ordered = sorted(runs, key=lambda r: r.dt)  # finest first
    start = next((i for i, r in enumerate(ordered) if usable(r, scale)), None)
    if start is None:
        return []
    chosen, finest = [ordered[start]], None
    for run in ordered[start + 1:]:
        if not usable(run, scale):
            break
        slope = local_slope(run, chosen[-1])
        if finest is not None and abs(slope - finest) > RATIO_TOLERANCE * abs(finest):
            break
        chosen.append(run)
        finest = slope if finest is None else finest
    return chosen if len(chosen) >= FIT_MIN_POINTS else []


def measured_order(runs: list[Run], scale: float = 1.0) -> float | None:
    """Least-squares slope of log(error) on log(dt) over :func:`asymptotic_points`; ``None`` without a fit."""
    chosen = asymptotic_points(runs, scale)
    if not chosen:
        return None
    return float(np.polyfit(np.log([r.dt for r in chosen]), np.log([r.error for r in chosen]), 1)[0])


def energy_drift(build, steps: int, dt: float, integrator: str, samples: int = 50) -> tuple[float, float, float]:
    """(final, largest, largest over the first half) relative energy change |E − E₀| / |E₀| over ``steps``
    steps, sampled ``samples`` times; a bounded, non-secular drift has the whole run's largest close to the
    first half's."""
    system = build(integrator, dt)
    e0 = system.energy()
    worst = first_half = 0.0
    chunk = max(1, steps // samples)
    done = 0
    while done < steps:
        system.advance_in_one_launch(min(chunk, steps - done))
        done += min(chunk, steps - done)
        energy = system.energy()
        if not math.isfinite(energy):
            return math.inf, math.inf, math.inf
        worst = max(worst, abs(energy - e0) / abs(e0))
        if done <= steps // 2:
            first_half = worst
    return abs(system.energy() - e0) / abs(e0), worst, first_half
