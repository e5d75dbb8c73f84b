"""The free-list pool: invariants under churn, over-subscription, and counting."""

import numpy as np

import engine
from engine import Burst, Emitter, ParticleKind, Scene, Spawn, Uniform
from engine.sim.pool import SlotState


def churn_scene(capacity: int) -> Scene:
    """Rate emission far above what the pool holds, random lifespans, and
    spawn on death, so births, deaths and child requests overlap every frame."""
    parent = ParticleKind("parent", lifespan=Uniform(0.0, 0.3),
                          on_death=(Spawn("child", count=3, velocity=Uniform((-1, -1, -1), (1, 1, 1))),))
    child = ParticleKind("child", lifespan=Uniform(0.05, 0.2))
    return Scene(name="churn", description="pool churn", kinds=(parent, child),
                 emitters=(Emitter("parent", rate=4000.0, bursts=(Burst(0.0, 700),)),),
                 capacity=capacity, gravity=(0.0, 0.0, 0.0), fps=30.0, substeps=2)


def test_churn_keeps_invariants_and_accounts_for_every_particle():
    world = engine.build(churn_scene(capacity=512), 32, 18)
    saw_drops = saw_full = False
    for _ in range(60):
        world.step()
        world.pool.check_invariants()
        stats = world.stats()
        state = world.pool.state.to_numpy()
        owned = world.pool.alive_count()
        # Owned slots are the living plus deaths awaiting release: owned + free == capacity.
        assert owned == (state != SlotState.FREE).sum()
        assert owned + int(world.pool.free_top[None]) == world.pool.capacity
        # Every created particle owns its slot now or has died and been released.
        assert stats["spawned"] - stats["died"] == owned
        # The live count leaves out the deaths awaiting release.
        assert stats["alive"] == (state == SlotState.ALIVE).sum() <= owned
        saw_drops |= stats["dropped"] > 0
        saw_full |= owned == world.pool.capacity
    assert saw_drops and saw_full, "the scene must over-subscribe the pool to test anything"


def test_oversubscribed_burst_fills_the_pool_and_counts_the_excess():
    kind = ParticleKind("p")
    scene = Scene(name="burst", description="", kinds=(kind,), emitters=(Emitter("p", bursts=(Burst(0.0, 150),)),),
                  capacity=100, gravity=(0.0, 0.0, 0.0))
    world = engine.build(scene, 16, 9)
    world.step()
    stats = world.stats()
    assert (stats["alive"], stats["spawned"], stats["dropped"]) == (100, 100, 50)
    world.pool.check_invariants()
    assert world.pool.live_mask().all()


def test_slots_are_reused_after_death():
    kind = ParticleKind("p", lifespan=0.05)
    scene = Scene(name="reuse", description="", kinds=(kind,),
                  emitters=(Emitter("p", bursts=tuple(Burst(0.1 * i, 10) for i in range(20))),),
                  capacity=10, gravity=(0.0, 0.0, 0.0), fps=10.0)
    world = engine.build(scene, 16, 9)
    for _ in range(20):
        world.step()
        world.pool.check_invariants()
    stats = world.stats()
    # Each burst lives 0.05 s < one frame, so its slots are free again for the next.
    assert stats["spawned"] == 200 and stats["dropped"] == 0


def test_unused_attributes_are_not_allocated():
    plain = Scene(name="plain", description="", kinds=(ParticleKind("p"),),
                  emitters=(Emitter("p", rate=10.0),))
    world = engine.build(plain, 16, 9)
    assert set(world.pool.attributes) == {"position", "velocity", "mass"}
    assert world.pool.age is None and world.pool.color is None and world.pool.kind is None
    # 3 vec3/scalar f32 attributes + 1 byte state + 4 bytes free-stack entry.
    assert world.pool.bytes_per_particle == 12 + 12 + 4 + 5
    assert not any("collide" in s or "drag" in s for s in world.stages())

    rich = ParticleKind("p", lifespan=1.0, color=Uniform((0, 0, 0), (1, 1, 1)), size=Uniform(0.1, 0.2),
                        attributes={"temperature": Uniform(300.0, 900.0)})
    world = engine.build(Scene(name="rich", description="", kinds=(rich,), emitters=(Emitter("p", rate=10.0),)),
                         16, 9)
    assert set(world.pool.attributes) == {"position", "velocity", "mass", "age", "lifespan", "color", "size"}
    assert set(world.pool.custom) == {"temperature"}
    assert world.pool.bytes_per_particle == 12 + 12 + 4 + 4 + 4 + 12 + 4 + 4 + 5
    for _ in range(10):
        world.step()
    temperature = world.pool.custom["temperature"].to_numpy()[world.pool.live_mask()]
    assert len(temperature) > 0 and np.all((temperature >= 300.0) & (temperature <= 900.0))
