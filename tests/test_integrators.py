"""Integrators: measured convergence orders, energy behaviour, stiff stability, and the safety nets."""

import dataclasses
import math

import numpy as np
import pytest
import taichi as ti

import engine
from engine import Burst, Emitter, ParticleKind, Point, Scene
from engine.app.discovery import load_scene, preset_names
from engine.build.stability import resolve_substeps
from engine.report import problems, stability
from engine.report.sweep import energy_drift, measured_order, rounding_floor, sweep
from engine.sim.integrate import INTEGRATORS
from engine.sim.springs import SpringLayer, cloth_grid

EXPECTED = {"forward-euler": 1, "symplectic-euler": 1, "velocity-verlet": 2, "rk4": 4, "backward-euler": 1}


@pytest.mark.parametrize("make", [problems.drag_fall, problems.damped_oscillator, problems.kepler])
def test_measured_orders_of_convergence(make):
    """Orders (1, 1, 2, 4, 1) within 0.2 in float32, fitted by the report's rule (engine.report.sweep).
    RK4 reaches float32 rounding within two or three steps of the sweep: where fewer than three points
    are left above it there is no fit, and the errors must then be on the rounding floor. On the
    e = 0.6 orbit it reaches rounding while its error still falls faster than the asymptotic h^4
    (periapsis is resolved late), so its fit is only bounded below there (tests/test_precision.py
    holds every order to 0.2 in float64)."""
    problem = make()
    runs = sweep(problem, repeats=1, budget=0, timed_copy_steps=0)  # the fewest copies, no long timing runs
    for name, expected in EXPECTED.items():
        mine = [r for r in runs if r.integrator == name]
        order = measured_order(mine, problem.scale)
        if order is None and name == "rk4":
            assert min(r.error for r in mine) <= rounding_floor(mine[0], problem.scale)
            continue
        assert order is not None, name
        if problem.name == "kepler" and name == "rk4":
            assert order > expected - 0.2, name
        else:
            assert abs(order - expected) <= 0.2, (name, order)


def test_symplectic_methods_keep_the_oscillator_energy_bounded_forward_euler_grows():
    """10^5 steps at omega h = 0.1. Symplectic Euler conserves a modified energy,
    so the true energy swings by at most about omega h / 2 = 5 % and does not
    drift; Verlet's swing is (omega h)^2 / 4 = 0.25 %. Forward Euler multiplies
    the energy by 1 + (omega h)^2 every step: over 200 steps (while the swing
    stays small enough for the spring to be linear) by 1.01^200."""
    oscillator = problems.damped_oscillator(zeta=0.0, name="undamped")
    end, worst, _half = energy_drift(oscillator.build, 100_000, 0.01, "symplectic-euler")
    assert worst < 0.055 and end < 0.055
    end, worst, _half = energy_drift(oscillator.build, 100_000, 0.01, "velocity-verlet")
    assert worst < 0.003
    end, _worst, _half = energy_drift(oscillator.build, 200, 0.01, "forward-euler")
    assert end == pytest.approx(1.01**200 - 1, rel=0.02)
    verdicts = dict(stability.stability_table(["forward-euler"]))
    assert verdicts["spring k = 1e+03 N/m, m = 0.01 kg, dt = 1/1200 s"]["forward-euler"] in ("unstable", "NaN")


@pytest.mark.parametrize("name", ["symplectic-euler", "velocity-verlet"])
def test_symplectic_energy_error_has_no_secular_growth_over_a_million_steps(name):
    """10^6 steps at omega h = 0.1 in one launch each 2 % of the way: the largest energy error of the whole
    run is the largest of its first half (to 5 %, room for sampling a bounded oscillation at other
    phases); float32 rounding alone walks the energy by about sqrt(1e6) 6e-8 = 6e-5, far below that."""
    oscillator = problems.damped_oscillator(zeta=0.0, name="undamped")
    _end, worst, first_half = energy_drift(oscillator.build, 1_000_000, 0.01, name)
    assert first_half > 0 and worst <= 1.05 * first_half


def test_a_particle_at_1e5_m_s_never_tunnels_through_a_plane():
    """4 km a step toward a plane 1 m away: every method's collision puts it back on the free side."""
    case = next(c for c in stability.cases() if c.check == "plane")
    for name in INTEGRATORS:
        assert stability.classify(case, name) == "stays above", name


