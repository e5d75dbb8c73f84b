"""The memory estimate against the fields a build allocates.

:func:`engine.build.memory.estimate_bytes` sums the layouts the stages
allocate from; every World's :class:`~engine.sim.fields.FieldArena` counts
the bytes it placed. Whatever grows with the capacity or the image size must
agree to the byte. What the estimate leaves out is fixed by the scene's look
(curve tables, sprite images, the geometry's drawing lists) and the seed; for
scenes without meshes or self-collision that is all, and it is counted here
exactly.
"""

import dataclasses

import pytest
import taichi as ti

from engine.app.discovery import load_scene
from engine.build.memory import estimate_bytes
from engine.build.world import World
from engine.render.geometry import GeometryRenderer
from engine.sim.integrate import DEFAULT_INTEGRATOR
from engine.sim.pool import ParticlePool

#: A spring network with a floor, bursts with trails and bloom, gravitation, translucent sprites.
SCENES = ["rope", "fireworks", "galaxy", "fountain"]


def _allocated_and_estimated(scene, capacity: int, width: int, height: int) -> tuple[int, int]:
    scene = dataclasses.replace(scene, capacity=capacity)
    world = World(scene, width, height)
    return world.arena.allocated_bytes, estimate_bytes(scene, width, height)


def _field_bytes(owner, leave_out=()) -> int:
    """Bytes of the Taichi fields ``owner`` holds as attributes, but those named in ``leave_out``."""
    return sum(v.to_numpy().nbytes for k, v in vars(owner).items() if isinstance(v, ti.Field) and k not in leave_out)


def _look_tables(world) -> int:
    """Bytes of the fields that the look fixes: curve tables and sprite images, the geometry's lists and the
    floor's fade table, the seed."""
    total = _field_bytes(world.appearance) + _field_bytes(world)
    if world.geometry is not None:
        per_pixel = {spec.name for spec, _ in GeometryRenderer.sample_layout(1, 1, still=True, static=True)}
        total += _field_bytes(world.geometry, per_pixel)
        if world.geometry.floor is not None:
            total += _field_bytes(world.geometry.floor)
    return total


@pytest.mark.parametrize("name", SCENES)
def test_the_estimate_grows_exactly_as_the_allocation(name):
    """A thousand slots more and a larger image (with a partial translucent tile and
    bloom texel) add to the estimate what they add to the fields, to the byte."""
    scene = load_scene(name)
    allocated_small, estimated_small = _allocated_and_estimated(scene, scene.capacity, 64, 36)
    allocated_large, estimated_large = _allocated_and_estimated(scene, scene.capacity + 1000, 97, 55)
    assert allocated_large - allocated_small > 1000 * 12 * 2  # at least position and velocity
    assert allocated_large - allocated_small == estimated_large - estimated_small


@pytest.mark.parametrize("name", ["rope", "cloth", "fireworks", "galaxy", "fountain"])
def test_the_estimate_leaves_out_only_the_look_tables_and_the_seed(name):
    scene = load_scene(name)
    world = World(scene, 64, 36)
    left_out = _look_tables(world)
    assert left_out < 2**20
    assert world.arena.allocated_bytes == estimate_bytes(scene, 64, 36, DEFAULT_INTEGRATOR) + left_out


@pytest.mark.parametrize("integrator", ["velocity-verlet", "rk4", "backward-euler"])
def test_the_estimate_counts_each_network_solvers_scratch(integrator):
    """Per node and per spring exactly; backward Euler also keeps its conjugate gradient's
    scalars and one partial sum per block of nodes, under 64 bytes for the rope."""
    scene = load_scene("rope")
    world = World(scene, 64, 36, integrator=integrator)
    missing = world.arena.allocated_bytes - estimate_bytes(scene, 64, 36, integrator) - _look_tables(world)
    assert 0 <= missing < (64 if integrator == "backward-euler" else 1)


def test_the_arena_counts_every_field_it_places():
    world = World(load_scene("fireworks"), 32, 18)
    held = {}  # by identity: the lifecycle holds the world's seed too
    for owner in (world, world.pool, world.lifecycle, world.appearance, world.framebuffer, world.bloom):
        held.update({id(v): v for v in vars(owner).values() if isinstance(v, ti.Field)})
    held.update({id(f): f for f in world.pool.trail_emitted})
    assert world.arena.allocated_bytes == sum(f.to_numpy().nbytes for f in held.values())


def test_bytes_per_particle_is_the_pool_plan():
    world = World(load_scene("fireworks"), 32, 18)
    pool = world.pool
    per_slot = sum(f.to_numpy().nbytes for f in vars(pool).values() if isinstance(f, ti.Field)
                   and f.shape == (pool.capacity,))
    per_slot += sum(f.to_numpy().nbytes for f in pool.trail_emitted)
    assert pool.bytes_per_particle * pool.capacity == per_slot
    assert pool.bytes_per_particle == ParticlePool.slot_bytes(pool.attributes, len(pool.trail_emitted),
                                                              pool.custom_attributes)
