"""The float precision: ``engine.init(precision="f64")`` steps every stage in float64, the memory
estimate counts its 8-byte floats, and a checkpoint of one precision is refused by the other.

Taichi holds one ``default_fp`` a program, so the tests that need both start Taichi again
(``engine.init``); the next test file gets a fresh float32 program from ``conftest.py``.
"""

import dataclasses
import math

import numpy as np
import pytest
import taichi as ti

import engine
from engine.app import cli
from engine.app.discovery import load_scene
from engine.build import checkpoint
from engine.build.memory import estimate_bytes
from engine.build.world import World
from engine.errors import EmberError
from engine.report import problems
from engine.report.sweep import asymptotic_points, measured_order, sweep
from engine.report.write import EXPECTED_ORDER, ORDER_TOLERANCE
from engine.sim import precision
from engine.sim.fields import itemsize

#: Rounding floor of a float32 run: each step rounds the state at eps32 of its size and N steps add
#: like a random walk; ten times that is what rounding alone can reach (engine.report.sweep).
ROUNDING_MARGIN = 10.0


def _start(precision_name: str) -> None:
    engine.init("cpu", precision=precision_name)


@pytest.fixture(autouse=True, scope="module")
def back_to_float32():
    yield
    _start("f32")


def test_unknown_precision_is_one_line():
    with pytest.raises(EmberError, match="unknown precision 'f16'; choose f32 or f64"):
        engine.init("cpu", precision="f16")


def test_render_refuses_an_unknown_precision(capsys):
    assert cli.main(["render", "rope", "--precision", "f16"]) == 2
    assert "invalid choice: 'f16'" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["f32", "f64"])
def test_fields_and_kernels_follow_the_precision(name):
    _start(name)
    assert precision.current() == name
    assert itemsize(float) == {"f32": 4, "f64": 8}[name]
    oscillator = problems.damped_oscillator()
    system = oscillator.build("rk4", oscillator.final_time / 3200)
    assert system.precision == name
    assert system.world.pool.position.dtype == precision.PRECISIONS[name]
    assert system.stage.spring_k.dtype == precision.PRECISIONS[name]
    with pytest.raises(EmberError, match="needs engine.init"):
        problems.System([[0.0, 0.0, 0.0]], precision="f64" if name == "f32" else "f32")


@pytest.mark.parametrize("name", ["f32", "f64"])
def test_rk4_reaches_its_truncation_error_in_float64_and_the_rounding_floor_in_float32(name):
    """The damped oscillator (omega = 10 rad/s, x0 = 0.1 m) over 2 s at 3200 RK4 steps."""
    _start(name)
    oscillator = problems.damped_oscillator()
    steps = 3200
    system = oscillator.build("rk4", oscillator.final_time / steps)
    system.advance(steps)
    error = oscillator.error(system)
    h = oscillator.notes["omega"] * oscillator.final_time / steps  # omega dt = 0.00625
    # RK4's local error on x'' = -omega^2 x is (omega dt)^5 / 120 of the amplitude a step; over N steps
    # at most N times that: 2.6e-11 m here. Ten times that allows for the damping term's share.
    truncation = 10.0 * steps * h**5 / 120.0 * 0.1
    rounding = ROUNDING_MARGIN * math.sqrt(steps) * np.finfo(np.float32).eps * oscillator.scale  # 7.4e-5 m
    if name == "f64":
        assert error < truncation
    else:
        assert truncation < error < rounding  # float32 stops on its rounding, far above the truncation


@pytest.mark.parametrize("name", ["f32", "f64"])
def test_the_memory_estimate_counts_the_floats_of_the_precision(name):
    """Whatever grows with capacity and image size agrees to the byte (as tests/test_memory.py in
    float32), and the float64 pool takes twice the float bytes of the float32 one."""
    _start(name)
    scene = load_scene("rope")
    grown = dataclasses.replace(scene, capacity=scene.capacity + 1000)
    small, large = World(scene, 64, 36), World(grown, 97, 55)
    allocated = large.arena.allocated_bytes - small.arena.allocated_bytes
    assert allocated == estimate_bytes(grown, 97, 55) - estimate_bytes(scene, 64, 36)
    position_bytes = small.pool.attributes["position"].bytes
    assert position_bytes == 3 * {"f32": 4, "f64": 8}[name]


def test_a_checkpoint_records_its_precision_and_the_other_refuses_it():
    _start("f64")
    scene = load_scene("rope")
    world = World(scene, 48, 27)
    for _ in range(3):
        world.step()
    saved = checkpoint.to_bytes(world)
    again = World(scene, 48, 27)
    checkpoint.restore_bytes(again, saved)  # the same precision continues
    assert np.array_equal(again.pool.position.to_numpy(), world.pool.position.to_numpy())
    assert again.pool.position.to_numpy().dtype == np.float64
    del world, again
    _start("f32")
    other = World(scene, 48, 27)
    with pytest.raises(EmberError, match="^the checkpoint was made with precision f64, not f32$"):
        checkpoint.restore_bytes(other, saved)
    assert ti.lang.impl.get_runtime().default_fp == ti.f32