def test_a_rope_of_k_1e7_at_24_fps_is_stable_with_the_substeps_auto_chooses():
    """k = 1e7 N/m on 21 nodes of 24 g: omega_max is near 2 sqrt(k/m) = 4e4 rad/s, so symplectic Euler
    needs omega dt < 2, that is at least (1/24) 4e4 / 2 = 850 substeps a frame; auto takes them
    (with its safety factor) and the rope stays stable."""
    verdict, substeps = stability.stiff_rope("symplectic-euler")
    assert verdict == "stable"
    assert substeps >= (1 / 24) * 2 * math.sqrt(1e7 / (0.5 / 21)) / 2 * 0.99


def test_the_eccentric_orbit_keeps_its_energy_under_the_symplectic_methods():
    """e = 0.95 at 20000 steps a period, both runs ending at periapsis, where the swing of a symplectic
    method's energy error is largest: after 100 periods velocity Verlet's error is no more than twice
    that after 10 (a secular drift would make it ten times); forward Euler gains energy every step and
    ends unbound or far above it."""
    verlet_10, _phase = stability.eccentric_orbit("velocity-verlet", periods=10)
    verlet_100, _phase = stability.eccentric_orbit("velocity-verlet", periods=100)
    assert 0 < verlet_100 <= 2 * verlet_10
    euler, _phase = stability.eccentric_orbit("forward-euler")
    assert not math.isfinite(euler) or euler > 10 * verlet_100


def test_largest_stable_step_matches_the_theory():
    for name, theory in (("symplectic-euler", 2.0), ("velocity-verlet", 2.0), ("rk4", 2 * math.sqrt(2))):
        # The bisection's criterion admits the bounded swing up to 1 % below the limit.
        assert stability.largest_stable_dt(name, omega=10.0) * 10.0 == pytest.approx(theory, rel=0.01)
    assert stability.largest_stable_dt("backward-euler") == math.inf
    assert stability.largest_stable_dt("forward-euler") is None


def test_backward_euler_cloth_k_1e6_at_60_fps_energy_never_rises():
    sheet = cloth_grid("node", (0, 1, 0), (1, 0, 0), (0, 0, 1), 12, 12, 0.2, SpringLayer(1e6, 10.0),
                       SpringLayer(1e6, 10.0), SpringLayer(1e5, 1.0))
    corners = [0, 11]
    system = engine.System(sheet.positions, masses=sheet.masses, springs=sheet.springs, stiffness=sheet.stiffness,
                           damping=sheet.damping, gravity=(0, -9.81, 0), pinned=corners,
                           integrator="backward-euler", dt=1 / 60)
    # omega dt is about 700 here: every explicit method explodes at once.
    energies = [system.energy()]
    for _ in range(60):
        system.advance(1)
        energies.append(system.energy())
    assert np.isfinite(system.positions()).all()
    # One linearised Newton step per substep (Baraff-Witkin) is exact for
    # linear springs; the sheet's sag is geometrically nonlinear, so a step may
    # leave its springs a little more stretched than the linear model says and
    # the energy can tick up by a few percent. What must hold is that it never
    # grows: its envelope over successive blocks of 10 steps falls.
    blocks = np.array(energies[1:]).reshape(6, 10).max(axis=1)
    assert (np.diff(blocks) < 0).all()
    assert max(energies) < 1.1 * energies[0] and energies[-1] < energies[0]
    assert system.positions()[:, 1].min() < 0.99, "it moved: hanging from two corners"


@pytest.mark.parametrize("name", INTEGRATORS)
def test_every_integrator_runs_free_particles_too(name):
    """Free flight in the particle stage: second-order and higher methods are
    exact under constant gravity; first-order ones carry g h t / 2."""
    kind = ParticleKind("p")
    scene = Scene(name="flight", description="", kinds=(kind,), capacity=4, substeps=4, fps=30.0,
                  emitters=(Emitter("p", shape=Point((0.0, 0.0, 0.0)), velocity=(1.0, 5.0, 0.0),
                                    bursts=(Burst(0.0, 1),)),))
    world = engine.build(scene, 16, 9, integrator=name)
    world.lifecycle.run(0, 0.0, world.frame_dt)
    for _ in range(30):
        world.free_motion.advance(0.0)
    t, h = 1.0, scene.dt
    y = world.pool.position.to_numpy()[0, 1]
    exact = 5.0 * t - 0.5 * 9.81 * t * t
    lag = 0.5 * 9.81 * h * t
    if INTEGRATORS[name]().order >= 2:
        assert y == pytest.approx(exact, abs=1e-4)
    elif name == "forward-euler":
        assert y == pytest.approx(exact + lag, abs=1e-4)  # x uses v_n: higher by g h t / 2
    else:
        assert y == pytest.approx(exact - lag, abs=1e-4)  # x uses v_{n+1}: lower by g h t / 2


