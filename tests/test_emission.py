"""Emission counts: rates with carried remainders, bursts, spawn on death and contact, trails."""

import math

import numpy as np

import engine
from engine import Burst, Emitter, ParticleKind, Plane, Point, Scene, Spawn, Trail


def world_of(kinds, emitters, **scene):
    options = dict(name="emission", description="", kinds=kinds, emitters=emitters, capacity=20_000,
                   gravity=(0.0, 0.0, 0.0), fps=30.0, substeps=2)
    options.update(scene)
    return engine.build(Scene(**options), 16, 9)


def run(world, frames):
    for _ in range(frames):
        world.step()
        world.pool.check_invariants()
    return world.stats()


def test_fractional_rate_is_carried_over():
    # 7.5 per second at 30 fps is 0.25 a frame: a naive floor would emit nothing.
    world = world_of((ParticleKind("p"),), (Emitter("p", rate=7.5),))
    assert run(world, 120)["spawned"] == math.floor(7.5 * 120 / 30)


def test_rate_window_and_bursts():
    emitter = Emitter("p", rate=100.0, start=1.0, stop=2.0, bursts=(Burst(0.5, 40), Burst(2.5, 60)))
    world = world_of((ParticleKind("p"),), (emitter,))
    assert run(world, 30)["spawned"] == 40, "only the first burst before the window opens"
    assert run(world, 30)["spawned"] == 40 + 100, "the window emits rate x 1 s"
    assert run(world, 30)["spawned"] == 40 + 100 + 60


def test_spawn_on_death_gives_k_children_at_the_parent():
    parent = ParticleKind("parent", lifespan=0.5,
                          on_death=(Spawn("child", count=25, velocity=(0.0, 1.0, 0.0), inherit=0.0),))
    child = ParticleKind("child")
    emitter = Emitter("parent", shape=Point((1.0, 2.0, 3.0)), velocity=(4.0, 0.0, 0.0), bursts=(Burst(0.0, 8),))
    world = world_of((parent, child), (emitter,))
    stats = run(world, 20)
    assert stats["spawned"] == 8 + 8 * 25 and stats["died"] == 8
    kinds = world.pool.kind.to_numpy()[world.pool.live_mask()]
    assert (kinds == 1).sum() == 200
    # Children started where their parent died: x = 1 + 4 * 0.5 m, then moved up at 1 m/s.
    x = world.pool.position.to_numpy()[world.pool.live_mask()]
    assert np.allclose(x[:, 0], 3.0, atol=1e-4) and np.all(x[:, 1] > 2.0)


def test_trail_emits_rate_per_parent_per_second():
    parent = ParticleKind("parent", trails=(Trail("smoke", rate=10.0),))
    smoke = ParticleKind("smoke", lifespan=100.0)
    world = world_of((parent, smoke), (Emitter("parent", velocity=(1.0, 0.0, 0.0), bursts=(Burst(0.0, 3),)),))
    stats = run(world, 90)  # 3 s
    smoke_count = stats["spawned"] - 3
    # The first frame only places the parents; the trail runs for 89 frames of 1/30 s each.
    assert smoke_count == 3 * math.floor(10.0 * 89 / 30)
    smoke_x = world.pool.position.to_numpy()[world.pool.live_mask() & (world.pool.kind.to_numpy() == 1)]
    assert smoke_x[:, 0].min() >= 0.0 and smoke_x[:, 0].max() <= 3.0 + 1e-4, "along the parents' path"


def test_die_on_contact_spawns_on_contact():
    drop = ParticleKind("drop", die_on_contact=True,
                        on_contact=(Spawn("splash", count=3, velocity=(0.0, 0.5, 0.0), inherit=0.0),))
    splash = ParticleKind("splash", collides=False)
    emitter = Emitter("drop", shape=Point((0.0, 1.0, 0.0)), velocity=(0.0, -3.0, 0.0), bursts=(Burst(0.0, 10),))
    world = world_of((drop, splash), (emitter,), colliders=(Plane(),))
    stats = run(world, 30)
    assert stats["died"] == 10 and stats["spawned"] == 10 + 30
    assert (world.pool.kind.to_numpy()[world.pool.live_mask()] == 1).all()


def test_contact_without_dying_spawns_each_touching_frame():
    ball = ParticleKind("ball", on_contact=(Spawn("spark", count=2, inherit=0.0),))
    spark = ParticleKind("spark", lifespan=0.01, collides=False)
    emitter = Emitter("ball", shape=Point((0.0, 0.5, 0.0)), bursts=(Burst(0.0, 1),))
    world = world_of((ball, spark), (emitter,), colliders=(Plane(elasticity=0.0),), gravity=(0.0, -9.81, 0.0))
    run(world, 60)
    assert world.stats()["spawned"] > 1 + 2 * 20, "a resting ball touches the ground every frame"
