"""Test problems with known answers, for the integrator report.

Each problem builds a :class:`engine.System` for an integrator and a step,
runs to ``final_time`` and measures its error against the exact (or a
converged reference) solution. Closed forms:

- free flight: x(t) = x₀ + v₀ t + ½ g t² (seed, "Uniform Acceleration");
- vertical fall from rest with quadratic drag, v_t = √(m g / c) with
  c = ½ ρ c_d a: v(t) = −v_t tanh(g t / v_t),
  y(t) = y₀ − (v_t² / g) ln cosh(g t / v_t);
- damped oscillator, ω₀ = √(k/m), ζ = c / (2 m ω₀) < 1, ω_d = ω₀ √(1 − ζ²):
  x(t) = e^{−ζ ω₀ t} (x₀ cos ω_d t + (ζ ω₀ x₀ / ω_d) sin ω_d t) from rest;
- Kepler orbit (one body about a fixed mass, the two-body problem in its
  relative coordinate) of eccentricity e from periapsis: the position at t
  from Kepler's equation M = E − e sin E, solved by Newton's method;
- a stiff hanging chain: reference from RK4 at a step 16 times below the
  finest in the sweep (converged far below the errors measured).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from engine.build.system import System
from engine.sim.forces import Attractor


@dataclass
class Problem:
    """A problem: how to build it, how long to run, and how to measure the error."""

    name: str
    description: str
    final_time: float
    steps: tuple[int, ...]  # step counts of the sweep, coarse to fine
    build: object  # build(integrator, dt, copies=1) -> System
    error: object  # error(system) -> float [m]
    scale: float = 1.0  # the problem's size [m]: float32 rounds at about 1e-6 of it
    smooth: bool = True
    notes: dict = field(default_factory=dict)


def free_flight() -> Problem:
    x0, v0, g = np.array([[0.0, 1.0, 0.0]]), np.array([[3.0, 12.0, -1.0]]), np.array([0.0, -9.81, 0.0])
    t_end = 2.0

    def build(integrator, dt, copies=1):
        return System(x0, v0, masses=1.0, gravity=tuple(g), integrator=integrator, dt=dt, copies=copies)

    def error(system):
        exact = x0 + v0 * system.time + 0.5 * g * system.time**2
        return float(np.abs(system.positions() - exact).max())

    return Problem("free_flight", "free flight under gravity (exact: r0 + v0 t + g t^2 / 2)", t_end,
                   (25, 50, 100, 200, 400, 800), build, error, scale=25.0)


def drag_fall() -> Problem:
    m, c, g, y0 = 0.1, 0.02, 9.81, 0.0  # kg, kg/m, m/s^2, m: v_t = 7 m/s
    terminal = math.sqrt(m * g / c)
    t_end = 3.0

    def build(integrator, dt, copies=1):
        return System([[0.0, y0, 0.0]], masses=m, gravity=(0.0, -g, 0.0), drag=c, integrator=integrator, dt=dt,
                      copies=copies)

    def error(system):
        t = system.time
        y = y0 - terminal**2 / g * math.log(math.cosh(g * t / terminal))
        return float(abs(system.positions()[0, 1] - y))

    return Problem("drag_fall", "vertical fall with quadratic drag (exact: tanh and log cosh)", t_end,
                   (11, 16, 23, 32, 45, 64, 128, 256, 512), build, error, scale=20.0)


def damped_oscillator(zeta: float = 0.1, name: str = "damped_oscillator") -> Problem:
    m, k, x0 = 1.0, 100.0, 0.1
    omega = math.sqrt(k / m)
    c = 2.0 * zeta * m * omega
    t_end = 2.0

    def build(integrator, dt, copies=1):
        return System([[0.0, 0.0, 0.0], [1.0 + x0, 0.0, 0.0]], masses=[1.0, m], springs=[[0, 1]], rest_lengths=[1.0],
                      stiffness=k, damping=c, pinned=[0], integrator=integrator, dt=dt, copies=copies)

    wd = omega * math.sqrt(1.0 - zeta**2)

    def exact(t):
        decay = math.exp(-zeta * omega * t)
        x = decay * (x0 * math.cos(wd * t) + zeta * omega * x0 / wd * math.sin(wd * t))
        v = -decay * x0 * omega**2 / wd * math.sin(wd * t)
        return x, v

    def error(system):
        # The error of the whole state, |(dx, dv / omega)|: a phase error shows
        # in x or in v, so this does not dip when the error passes through zero.
        x, v = exact(system.time)
        dx = system.positions()[1, 0] - 1.0 - x
        dv = system.velocities()[1, 0] - v
        return float(math.hypot(dx, dv / omega))

    return Problem(name, f"damped harmonic oscillator, zeta = {zeta:g} (exact closed form)", t_end,
                   (20, 28, 40, 56, 80, 200, 800, 3200, 12800), build, error, scale=1.1,
                   notes={"omega": omega})


def kepler_state(t: float, a: float, e: float, gm: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity at time t of a Kepler orbit from periapsis on +x, moving along +y."""
    n = math.sqrt(gm / a**3)
    mean = math.fmod(n * t, 2.0 * math.pi)  # Newton's method below converges from pi for every e < 1 on [0, 2 pi)
    anomaly = mean if e < 0.8 else math.pi
    for _ in range(50):
        anomaly -= (anomaly - e * math.sin(anomaly) - mean) / (1.0 - e * math.cos(anomaly))
    b = a * math.sqrt(1.0 - e * e)
    rate = n / (1.0 - e * math.cos(anomaly))  # dE/dt
    position = np.array([a * (math.cos(anomaly) - e), b * math.sin(anomaly), 0.0])
    velocity = np.array([-a * math.sin(anomaly) * rate, b * math.cos(anomaly) * rate, 0.0])
    return position, velocity


