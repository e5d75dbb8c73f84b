"""The resident world: a process's next job of the same build gets the last world back, rewound, and
renders the very frames a new world renders; any other build, or another Taichi program, builds anew."""

import numpy as np
import pytest
import taichi as ti

import engine
from engine.app import resident, runtime
from engine.app.discovery import load_scene

WIDTH, HEIGHT, FRAMES = 64, 36, 6


def frames(world) -> list[np.ndarray]:
    images = []
    for _ in range(FRAMES):
        world.step()
        images.append(world.render().copy())
    return images


# rope: a still camera, so its second run starts on the still floor the first left; fountain: translucent.
@pytest.mark.parametrize("preset", ["rope", "fountain"])
def test_a_rewound_world_renders_the_frames_of_a_new_one(preset):
    scene = load_scene(preset)
    world, built = resident.world_for(scene, WIDTH, HEIGHT, seed=5)
    assert built
    first = frames(world)
    stats = world.stats()
    again, built = resident.world_for(scene, WIDTH, HEIGHT, seed=5)
    assert again is world and not built
    assert (world.frame, world.time) == (0, 0.0)
    second = frames(world)
    for k, (a, b) in enumerate(zip(first, second)):
        np.testing.assert_array_equal(a, b, err_msg=f"{preset} frame {k}")
    assert world.stats() == stats  # the counters were rewound with the rest of the state
    # A world built now, beside the resident one, draws the same frames again.
    fresh = engine.build(scene, WIDTH, HEIGHT, seed=5)
    for k, (a, b) in enumerate(zip(first, frames(fresh))):
        np.testing.assert_array_equal(a, b, err_msg=f"{preset} frame {k}, new world")


def test_another_seed_size_or_option_builds_anew():
    scene = load_scene("rope")
    world, _ = resident.world_for(scene, WIDTH, HEIGHT, seed=5)
    for other in ({"seed": 6}, {"width": WIDTH + 2}, {"integrator": "velocity-verlet"}):
        arguments = {"width": WIDTH, "height": HEIGHT, "seed": 5, **other}
        built_world, built = resident.world_for(scene, **arguments)
        assert built and built_world is not world, other
        world = built_world
    # The default named or left out is the same build.
    _, built = resident.world_for(scene, WIDTH, HEIGHT, seed=5, integrator="symplectic-euler")
    assert built
    _, built = resident.world_for(scene, WIDTH, HEIGHT, seed=5)
    assert not built


def test_init_with_the_same_settings_keeps_the_program_and_a_new_program_builds_anew():
    scene = load_scene("rope")
    runtime.init("cpu", threads=1)  # a new program here unless this process's Taichi runs on one thread
    resident.world_for(scene, WIDTH, HEIGHT, seed=5)
    program = ti.lang.impl.get_runtime().prog
    runtime.init("cpu", threads=1)
    assert ti.lang.impl.get_runtime().prog is program
    _, built = resident.world_for(scene, WIDTH, HEIGHT, seed=5)
    assert not built
    # A new program: the resident world belongs to the old one and is not handed out; let go after a
    # world of the new program exists, it leaves that one's memory as it was.
    ti.reset()
    runtime.init("cpu", threads=1)
    world, built = resident.world_for(scene, WIDTH, HEIGHT, seed=5)
    assert built
    holder = engine.build(scene, WIDTH, HEIGHT, seed=5)  # a second tree in the new program
    resident.forget()
    del world
    first = frames(holder)
    assert all(image.std() > 0 for image in first)  # its memory is intact
