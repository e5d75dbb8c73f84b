"""The frame loop: step, render, write (overlapped), checkpoints, progress and summary."""

from __future__ import annotations

import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import taichi as ti

from engine.build import checkpoint
from engine.build.world import World
from engine.outputs import PngSequence
from engine.sim.health import EVERY as HEALTH_EVERY
from engine.sim.health import Health
from engine.sim.timing import MedianMeter


@dataclass
class RenderSummary:
    """What a render did and what it cost."""

    frames: int
    wall_seconds: float
    # The first frame compiles the kernels; the medians leave it out.
    simulate_ms: MedianMeter = field(default_factory=MedianMeter)
    render_ms: MedianMeter = field(default_factory=MedianMeter)
    stats: dict = field(default_factory=dict)
    health: Health = field(default_factory=Health)
    first_frame_seconds: float = 0.0
    first: int = 0  # number of the first frame rendered (> 0 when resumed)
    stopped: str = ""  # the signal that stopped the render early, if one did
    checkpoint_frame: int | None = None  # frames covered by the last checkpoint saved
    checkpoint_path: Path | None = None
    outputs: list[str] = field(default_factory=list)  # a line for each file or sequence written
    # With --profile: StageClock.summary() and each output's median ms to encode a frame.
    profile: dict | None = None
    handling_ms: dict = field(default_factory=dict)

    def lines(self) -> list[str]:
        s = self.stats
        lines = [
            f"frames        {self.frames} in {self.wall_seconds:.2f} s "
            f"({self.frames / max(self.wall_seconds, 1e-9):.1f} fps), "
            f"first frame after {self.first_frame_seconds:.2f} s",
            f"per frame     simulate {self.simulate_ms.median():.2f} ms, render {self.render_ms.median():.2f} ms "
            "(medians)",
            f"particles     peak {s.get('peak_alive', 0)} live, {s.get('spawned', 0)} spawned, "
            f"{s.get('dropped', 0)} dropped spawns",
            self.health.line(s.get("nonfinite", 0)),
        ]
        if self.first:
            lines.append(f"resumed       after frame {self.first - 1}, from the checkpoint")
        if self.stopped:
            last = self.first + self.frames - 1
            lines.append(f"stopped       by {self.stopped} after frame {last}; every file on disk is complete")
        if self.checkpoint_path is not None:
            lines.append(f"checkpoint    saved after frame {self.checkpoint_frame - 1} in {self.checkpoint_path} "
                         "(continue with --resume)")
        return lines + self.outputs