def kepler(e: float = 0.6) -> Problem:
    a, gm = 1.0, 1.0
    period = 2.0 * math.pi * math.sqrt(a**3 / gm)
    r_p = a * (1.0 - e)
    v_p = math.sqrt(gm * (1.0 + e) / r_p)

    def build(integrator, dt, copies=1):
        return System([[r_p, 0.0, 0.0]], [[0.0, v_p, 0.0]], masses=1.0, attractors=(Attractor((0, 0, 0), gm),),
                      integrator=integrator, dt=dt, copies=copies)

    def error(system):
        # The whole state's error, velocity scaled by the mean motion (see damped_oscillator).
        x, v = kepler_state(system.time, a, e, gm)
        n = math.sqrt(gm / a**3)
        return float(math.sqrt(((system.positions()[0] - x) ** 2).sum() + ((system.velocities()[0] - v) ** 2).sum()
                               / n**2))

    # 0.7 of a period: past periapsis and apoapsis, where no symmetry cancels the error.
    return Problem("kepler", f"Kepler orbit, eccentricity {e:g}, 0.7 of a period (exact: Kepler's equation)",
                   0.7 * period, (50, 70, 100, 140, 200, 400, 800, 1600, 3200, 6400, 12800, 25600), build, error,
                   scale=1.6,
                   notes={"period": period, "energy": -gm / (2 * a), "angular_momentum": r_p * v_p})


def stiff_chain(nodes: int = 8) -> Problem:
    k, m, c, g = 1e4, 0.01, 0.05, 9.81  # N/m, kg, N s/m: omega = 1000 rad/s per link
    # Hanging straight down, every link stretched 5 %, released: it rings at its stiff modes.
    positions = np.array([[0.0, -0.105 * i, 0.0] for i in range(nodes)])
    pairs = np.array([[i, i + 1] for i in range(nodes - 1)])
    t_end = 0.05
    steps = (50, 100, 200, 400, 800, 1600, 3200, 6400, 12800, 25600)

    def build(integrator, dt, copies=1):
        return System(positions, masses=m, springs=pairs, rest_lengths=0.1, stiffness=k, damping=c,
                      gravity=(0.0, -g, 0.0), pinned=[0], integrator=integrator, dt=dt, copies=copies)

    reference = {}

    def error(system):
        if "x" not in reference:
            fine = build("rk4", t_end / (16 * steps[-1]))
            fine.advance(16 * steps[-1])
            reference["x"] = fine.positions()
        return float(np.abs(system.positions() - reference["x"]).max())

    return Problem("stiff_chain", f"stiff hanging chain, {nodes} nodes, k = 1e4 N/m (reference: converged RK4)",
                   t_end, steps, build, error, scale=0.8, smooth=False)


def all_problems() -> list[Problem]:
    return [free_flight(), drag_fall(), damped_oscillator(), kepler(), stiff_chain()]


def mean_anomaly(position, velocity, gm: float = 1.0) -> float:
    """Mean anomaly [rad] in [0, 2π) of the osculating ellipse of a state (position, velocity (3,)) about a
    fixed mass G M = ``gm``, measured from its own periapsis (so a precessing orbit keeps its timing)."""
    r, v = np.asarray(position, float), np.asarray(velocity, float)
    distance = np.linalg.norm(r)
    e_vector = ((v @ v - gm / distance) * r - (r @ v) * v) / gm
    e = np.linalg.norm(e_vector)
    cos_nu = np.clip(e_vector @ r / (e * distance), -1.0, 1.0)
    nu = math.acos(cos_nu) if r @ v >= 0 else 2.0 * math.pi - math.acos(cos_nu)
    anomaly = 2.0 * math.atan(math.sqrt((1.0 - e) / (1.0 + e)) * math.tan(nu / 2.0))
    return (anomaly - e * math.sin(anomaly)) % (2.0 * math.pi)
