"""Every preset ``ember list`` shows: frames per second, simulate and render ms, live particles, bytes.

Each preset is built at the benchmark size and run for its frames; the
medians leave out the first frames (compilation). The same frames give each
preset's per-stage profile (``World.clock``, as ``ember render --profile``). The fireworks are also
run as a bench variant with 50k and more live particles at 1280 × 720
(more rockets, a larger pool: :data:`FIREWORKS_50K`), timed per frame once
the count is reached, then written with ``render_sequence`` to measure
PNG frames per second with encoding overlapped.
"""

from __future__ import annotations

import statistics
import tempfile
import time

import taichi as ti

import engine
from engine.app.discovery import load_scene, preset_names
from engine.app.frame_loop import render_sequence
from engine.build.memory import plan_attributes, plan_custom_attributes, trail_count
from engine.scene.params import apply_overrides
from engine.sim.pool import ParticlePool

#: The bench variant of the fireworks: four rockets a second into a 200k pool.
FIREWORKS_50K = {"capacity": 200_000, "emitters.launcher.rate": 4.0}
LIVE_TARGET = 50_000


def time_frames(world, frames: int, skip: int, profile: bool = False) -> dict:
    """Step and render ``frames`` frames; medians over all but the first ``skip``.

    With ``profile``, the world's stage clock also runs over the same frames
    (:meth:`engine.sim.timing.StageClock.summary`, under ``"profile"``); its
    ``ti.sync()`` around each stage, about 3 µs on the CPU, is then in the medians.
    """
    simulate, render, peak = [], [], 0
    clock = world.clock
    for index in range(frames):
        clock.enabled = profile and index >= skip - 1  # the clock leaves the first frame it sees out
        with clock.frame():
            t0 = time.perf_counter()
            world.step()
            ti.sync()
            t1 = time.perf_counter()
            world.render()
            t2 = time.perf_counter()
        if index >= skip:
            simulate.append(t1 - t0)
            render.append(t2 - t1)
        peak = max(peak, world.pool.alive_count())
    clock.enabled = False
    sim_ms, render_ms = 1e3 * statistics.median(simulate), 1e3 * statistics.median(render)
    result = {"simulate_ms": sim_ms, "render_ms": render_ms, "fps": 1e3 / (sim_ms + render_ms), "peak_live": peak,
              "live": world.pool.alive_count(), "bytes_per_particle": world.pool.bytes_per_particle,
              "pool_mib": world.pool.bytes_per_particle * world.scene.capacity / 2**20, "frames": frames - skip}
    if profile:
        result["profile"] = clock.summary()
    return result


def planned_pool(scene) -> dict:
    """A preset's pool as its build would allocate it (:mod:`engine.build.memory`'s plan), without building."""
    attributes, custom = plan_attributes(scene), plan_custom_attributes(scene)
    per_slot = ParticlePool.slot_bytes(attributes, trail_count(scene), custom)
    return {"bytes_per_particle": per_slot, "capacity": scene.capacity,
            "pool_mib": per_slot * scene.capacity / 2**20, "attributes": sorted(attributes)}


def run_presets(width: int, height: int, frames: int, skip: int, timed=None) -> dict:
    """Every preset: its pool's bytes, and timed over ``frames`` frames if its name is in
    ``timed`` (``None``: all). A preset that is not timed is loaded and planned, not built."""
    out = {}
    for name in preset_names():
        try:
            scene = load_scene(name)
            entry = {"width": width, "height": height, **planned_pool(scene)}
            if timed is None or name in timed:
                world = engine.build(scene, width, height)
                entry.update(time_frames(world, frames, skip, profile=True))
                del world
        except Exception as error:  # noqa: BLE001 - one broken preset is reported; the others still run
            lines = str(error).strip().splitlines() or [""]
            out[name] = {"width": width, "height": height, "error": f"{type(error).__name__}: {lines[-1]}"}
            continue
        out[name] = entry
    return out


def run_fireworks_50k(width: int, height: int, frames: int, warmup_limit: int, write_frames: int) -> dict:
    """The 50k variant: frames until ``LIVE_TARGET`` live (at most ``warmup_limit``), then
    ``frames`` timed frames, then ``write_frames`` PNGs through ``render_sequence``."""
    world = engine.build(apply_overrides(load_scene("fireworks"), FIREWORKS_50K), width, height)
    warm = 0
    while world.pool.alive_count() < LIVE_TARGET and warm < warmup_limit:
        world.step()
        warm += 1
    world.render()
    result = {"width": width, "height": height, "overrides": FIREWORKS_50K, "warmup_frames": warm,
              **time_frames(world, frames, 0)}
    with tempfile.TemporaryDirectory(prefix="ember-bench-frames-") as folder:
        summary = render_sequence(world, write_frames, folder, progress=False)
    result["written_fps"] = summary.frames / summary.wall_seconds
    result["written_frames"] = summary.frames
    result["written_live"] = world.pool.alive_count()
    result["sim_plus_render_ms"] = result["simulate_ms"] + result["render_ms"]
    return result
