"""Long runs: pool churn keeps its books and leaks no slot; a long render keeps memory flat.

The full-length versions are marked ``slow`` and left out of the default run
(``pytest -m slow`` runs them); shorter versions of the same checks run by
default.
"""

import os

import numpy as np
import pytest

import engine
from engine import Emitter, ParticleKind, Scene, Spawn, Uniform
from engine.app.discovery import load_scene
from engine.app.frame_loop import render_sequence

CAPACITY = 1000
FPS = 30.0
#: Spawns per frame in the churn scene are about half the capacity (measured:
#: ~500 of 1000, as particles born late in a frame hold their slot into the next).
FRAMES_PER_CYCLE = 2.5 / CAPACITY


def churn(cycles: int, check_every: int) -> None:
    """``cycles`` spawn-and-kill cycles through a pool, then a drain that must give every slot back.

    Every particle lives less than a frame and a parent leaves one child, so
    nearly every slot is taken and given back every frame; the emitter asks
    for four times what fits, so requests are dropped every frame too.
    """
    frames = int(FRAMES_PER_CYCLE * cycles) + 1
    parent = ParticleKind("parent", lifespan=Uniform(0.0, 0.02), on_death=(Spawn("child", 1),))
    child = ParticleKind("child", lifespan=Uniform(0.0, 0.02))
    scene = Scene(name="churn", description="", kinds=(parent, child), capacity=CAPACITY, fps=FPS, substeps=1,
                  gravity=(0.0, 0.0, 0.0), emitters=(Emitter("parent", rate=60_000.0, stop=frames / FPS),))
    world = engine.build(scene, 8, 8)
    pool = world.pool
    for frame in range(frames + 3):  # the last few: nothing new, everything dies
        world.step()
        if frame % check_every == 0 or frame >= frames:
            pool.check_invariants()
            stats = world.stats()
            owned = pool.alive_count()  # the living and the deaths awaiting release
            assert owned + int(pool.free_top[None]) == CAPACITY
            assert stats["spawned"] - stats["died"] == owned
            assert stats["alive"] <= owned
    stats = world.stats()
    assert stats["spawned"] >= cycles and stats["dropped"] > stats["spawned"]
    assert stats["alive"] == 0 and int(pool.free_top[None]) == CAPACITY, "a slot leaked"
    assert sorted(pool.free_stack.to_numpy()) == list(range(CAPACITY)), "the free stack holds every slot once"
    assert stats["spawned"] == stats["died"] and stats["nonfinite"] == 0


def test_pool_churn_1e5_cycles():
    churn(100_000, check_every=1)


@pytest.mark.slow
def test_pool_churn_1e6_cycles():
    churn(1_000_000, check_every=1)


needs_proc = pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="reads /proc/self/statm")


def resident_mib() -> float:
    """This process's resident memory now [MiB]."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def render_keeps_memory_flat(tmp_path, frames: int, chunk: int, width: int, height: int, allowance_mib: float):
    """Render fireworks ``chunk`` frames at a time (PNG files and all) and sample memory between chunks.

    The first chunk fills the pool and compiles everything; after it,
    resident memory may wobble but must not climb.
    """
    world = engine.build(load_scene("fireworks"), width, height)
    samples = []
    for _ in range(frames // chunk):
        summary = render_sequence(world, chunk, tmp_path, progress=False)
        samples.append(resident_mib())
    assert world.frame == frames and summary.stats["nonfinite"] == 0
    assert len(list(tmp_path.glob("frame_*.png"))) == frames
    growth = max(samples[1:]) - samples[0]
    assert growth < allowance_mib, f"memory grew {growth:.1f} MiB over {frames} frames: {np.round(samples, 1)}"


@needs_proc
def test_render_memory_stays_flat(tmp_path):
    # Larger frames than the long run: a leaked image a frame (110 kB) would pass the allowance in 150 frames.
    render_keeps_memory_flat(tmp_path, frames=240, chunk=40, width=256, height=144, allowance_mib=16.0)


@needs_proc
@pytest.mark.slow
def test_fireworks_10000_frames_memory_stays_flat(tmp_path):
    render_keeps_memory_flat(tmp_path, frames=10_000, chunk=500, width=32, height=18, allowance_mib=16.0)
