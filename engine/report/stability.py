"""Stability on stiff and extreme cases, and the largest stable step found by bisection.

A run is *NaN* if any state went non-finite; *unstable* if its energy keeps
growing (the largest energy of its second half exceeds :data:`GROWTH` times
the largest of its first quarter) or ever reaches :data:`RUNAWAY` times the
start, or, where only drag acts, if a speed grows or a velocity reverses;
*stable* otherwise. A particle fired into a plane *tunnels* if it is ever
found on the far side of it.

The extreme cases beside the table: an orbit of e = 0.95 over 100 periods
(:func:`eccentric_orbit`: energy and phase drift), a rope of k = 1e7 N/m at
24 fps with the substeps ``--substeps auto`` chooses (:func:`stiff_rope`).
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine.build.stability import resolve_substeps
from engine.build.system import System
from engine.build.world import World
from engine.render.looks import Hidden
from engine.report.problems import mean_anomaly
from engine.scene.spec import ParticleKind, Scene
from engine.sim.collide import Plane
from engine.sim.forces import Attractor
from engine.sim.health import RUNAWAY
from engine.sim.integrate import INTEGRATORS
from engine.sim.springs import Pin, SpringLayer, rope

#: Growth of the energy's envelope that counts as instability.
GROWTH = 10.0


@dataclass
class Case:
    name: str
    build: object  # build(integrator) -> System
    steps: int
    check: str = "energy"  # "drag": the speed must never grow and never reverse; "plane": never below y = 0


#: Compiled systems re-used across cases: {(shape, integrator): System}, for one Taichi program.
_systems: dict = {}


def _reused(shape: str, integrator: str) -> System:
    """The compiled system of ``shape`` for ``integrator`` (a build compiles for seconds; setting a new
    start, stiffness, springs and dt does not): "pinned pair", a mass on a spring to a fixed point;
    "free pair", two particles on a damped spring; "orbit", a body about a fixed attractor."""
    program = ti.lang.impl.get_runtime().prog
    if _systems.get("program") is not program:
        _systems.clear()
        _systems["program"] = program
    key = (shape, integrator)
    if key not in _systems:
        if shape == "pinned pair":
            system = System([[0, 0, 0], [1.05, 0, 0]], masses=[1.0, 0.01], springs=[[0, 1]], rest_lengths=[1.0],
                            stiffness=100.0, pinned=[0], integrator=integrator, dt=1e-3)
        elif shape == "free pair":  # damped, so that every method compiles its velocity-dependent path
            system = System([[0, 0, 0], [1.05, 0, 0]], masses=[1.0, 0.01], springs=[[0, 1]], rest_lengths=[1.0],
                            stiffness=100.0, damping=0.05, integrator=integrator, dt=1e-3)
        else:
            system = System([[1.0, 0, 0]], [[0, 1.0, 0]], masses=1.0, attractors=(Attractor((0, 0, 0), 1.0),),
                            integrator=integrator, dt=1e-3)
        _systems[key] = system
    return _systems[key]


def pinned_pair(integrator: str, k: float, dt: float, masses=(1.0, 0.01), x=1.05) -> System:
    """A mass on a spring of k [N/m] and rest length 1 m to a fixed point, stretched to ``x`` [m], at rest."""
    system = _reused("pinned pair", integrator)
    system.set_stiffness(k)
    system.dt = dt
    system.set_start([[0, 0, 0], [x, 0, 0]], np.zeros((2, 3)), np.asarray(masses, float))
    return system


def free_pair(integrator: str, positions, masses, k: float, rest: float, damping: float, dt: float) -> System:
    """Two free particles on one spring, at rest."""
    system = _reused("free pair", integrator)
    system.set_stiffness(k)
    system.set_springs(rest_lengths=[rest], damping=[damping])
    system.dt = dt
    system.set_start(np.asarray(positions, float), np.zeros((2, 3)), np.asarray(masses, float))
    return system


def orbit(integrator: str, position, velocity, dt: float) -> System:
    """One body about an attractor of G M = 1 at the origin."""
    system = _reused("orbit", integrator)
    system.dt = dt
    system.set_start([position], [velocity])
    return system


def _spring(k: float, dt: float, m: float = 0.01):
    return lambda integrator: pinned_pair(integrator, k, dt, (1.0, m))


def cases() -> list[Case]:
    out = []
    for dt, label in ((1 / 24, "1/24 s"), (1 / 1200, "1/1200 s")):
        for k in (1e2, 1e3, 1e4, 1e5, 1e6, 1e7):
            out.append(Case(f"spring k = {k:.0e} N/m, m = 0.01 kg, dt = {label}", _spring(k, dt), 240))
    for ratio, label in ((1e-6, "1e6 (1 kg and 1 mg"), (1e-9, "1e9 (1 kg and 1 ug")):
        out.append(Case(f"mass ratio {label} on k = 100 N/m), dt = 1/1200 s",
                        lambda integrator, ratio=ratio: free_pair(integrator, [[0, 0, 0], [1.05, 0, 0]],
                                                                  [1.0, ratio], 100.0, 1.0, 0.0, 1 / 1200), 240))
    out.append(Case("particle at 1e5 m/s into the plane y = 0 from 1 m, dt = 1/24 s (moves 4 km a step)",
                    lambda integrator: System([[0, 1, 0]], [[0, -1e5, 0]], masses=1.0,
                                              planes=(Plane(elasticity=0.5, friction=0.0),),
                                              integrator=integrator, dt=1 / 24), 48, check="plane"))
    out.append(Case("speed 1e4 m/s through drag (k |v| dt = 4e3), dt = 1/24 s",
                    lambda integrator: System([[0, 0, 0]], [[1e4, 0, 0]], masses=1e-3, drag=1e-2,
                                              integrator=integrator, dt=1 / 24), 48, check="drag"))
    out.append(Case("coincident particles on a spring of rest length 0.1 m, dt = 1/240 s",
                    lambda integrator: free_pair(integrator, [[0, 0, 0], [0, 0, 0]], [0.01, 0.01], 1e3, 0.1, 0.0,
                                                 1 / 240), 240))
    out.append(Case("zero-length spring (rest 0) between particles 0.1 m apart, dt = 1/240 s",
                    lambda integrator: free_pair(integrator, [[0, 0, 0], [0.1, 0, 0]], [0.01, 0.01], 1e3, 0.0, 0.05,
                                                 1 / 240), 240))
    return out


def _energies(system: System, steps: int, samples: int = 16):
    """Energies at ``samples`` points through the run, or None if it went non-finite."""
    energies = []
    for _ in range(samples):
        system.advance(max(1, steps // samples))
        x, v = system.positions(), system.velocities()
        if not (np.isfinite(x).all() and np.isfinite(v).all()) or system.world.stats()["nonfinite"]:
            return None
        energies.append(abs(system.energy()))
    return energies


def _growing(e0: float, energies: list[float]) -> bool:
    quarter, half = len(energies) // 4, len(energies) // 2
    early = max(max(energies[:quarter]), abs(e0), 1e-30)
    return max(energies[half:]) > GROWTH * early or max(energies) > RUNAWAY * max(abs(e0), 1e-30)


def classify(case: Case, integrator: str) -> str:
    system = case.build(integrator)
    e0 = system.energy()
    if case.check == "plane":
        for _ in range(case.steps):
            system.advance(1)
            x = system.positions()
            if not np.isfinite(x).all():
                return "NaN"
            if x[0, 1] < 0.0:
                return "tunnels"
        return "stays above"
    if case.check == "drag":
        v0 = system.velocities()
        speed0 = np.linalg.norm(v0, axis=1).max()
        for _ in range(8):
            system.advance(case.steps // 8)
            v = system.velocities()
            if not np.isfinite(v).all():
                return "NaN"
            if np.linalg.norm(v, axis=1).max() > speed0 * (1 + 1e-6) or (v * v0).sum() < 0:
                return "unstable"
        return "stable"
    energies = _energies(system, case.steps)
    if energies is None:
        return "NaN"
    return "unstable" if _growing(e0, energies) else "stable"


def stability_table(integrators=None) -> list[tuple[str, dict[str, str]]]:
    names = list(integrators or INTEGRATORS)
    return [(case.name, {name: classify(case, name) for name in names}) for case in cases()]


def _stable_at(system: System, dt: float, steps: int = 2000) -> bool:
    system.dt = dt
    system.reset()
    e0 = system.energy()
    energies = _energies(system, steps)
    return energies is not None and not _growing(e0, energies)


def largest_stable_dt(integrator: str, omega: float = 10.0, ceiling: float = 100.0) -> float | None:
    """Bisection for the largest dt an undamped spring of frequency ω stays stable at.

    ``None`` for a method that is unstable at every dt (forward Euler; see
    :func:`forward_euler_growth`), ``math.inf`` if it is stable up to
    ``ceiling`` seconds (backward Euler).
    """
    if THEORY[integrator] is None:
        return None  # forward Euler: the energy grows by 1 + (omega dt)^2 at every step, at any dt
    low = 1e-3 / omega
    system = pinned_pair(integrator, omega**2, low, (1.0, 1.0), 1.1)
    if _stable_at(system, ceiling):
        return math.inf
    high = ceiling
    for _ in range(40):
        middle = math.sqrt(low * high)
        if _stable_at(system, middle):
            low = middle
        else:
            high = middle
        if high / low < 1.0005:
            break
    return low


#: The theory's bound on ω dt for an undamped spring (shared/NOTES.md).
THEORY = {"forward-euler": None, "symplectic-euler": 2.0, "velocity-verlet": 2.0, "rk4": 2.0 * math.sqrt(2.0),
          "backward-euler": math.inf}


def forward_euler_growth(omega_dt: float = 0.1, steps: int = 200) -> float:
    """Measured energy growth per step of forward Euler on an undamped spring (theory: (ω dt)²)."""
    system = pinned_pair("forward-euler", 100.0, omega_dt / 10.0, (1.0, 1.0), 1.1)
    e0 = system.energy()
    system.advance(steps)
    return (system.energy() / e0) ** (1.0 / steps) - 1.0


def eccentric_orbit(integrator: str, e: float = 0.95, periods: int = 100, steps_per_period: int = 20_000):
    """(relative energy drift |E − E₀| / |E₀|, phase drift [rad]) after ``periods`` periods of a Kepler
    orbit of eccentricity ``e`` (G M = 1, a = 1), from periapsis; the phase drift is the body's mean
    anomaly on its osculating ellipse against the exact one (0 again), wrapped to (−π, π]: the orbit's
    timing error times the mean motion, whatever its periapsis precessed. (nan, nan) where it blew up,
    (inf, nan) where it left on an unbound path."""
    a, gm = 1.0, 1.0
    r_p = a * (1.0 - e)
    period = 2.0 * math.pi
    dt = period / steps_per_period
    system = orbit(integrator, [r_p, 0.0, 0.0], [0.0, math.sqrt(gm * (1.0 + e) / r_p), 0.0], dt)
    e0 = system.energy()
    for _ in range(periods):
        system.advance_in_one_launch(steps_per_period)
    x, v = system.positions()[0], system.velocities()[0]
    if not (np.isfinite(x).all() and np.isfinite(v).all()):
        return math.nan, math.nan
    if system.energy() >= 0.0:
        return math.inf, math.nan
    exact = math.fmod(system.time, period) / period * 2.0 * math.pi  # mean motion 1 rad/s
    phase = (mean_anomaly(x, v, gm) - exact + math.pi) % (2.0 * math.pi) - math.pi
    return abs(system.energy() - e0) / abs(e0), phase


def stiff_rope(integrator: str, stiffness: float = 1e7, fps: float = 24.0, frames: int = 48):
    """(verdict, substeps a frame) of a 20-link rope of k = ``stiffness`` N/m (0.5 kg, one end pinned, hanging
    at 45 degrees) over ``frames`` frames at ``fps`` with the substeps ``--substeps auto`` chooses for
    ``integrator`` (:func:`engine.build.stability.resolve_substeps`)."""
    cord = rope("cord", start=(0.0, 2.0, 0.0), end=(0.7, 1.3, 0.0), segments=20, mass=0.5,
                stretch=SpringLayer(stiffness=stiffness, damping=1.0), pins=(Pin((0,)),), look=Hidden())
    scene = Scene(name="stiff_rope", description="", kinds=(ParticleKind("cord", look=Hidden()),), emitters=(),
                  networks=(cord,), capacity=cord.node_count, fps=fps, substeps=1)
    scene = resolve_substeps(scene, integrator, "auto")
    world = World(scene, 16, 9, integrator=integrator)
    stage = world.network_stage
    e0, energies = stage.energy(), []
    for _ in range(frames):
        world.step()
        energy = stage.energy()
        x = stage.node_positions()
        if not (math.isfinite(energy) and np.isfinite(x).all()) or world.stats()["nonfinite"]:
            return "NaN", scene.substeps
        energies.append(abs(energy))
    return ("unstable" if _growing(e0, energies) else "stable"), scene.substeps