@pytest.mark.parametrize("name", INTEGRATORS)
def test_network_solvers_allocate_the_scratch_they_declare(name):
    """Each integrator's network solver owns its scratch and declares its bytes per node
    and per spring, which the memory estimate reads before anything is built: the
    fields it holds of node and of spring length add up to exactly that (the springs
    are damped, so velocity Verlet holds its predictor too)."""
    sheet = cloth_grid("node", (0, 0, 0), (1, 0, 0), (0, 0, 1), 5, 7, 0.1, SpringLayer(100.0, 0.1))
    system = engine.System(sheet.positions, masses=sheet.masses, springs=sheet.springs, stiffness=sheet.stiffness,
                           damping=sheet.damping, integrator=name)
    solver = system.stage.solver
    nodes, springs = system.stage.node_count, system.stage.spring_count
    owned = [value for value in vars(solver).values() if isinstance(value, ti.Field)]

    def bytes_per(count):
        return sum(f.to_numpy().nbytes // count for f in owned if f.shape[:1] == (count,))

    assert (nodes, springs) == (35, 58)
    assert bytes_per(nodes) == solver.scratch_bytes(1, 0)
    assert bytes_per(springs) == solver.scratch_bytes(0, 1)


@pytest.mark.parametrize("name", [n for n in preset_names() if load_scene(n).networks])
def test_presets_stay_finite_at_24_fps_with_stiffness_raised_tenfold(name):
    """Automatic substeps keep even ten times stiffer springs inside the explicit bound (the
    presets with spring networks: in the others there is no stiffness to raise)."""
    scene = load_scene(name)
    networks = tuple(dataclasses.replace(n, stiffness=n.stiffness * 10) for n in scene.networks)
    scene = resolve_substeps(dataclasses.replace(scene, fps=24.0, networks=networks), "symplectic-euler")
    world = engine.build(scene, 16, 9)
    for _ in range(36):  # 1.5 s
        world.step()
    assert world.stats()["nonfinite"] == 0
    assert np.isfinite(world.pool.position.to_numpy()[world.pool.live_mask()]).all()


def test_an_unstable_run_is_caught_counted_and_never_drawn():
    """Forward Euler on a stiff rope at far too few substeps: the state blows up.
    Non-finite nodes are culled and counted, the health monitor flags the
    runaway, and the frame still renders (culled nodes are not drawn)."""
    from engine.render.looks import Hidden, Tube
    from engine.sim.health import Health
    from engine.sim.springs import Pin, rope

    cord = rope("cord", (0, 2, 0), (1, 2, 0), 20, 0.2, SpringLayer(1e5, 0.0), pins=(Pin((0,)),),
                look=Tube(radius=0.02))
    scene = Scene(name="unstable", description="", kinds=(ParticleKind("cord", look=Hidden()),), emitters=(),
                  networks=(cord,), capacity=cord.node_count, fps=30.0, substeps=2)
    world = engine.build(scene, 32, 18, integrator="forward-euler")
    health = Health()
    for _ in range(30):
        world.step()
        health.sample(world)
    assert world.stats()["nonfinite"] > 0 or health.runaway
    image = world.render()
    assert image.shape == (18, 32, 3)
    assert "non-finite" in health.line(world.stats()["nonfinite"])


def test_too_few_substeps_are_refused_with_the_bound(capsys):
    from engine.app.cli import main

    assert main(["render", "cloth", "--substeps", "4", "--frames", "1"]) == 2
    err = capsys.readouterr().err
    assert "stability bound" in err and "--substeps auto" in err and err.count("\n") == 1
