"""The frame paths (:class:`engine.sim.frame.FramePath`), each forced on the CPU: skipping quiet
lifecycle passes and running a small pool's motion serially leave every field byte-identical to
the parallel path with the lifecycle run every frame, the path GPUs take."""

import hashlib

import numpy as np
import pytest

import engine
from engine import Burst, Drag, Emitter, KillBox, ParticleKind, Plane, Scene, Spawn, Sphere, Uniform
from engine.errors import EmberError
from engine.sim.frame import SERIAL_WORK_LIMIT, FramePath, choose_path
from engine.sim.pool import Counter

FRAMES = 48
#: The frame after which one particle's velocity is made infinite, to be culled by the motion.
POISON_FRAME = 30


def quiet_scene() -> Scene:
    """Long quiet stretches between events of every kind: bursts at frames 0 and 20, a rate
    emitter on for a few frames, lifespans running out (one kind spawning on death), a contact
    rule that only records, a kill box; no trails, so the pass can be skipped."""
    ball = ParticleKind("ball", lifespan=Uniform(0.1, 0.3), drag=Drag(), on_death=(Spawn("chip", 2),),
                        on_contact=(Spawn("chip", 1),))
    chip = ParticleKind("chip", lifespan=Uniform(0.1, 0.2))
    rock = ParticleKind("rock")  # lives until it leaves the box
    emitters = (Emitter("ball", shape=Sphere((0.0, 0.4, 0.0), 0.3), velocity=Uniform((-2, 0, -2), (2, 4, 2)),
                        bursts=(Burst(0.0, 40), Burst(20 / 30, 30))),
                Emitter("rock", velocity=Uniform((-3, 1, -3), (3, 6, 3)), rate=60.0, start=0.25, stop=0.4),
                Emitter("rock", velocity=Uniform((-1, 0, -1), (1, 1, 1)), bursts=(Burst(0.0, 20),)))
    return Scene(name="quiet", description="", kinds=(ball, chip, rock), emitters=emitters, capacity=400,
                 colliders=(Plane(elasticity=0.4),), bounds=KillBox((-2, -1, -2), (2, 3, 2)), fps=30.0,
                 substeps=2)


def digest(world) -> str:
    h = hashlib.sha256()
    for name, field in sorted(world.state().items()):
        h.update(name.encode())
        h.update(np.ascontiguousarray(field.to_numpy()).tobytes())
    return h.hexdigest()


def run(path: FramePath) -> tuple[list[str], list[int], FramePath]:
    """The state's hash after every frame, the frames whose lifecycle ran, and the path taken."""
    world = engine.build(quiet_scene(), 16, 9, seed=7, frame_path=path)
    ran = []
    run_lifecycle = world.lifecycle.run

    def counted(frame, t0, t1):
        ran.append(frame)
        run_lifecycle(frame, t0, t1)

    world.lifecycle.run = counted
    hashes = []
    for frame in range(FRAMES):
        world.step()
        if frame == POISON_FRAME:
            velocity = world.pool.velocity.to_numpy()
            velocity[int(np.flatnonzero(world.pool.live_mask())[0])] = np.inf
            world.pool.velocity.from_numpy(velocity)
        hashes.append(digest(world))
    assert world.pool.counter(Counter.NONFINITE) == 1
    world.pool.check_invariants()
    return hashes, ran, world.particles.path


@pytest.fixture(scope="module")
def every_frame():
    return run(FramePath.EVERY_FRAME)


@pytest.mark.parametrize("path", [FramePath.PARALLEL, FramePath.SERIAL])
def test_each_path_keeps_every_field_of_the_every_frame_path(every_frame, path):
    reference, ran_reference, taken_reference = every_frame
    hashes, ran, taken = run(path)
    assert taken_reference is FramePath.EVERY_FRAME and ran_reference == list(range(FRAMES))
    assert taken is path
    first = next((f for f, (a, b) in enumerate(zip(hashes, reference)) if a != b), None)
    assert first is None, f"the state differs from frame {first} on"
    # Skipped: the quiet frames between the first deaths' aftermath and the second burst,
    # and after the rate emitter; run: every frame with an event, and the one after the poison.
    assert 0 in ran and 20 in ran and POISON_FRAME + 1 in ran
    assert FRAMES - len(ran) >= 10, f"only frames {sorted(set(range(FRAMES)) - set(ran))} were skipped"


def test_auto_runs_small_pools_serially_on_the_cpu_only():
    assert choose_path(FramePath.AUTO, "x64", SERIAL_WORK_LIMIT) is FramePath.SERIAL
    assert choose_path(FramePath.AUTO, "x64", SERIAL_WORK_LIMIT + 1) is FramePath.PARALLEL
    assert choose_path(FramePath.AUTO, "cuda", 100) is FramePath.PARALLEL
    assert choose_path(FramePath.EVERY_FRAME, "cuda", 100) is FramePath.EVERY_FRAME
    with pytest.raises(EmberError, match="CPU only"):
        choose_path(FramePath.SERIAL, "cuda", 100)
