"""Running the whole report and writing its CSV, summary and plots.

The sweep runs in both precisions. A Taichi program holds one float type
(:mod:`engine.sim.precision`), so the report starts Taichi again for each
through the ``start`` it is given (the CLI's :func:`engine.init`): float64
first, so that the stiff chain's converged reference is float64 for both;
then float32, the engine's default, in which the energy drift, the
stability table, the extreme cases and the gravitation section run, as
scenes render (over the drift's 10^6 steps float32's rounding walks the
energy by about 1e-4 of itself, far below the symplectic methods' bounded
swing). Starting again in the one process keeps one report, one log and one
set of results; a subprocess would pay Taichi's start-up and the imports
again and hand its results back through a file.
"""

import math
import os
import time
from pathlib import Path

from engine.report import gravitation, stability
from engine.report import problems as catalogue
from engine.report.sweep import (
    ASYMPTOTIC_CEILING,
    COPY_STEPS,
    FIT_MIN_POINTS,
    RATIO_TOLERANCE,
    ROUNDING_MARGIN,
    TIMED_COPY_STEPS,
    asymptotic_points,
    energy_drift,
    measured_order,
    rounding_floor,
    sweep,
    usable,
)
from engine.sim import precision as precision_of
from engine.sim.integrate import INTEGRATORS

#: The order the theory gives each method (what the summary compares against).
EXPECTED_ORDER = {"forward-euler": 1, "symplectic-euler": 1, "velocity-verlet": 2, "rk4": 4, "backward-euler": 1}
#: A measured order this close to the theory's agrees with it.
ORDER_TOLERANCE = 0.2
#: The sweep's precisions, in the order they run.
PRECISIONS = ("f64", "f32")
#: The methods whose energy error must stay bounded.
SYMPLECTIC = ("symplectic-euler", "velocity-verlet")
#: Steps of the energy-drift runs on the undamped oscillator.
DRIFT_STEPS = 1_000_000


def _atomic_write(path: Path, text: str) -> None:
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def _plot(problem, runs, path: Path) -> None:
    # matplotlib is the report extra's: imported here so the engine runs without it.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11.0, 4.6), dpi=100)
    FigureCanvasAgg(figure)
    by_time, by_work = figure.subplots(1, 2, sharey=True)
    for index, name in enumerate(INTEGRATORS):
        for precision, style in (("f64", "-"), ("f32", "--")):
            # Diverged runs (error above 10x the problem's size) would only stretch the axis.
            mine = sorted((r for r in runs if r.integrator == name and r.precision == precision
                           and 0 < r.error < 10 * problem.scale), key=lambda r: r.dt, reverse=True)
            if not mine:
                continue
            colour = f"C{index}"
            for axes, x in ((by_time, [r.seconds_per_copy_step * r.steps * 1e6 for r in mine]),
                            (by_work, [r.force_evaluations for r in mine])):
                axes.loglog(x, [r.error for r in mine], style, color=colour, linewidth=1.2,
                            label=f"{name} {precision}" if axes is by_time else None)
                fitted = [(xi, r.error) for xi, r in zip(x, mine) if r.in_fit]
                others = [(xi, r.error) for xi, r in zip(x, mine) if not r.in_fit]
                if fitted:
                    axes.loglog(*zip(*fitted), "o", color=colour, markersize=4)
                if others:
                    axes.loglog(*zip(*others), "o", color=colour, markersize=4, markerfacecolor="none")
    by_time.set_xlabel("time of one copy's run [us]: time per copy-step x steps (one thread, launch floor apart)")
    by_work.set_xlabel("force evaluations per copy")
    by_time.set_ylabel("error at the final time [m]")
    for axes in (by_time, by_work):
        axes.axhline(1e-12 * problem.scale, color="grey", linewidth=0.6, linestyle=":")
        axes.grid(True, which="both", alpha=0.3)
    by_time.legend(fontsize=6, ncol=2)
    figure.suptitle(f"{problem.description}. Solid: float64, dashed: float32; filled points: the order fit; "
                    "dotted: 1e-12 of the size", fontsize=8)
    figure.tight_layout()
    temporary = path.with_name(path.name + ".tmp.png")
    figure.savefig(temporary)
    os.replace(temporary, path)


