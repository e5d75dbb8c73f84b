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