@pytest.mark.parametrize("make", [problems.free_flight, problems.drag_fall, problems.damped_oscillator, problems.kepler,
                                  problems.stiff_chain])
def test_float64_orders_are_the_theory_s_on_every_problem(make):
    """In float64 every method's fitted order (the report's rule) is within ORDER_TOLERANCE = 0.2 of the
    theory's, the stiff chain included (backward Euler from N = 800 steps on, where omega dt = 0.13 for
    its fastest mode), except where the method is exact on the problem (free flight, second order and
    up): there every error is on the float64 rounding floor, below 1e-9 of the problem's size."""
    _start("f64")
    problem = make()
    runs = sweep(problem, repeats=1, budget=0, timed_copy_steps=0)  # the fewest copies, no long timing runs
    for name, expected in EXPECTED_ORDER.items():
        mine = [r for r in runs if r.integrator == name]
        order = measured_order(mine, problem.scale)
        if order is None:
            assert problem.name == "free_flight" and expected >= 2, name
            assert max(r.error for r in mine) < 1e-9 * problem.scale, name
            continue
        assert abs(order - expected) <= ORDER_TOLERANCE, (name, order)
        assert len(asymptotic_points(mine, problem.scale)) >= 3


def test_the_fit_leaves_out_blown_up_pre_asymptotic_and_rounded_points():
    """Synthetic errors of a second-order method: blown up at the coarsest step, a pre-asymptotic
    slope of 3 next, then exactly C h^2, then the float32 rounding floor: the fit takes the h^2 points
    only and measures 2 (to rounding of the logarithms)."""
    from engine.report.sweep import Run

    steps = [10, 20, 40, 80, 160, 320, 640, 1280, 2560]
    errors = [5.0, 0.08, 1e-2, 2.5e-3, 6.25e-4, 1.5625e-4, 3.90625e-5, 1e-9, 1e-9]
    runs = [Run("p", "m", "f32", 1.0 / n, n, n, e, 1.0, 1, 0.0, n) for n, e in zip(steps, errors)]
    chosen = asymptotic_points(runs, scale=1.0)
    assert sorted(r.steps for r in chosen) == [40, 80, 160, 320, 640]
    assert measured_order(runs, 1.0) == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("name", ["f32", "f64"])
def test_the_solvers_scratch_is_counted_in_the_precision(name):
    """Backward Euler's and RK4's scratch per node and per spring, as the memory estimate reads it, is what
    their fields hold, in 4- or 8-byte floats."""
    _start(name)
    for integrator in ("backward-euler", "rk4"):
        system = problems.System([[0, 0, 0], [1, 0, 0], [2, 0, 0]], springs=[[0, 1], [1, 2]], stiffness=10.0,
                                 integrator=integrator)
        solver = system.stage.solver
        owned = [v for v in vars(solver).values() if isinstance(v, ti.Field)]
        per_node = sum(f.to_numpy().nbytes // 3 for f in owned if f.shape[:1] == (3,))
        per_spring = sum(f.to_numpy().nbytes // 2 for f in owned if f.shape[:1] == (2,))
        assert per_node == solver.scratch_bytes(1, 0), integrator
        assert per_spring == solver.scratch_bytes(0, 1), integrator


def still_scene():
    """Sprites (one translucent), a ball and the floor, nothing moving: the same frame in either precision."""
    glow = engine.ParticleKind("glow", color=(1.0, 0.6, 0.2), size=0.25, look=engine.Sprite(fade=0.0))
    puff = engine.ParticleKind("puff", color=(0.6, 0.6, 0.65), size=0.6,
                               look=engine.Sprite(shape="smoke", blend="over", fade=0.0))
    return engine.Scene(
        name="still", description="", kinds=(glow, puff), capacity=8, gravity=(0.0, 0.0, 0.0),
        emitters=(engine.Emitter("glow", shape=engine.Point((-0.8, 1.0, 0.0)), bursts=(engine.Burst(0.0, 1),)),
                  engine.Emitter("puff", shape=engine.Point((0.6, 0.8, 0.5)), bursts=(engine.Burst(0.0, 1),))),
        props=(engine.Ball((0.0, 0.5, -0.5), 0.5),), floor=engine.Floor(),
        camera=engine.Camera(position=(0.0, 1.5, 5.0), look_at=(0.0, 0.7, 0.0), fov=45.0))


def test_a_frame_in_float64_is_the_float32_frame():
    frames = {}
    for name in ("f64", "f32"):
        _start(name)
        world = engine.build(still_scene(), 96, 54)
        world.step()
        frames[name] = world.render().astype(int)
        del world
    # Only rounding differs (the projection, the floor's pattern at a pixel's edge): a level or two at
    # a few pixels. A frame missing the floor, the ball or a sprite differs by tens of levels.
    difference = np.abs(frames["f64"] - frames["f32"])
    assert difference.max() <= 8 and (difference > 2).mean() < 0.01, (difference.max(), (difference > 2).mean())
    assert frames["f32"].std() > 10  # the frame holds more than the background