def write_gravitation(out: Path, quick: bool = False, log=print) -> list[str]:
    """The gravitation section alone: ``gravitation.csv`` and ``gravitation.png`` into ``out``;
    returns its Markdown lines (which :func:`write_report` puts into the summary)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = gravitation.measure(gravitation.QUICK_SIZES if quick else gravitation.SIZES, log=log)
    _atomic_write(out / "gravitation.csv", "\n".join(gravitation.csv_rows(runs)) + "\n")
    gravitation.plot(runs, out / "gravitation.png")
    return gravitation.section(runs)


def write_report(out: Path, quick: bool = False, log=print, start=None, precisions=PRECISIONS) -> dict:
    """Run every problem in each precision, then the drift, stability and gravitation studies;
    write the files into ``out``.

    Args:
        start: ``start(precision)`` starts Taichi in ``"f32"`` or ``"f64"``
            (:func:`engine.init`); ``None`` runs everything in the precision
            running now (``precisions`` is then ignored).
        precisions: the sweep's precisions, in order; the sections after the
            sweep run in the last.

    Returns:
        The measured orders ``{(problem, precision): {integrator: order or None}}``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    begun = time.perf_counter()
    say = log
    log = lambda line: say(f"{line} ({time.perf_counter() - begun:.0f} s)")  # noqa: E731
    if start is None:
        precisions = (precision_of.current(),)
    problems = catalogue.all_problems()
    all_runs, orders = [], {}
    for precision in precisions:
        if start is not None:
            start(precision)
        log(f"report: sweep in {precision}")
        runs = _sweep_problems(problems, quick, log)
        all_runs += runs
        for problem in problems:
            orders[problem.name, precision] = {
                name: measured_order([r for r in runs if r.problem == problem.name and r.integrator == name],
                                     problem.scale) for name in INTEGRATORS}
    for problem in problems:
        _plot(problem, [r for r in all_runs if r.problem == problem.name], out / f"{problem.name}.png")
    _write_runs(all_runs, out / "runs.csv")
    log(f"report: energy drift in {precision_of.current()}")
    drift = (precision_of.current(), _energy_drifts())
    log(f"report: stability in {precision_of.current()}")
    stability_lines = _stability_section(quick)
    gravitation_lines = write_gravitation(out, quick, log)

    lines = ["# Integrator report", "",
             f"Generated by `ember report{' --quick' if quick else ''}` in {time.perf_counter() - begun:.0f} s. "
             "Errors are measured at the final time against the exact solution (or a converged float64 "
             f"reference), in {' and '.join(precisions)}. Time is the method's: every run steps many independent "
             "copies of its problem (the same start, copy c displaced by c nm) all its steps in one launch on one "
             "thread; the time per copy-step is the median run's time less the launch floor, over copies and "
             "steps, and the plots put the error against that times the steps (the time one copy takes to the "
             "final time) and against force evaluations.", ""]
    lines += _floor_section(all_runs, precisions)
    lines += _order_section(problems, orders, all_runs, precisions)
    lines += _drift_section(*drift) + stability_lines + gravitation_lines
    _atomic_write(out / "summary.md", "\n".join(lines))
    log(f"report: wrote {out}/runs.csv, gravitation.csv, summary.md and {len(problems) + 1} plots")
    return orders