class Progress:
    """A one-line progress bar on stderr, drawn only on a terminal."""

    def __init__(self, total: int, stream=sys.stderr):
        self.total = total
        self.stream = stream
        self.enabled = hasattr(stream, "isatty") and stream.isatty()
        self.start = time.perf_counter()

    def update(self, done: int, alive: int = 0, detail: str | None = None) -> None:
        """Redraw with ``done`` of the total frames, and the live particles or, when given, ``detail``."""
        if not self.enabled:
            return
        width = 30
        filled = int(width * done / max(self.total, 1))
        rate = done / max(time.perf_counter() - self.start, 1e-9)
        tail = detail if detail is not None else f"{alive:8d} live"
        self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} frames "
                          f"{rate:5.1f} fps {tail}")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def render_sequence(world: World, frames: int, directory: Path | None, progress: bool = True,
                    checkpoint_every: int | None = None, stop=None, output=None,
                    transparent: bool = False, profile: str | None = None,
                    linear_layers: tuple[str, ...] | None = None, recorders=(),
                    images: bool = True, checkpoint_extra: dict | None = None,
                    checkpoint_path: Path | None = None) -> RenderSummary:
    """Step and render ``frames`` frames of ``world`` into ``output`` (default: ``directory/frame_NNNN.png``).

    Frames are numbered from ``world.frame``: 0 for a new world, the
    checkpoint's frame for one restored with :func:`engine.build.checkpoint.restore`.
    Each frame is handed to the output as soon as it is rendered.

    Args:
        directory: the folder of the PNG sequence and of the checkpoint;
            may be ``None`` when ``output`` is given and no checkpoints are kept.
        checkpoint_every: after every frame whose count is a multiple of it,
            wait for the frames queued so far to reach the disk, then save the
            world to ``directory/checkpoint.npz`` (:mod:`engine.build.checkpoint`).
        stop: an object whose ``requested`` turns true to stop after the
            current frame (:class:`engine.app.interrupts.GracefulStop`); a render
            that keeps checkpoints saves one before it stops, and animated
            outputs are finished with the frames rendered so far.
        output: a sink (:mod:`engine.outputs`), or :class:`engine.outputs.Outputs`
            for several.
        transparent: render (H, W, 4) RGBA frames with the background left
            out (``World.render(transparent=True)``) instead of (H, W, 3) RGB.
        linear_layers: hand the output scene-linear frames
            (:meth:`World.render_linear`, :class:`engine.render.display.LinearFrame`)
            with these extra layers (``"Z"``, ``"bloom"``; see :mod:`engine.outputs.exr`)
            instead of 8-bit images; ``None``: 8-bit images.
        profile: ``"stages"`` or ``"kernels"`` (:data:`engine.app.profile.PROFILES`):
            time each stage of every frame with ``world.clock`` into
            ``summary.profile``; ``"kernels"`` also clears Taichi's kernel
            profiler after the first frame, so its table leaves compiling out.
        recorders: objects that keep the simulation's state rather than the
            image (:class:`engine.outputs.usd_cache.UsdCache`): each is
            entered with the output, called ``record(world, index)`` after
            every frame's step, ``checkpoint(frames)`` before a checkpoint is
            saved (so its file is never behind the checkpoint), left when the
            render ends (with the exception, if one ends it) and asked for a
            ``report()`` line.
        images: ``False`` renders no image at all (``--no-frames``): the
            frames are only simulated, for the recorders.
        checkpoint_extra: more settings for each checkpoint's header, for a
            resumed render to take up (the recorders' files).
        checkpoint_path: where checkpoints go instead of ``directory/checkpoint.npz``
            (beside a flipbook atlas, which is one file).
    """
    if directory is not None:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
    if output is None:
        output = PngSequence(directory)
    if linear_layers is not None:
        glow = "bloom" in linear_layers

        def render():
            return world.render_linear(transparent=transparent, glow=glow)
    else:
        def render():
            return world.render(transparent=transparent)
    first = world.frame
    bar = Progress(frames) if progress else None
    summary = RenderSummary(frames=0, wall_seconds=0.0, first=first)
    clock = world.clock
    clock.enabled = profile is not None
    start = time.perf_counter()
    with output as writer, ExitStack() as recording:
        for recorder in recorders:
            recording.enter_context(recorder)
        for index in range(first, first + frames):
            with clock.frame():
                t0 = time.perf_counter()
                world.step()
                ti.sync()
                t1 = time.perf_counter()
                if images:
                    image = render()
                t2 = time.perf_counter()
                if images:
                    with clock.stage("write: hand-off to the writer"):
                        writer.put(index, image)
                for recorder in recorders:  # rendering reads the state and changes none of it
                    recorder.record(world, index)
                summary.frames += 1
                summary.simulate_ms.add(1e3 * (t1 - t0))
                summary.render_ms.add(1e3 * (t2 - t1))
                if index == first:
                    summary.first_frame_seconds = t2 - start
                if (index - first) % HEALTH_EVERY == 0:
                    summary.health.sample(world)
                if bar:
                    bar.update(index + 1 - first, world.pool.alive_count())
                stopping = stop is not None and stop.requested
                if checkpoint_every and ((index + 1) % checkpoint_every == 0 or stopping):
                    writer.flush()  # the checkpoint must never be ahead of the frames on disk
                    for recorder in recorders:
                        recorder.checkpoint(index + 1)
                    summary.checkpoint_path = checkpoint.save(
                        world, checkpoint_path or directory / checkpoint.CHECKPOINT_NAME,
                        extra={"checkpoint_every": checkpoint_every, "frames": first + frames,
                               "transparent": transparent, "linear_layers": linear_layers,
                               **(checkpoint_extra or {})})
                    summary.checkpoint_frame = index + 1
            if profile == "kernels" and index == first:
                ti.profiler.clear_kernel_profiler_info()  # the first frame's launches compile
            if stopping:
                summary.stopped = getattr(stop, "signal_name", "") or "a stop request"
                break
    if bar:
        bar.close()
    summary.wall_seconds = time.perf_counter() - start
    return _summarise(summary, world, writer, profile is not None, recorders)


def _summarise(summary: RenderSummary, world: World, writer, profiled: bool, recorders=()) -> RenderSummary:
    """Fill in what a summary learns once the frames are written: profile, health, counts, outputs."""
    if profiled:
        world.clock.enabled = False
        summary.profile = world.clock.summary()
        summary.handling_ms = {name: meter.median() for name, meter in writer.handling_ms.items()}
    summary.health.sample(world)
    summary.stats = world.stats()
    reports = writer.report()
    summary.outputs = (reports if isinstance(reports, list) else [reports]) + [r.report() for r in recorders]
    return summary