def _sweep_problems(problems, quick: bool, log) -> list:
    """Every problem's sweep; ``quick``: one timed run a point (else three) of a quarter of the work."""
    share = 4 if quick else 1
    runs = []
    for problem in problems:
        log(f"report: {problem.name}")
        runs += sweep(problem, repeats=1 if quick else 3, budget=COPY_STEPS // share,
                      timed_copy_steps=TIMED_COPY_STEPS // share)
    return runs


def _write_runs(runs, path: Path) -> None:
    rows = ["problem,integrator,precision,dt,steps,copies,force_evaluations,error,seconds,"
            "seconds_per_copy_step,in_fit"]
    rows += [f"{r.problem},{r.integrator},{r.precision},{r.dt:.6g},{r.steps},{r.copies},{r.force_evaluations},"
             f"{r.error:.6g},{r.seconds:.6g},{r.seconds_per_copy_step:.6g},{int(r.in_fit)}" for r in runs]
    _atomic_write(path, "\n".join(rows) + "\n")


def _energy_drifts() -> dict:
    """``{integrator: ((end, largest, first half's largest) on the undamped oscillator, (end, largest, ...)
    on the e = 0.6 orbit)}``."""
    def oscillator(integrator, dt):  # m = 1 kg, k = 100 N/m, from 0.1 m out: the damped oscillator at zeta = 0
        return stability.pinned_pair(integrator, 100.0, dt, (1.0, 1.0), 1.1)

    def orbit(integrator, dt):  # e = 0.6 from periapsis, G M = 1, a = 1 (catalogue.kepler)
        return stability.orbit(integrator, [0.4, 0.0, 0.0], [0.0, 2.0, 0.0], dt)

    return {name: (energy_drift(oscillator, DRIFT_STEPS, 0.01, name),  # omega dt = 0.1
                   energy_drift(orbit, 10 * 2000, 2.0 * math.pi / 2000, name))  # 10 periods
            for name in INTEGRATORS}


def _median(values):
    values = sorted(values)
    return values[len(values) // 2] if values else math.nan


def _floor_section(runs, precisions) -> list[str]:
    lines = ["## Launch floor and the method's time", "",
             "Launch floor: the median wall time of a launch of the stepping kernel that takes no step, measured "
             "on each sweep's own system (median over its step sizes). A run pays it once "
             "for all its copies and steps, and the time per copy-step has it subtracted. Per copy-step: "
             "the median over the problem's step sizes (one thread). The copies of a sweep share "
             f"{COPY_STEPS:,} copy-steps (a quarter with --quick) over all its step sizes.", "",
             "| problem | copies | integrator | " + " | ".join(f"floor {p} [us] | per copy-step {p} [ns]"
                                                         for p in precisions) + " |",
             "|---|---|---|" + "---|---|" * len(precisions)]
    for problem in dict.fromkeys(r.problem for r in runs):
        for name in INTEGRATORS:
            cells, copies = [], ""
            for precision in precisions:
                mine = [r for r in runs if r.problem == problem and r.integrator == name and r.precision == precision]
                copies = str(mine[0].copies) if mine else copies
                cells += [f"{_median(r.floor for r in mine) * 1e6:.0f}",
                          f"{_median(r.seconds_per_copy_step for r in mine) * 1e9:.0f}"]
            lines.append(f"| {problem} | {copies} | {name} | " + " | ".join(cells) + " |")
    return lines + [""]


def _fit_text(order, runs, scale: float, expected: int) -> str:
    """One cell: the order, the steps it was fitted over, and a mark where it misses the theory."""
    chosen = asymptotic_points(runs, scale)
    if order is None:
        finite = [r for r in runs if math.isfinite(r.error)]
        if finite and all(r.error <= rounding_floor(r, scale) for r in finite):
            return "exact (rounding only)"
        return f"no fit ({sum(usable(r, scale) for r in runs)} usable points)"
    steps = sorted(r.steps for r in chosen)
    mark = "" if abs(order - expected) <= ORDER_TOLERANCE else " **(off)**"
    return f"{order:.2f}{mark} (N = {steps[0]}-{steps[-1]}, {len(steps)} pts)"


def _why_off(problem, name: str, precision: str, orders: dict, runs) -> str:
    """A sentence on an order that misses the theory's or has no fit (where the method is not exact), else ''."""
    order, expected = orders[problem.name, precision][name], EXPECTED_ORDER[name]
    mine = sorted((r for r in runs if r.problem == problem.name and r.integrator == name and r.precision == precision),
                  key=lambda r: r.dt)
    finite = [r for r in mine if math.isfinite(r.error)]
    if order is not None and abs(order - expected) <= ORDER_TOLERANCE:
        return ""
    if order is None and finite and all(r.error <= rounding_floor(r, problem.scale) for r in finite):
        return ""
    floored = [r.steps for r in mine if math.isfinite(r.error) and r.error <= rounding_floor(r, problem.scale)]
    text = f"{problem.name}, {name}, {precision}: "
    text += "no fit" if order is None else f"{order:.2f} against {expected}"
    if floored:
        text += (f"; from N = {min(floored)} steps the error is on the {precision} rounding floor, so only the "
                 "coarse, not yet asymptotic steps are left")
    others = [p for (problem_name, p) in orders if problem_name == problem.name and p != precision]
    for other in others:
        theirs = orders[problem.name, other][name]
        if theirs is not None:
            text += f"; in {other} the same method measures {theirs:.2f}"
    return text + "."


def _order_section(problems, orders: dict, runs, precisions) -> list[str]:
    lines = ["## Measured order of convergence", "",
             "The rule: a point is usable if its error is finite, below "
             f"{ASYMPTOTIC_CEILING:g} of the problem's size and above the rounding floor "
             f"{ROUNDING_MARGIN:g} sqrt(N) eps size of its precision. From the finest usable point the range "
             "grows toward coarser steps while each new local slope log(e1/e2)/log(h1/h2) is within "
             f"{RATIO_TOLERANCE:.0%} of the range's first (finest) slope; the order is the least-squares slope "
             "over that range "
             f"(at least {FIT_MIN_POINTS} points). Each cell gives the step counts N of the points used "
             f"(runs.csv: in_fit); **(off)** marks an order more than {ORDER_TOLERANCE} from the theory's.", "",
             "| problem | precision | " + " | ".join(INTEGRATORS) + " |", "|---|---|" + "---|" * len(INTEGRATORS)]
    for problem in problems:
        for precision in precisions:
            cells = []
            for name in INTEGRATORS:
                mine = [r for r in runs if r.problem == problem.name and r.integrator == name
                        and r.precision == precision]
                cells.append(_fit_text(orders[problem.name, precision][name], mine, problem.scale,
                                       EXPECTED_ORDER[name]))
            lines.append(f"| {problem.name} | {precision} | " + " | ".join(cells) + " |")
    notes = [_why_off(problem, name, precision, orders, runs) for problem in problems for precision in precisions
             for name in INTEGRATORS]
    notes = [note for note in notes if note]
    if notes:
        lines += ["", "Why an order is off or missing:", ""] + [f"- {note}" for note in notes]
    return lines + ["", "Expected: " + ", ".join(f"{n} {o}" for n, o in EXPECTED_ORDER.items())
                    + ". \"exact\": the method is exact on the problem (free flight for second order and up), "
                    "so all its errors are rounding.", ""]


def _drift_section(precision: str, drift: dict) -> list[str]:
    lines = ["## Energy drift", "",
             f"In {precision}. Relative energy change |E - E0| / E0 at the end, the largest during the run, and the "
             f"largest over its first half: the undamped oscillator over {DRIFT_STEPS:.0e} steps at "
             "omega dt = 0.1, and the e = 0.6 Kepler orbit over 10 periods at 2000 steps a period. A bounded "
             "drift (symplectic methods) has the run's largest equal to the first half's: no secular growth.", "",
             "| integrator | oscillator: end (largest; first half) | orbit: end (largest; first half) | "
             "oscillator bounded (symplectic methods) |", "|---|---|---|---|"]
    for name in INTEGRATORS:
        (o_end, o_max, o_half), (k_end, k_max, k_half) = drift[name]
        bounded = ("yes" if math.isfinite(o_max) and o_max <= 1.05 * o_half else "no") if name in SYMPLECTIC else ""
        lines.append(f"| {name} | {o_end:.3g} ({o_max:.3g}; {o_half:.3g}) | {k_end:.3g} ({k_max:.3g}; "
                     f"{k_half:.3g}) | {bounded} |")
    return lines + [""]


def _stability_section(quick: bool) -> list[str]:
    """Measure the stability table, the extreme cases, the largest stable steps and forward Euler's
    growth; their Markdown."""
    table = stability.stability_table()
    largest = {name: stability.largest_stable_dt(name) for name in INTEGRATORS}
    growth = stability.forward_euler_growth()
    lines = ["## Stability on stiff and extreme cases", "",
             "| case | " + " | ".join(INTEGRATORS) + " |", "|---|" + "---|" * len(INTEGRATORS)]
    for case, verdicts in table:
        lines.append(f"| {case} | " + " | ".join(verdicts[n] for n in INTEGRATORS) + " |")
    steps_per_period = 20_000
    orbit = {name: stability.eccentric_orbit(name, steps_per_period=steps_per_period) for name in INTEGRATORS}
    lines.append("| orbit e = 0.95, 100 periods at " f"{steps_per_period} steps a period: energy drift, phase drift "
                 "[rad] | " + " | ".join("NaN" if math.isnan(orbit[n][0]) else "unbound" if math.isinf(orbit[n][0])
                                        else f"{orbit[n][0]:.2g}, {orbit[n][1]:+.2g}" for n in INTEGRATORS) + " |")
    rope = {name: stability.stiff_rope(name) for name in INTEGRATORS}
    lines.append("| rope k = 1e7 N/m, 24 fps, --substeps auto, 2 s: verdict (substeps a frame) | "
                 + " | ".join(f"{rope[n][0]} ({rope[n][1]})" for n in INTEGRATORS) + " |")
    lines += ["", "## Largest stable step, undamped spring (omega = 10 rad/s), by bisection", "",
              "| integrator | measured omega dt | theory |", "|---|---|---|"]
    for name in INTEGRATORS:
        measured = largest[name]
        theory = stability.THEORY[name]
        text = ("none" if measured is None else "unbounded (stable at dt = 100 s)" if measured == math.inf
                else f"{measured * 10.0:.4f}")
        theory_text = ("none (energy grows by (omega dt)^2 a step)" if theory is None
                       else "unbounded" if theory == math.inf else f"{theory:.4f}")
        lines.append(f"| {name} | {text} | {theory_text} |")
    return lines + ["", f"Forward Euler's measured energy growth per step at omega dt = 0.1: {growth:.5f} "
                    "(theory: 0.01).", ""]
