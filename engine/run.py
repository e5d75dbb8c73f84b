"""The frame loop: step, render, write (overlapped), progress and summary."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import taichi as ti

from .build import World
from .render.output import FrameWriter, frame_path


@dataclass
class RenderSummary:
    """What a render did and what it cost."""

    frames: int
    wall_seconds: float
    simulate_ms: list[float] = field(default_factory=list)
    render_ms: list[float] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    first_frame_seconds: float = 0.0

    def lines(self) -> list[str]:
        def median(values):
            # The first frame compiles the kernels; it is reported on its own.
            steady = sorted(values[1:] or values)
            return steady[len(steady) // 2] if steady else 0.0

        s = self.stats
        return [
            f"frames        {self.frames} in {self.wall_seconds:.2f} s ({self.frames / max(self.wall_seconds, 1e-9):.1f} fps), "
            f"first frame after {self.first_frame_seconds:.2f} s",
            f"per frame     simulate {median(self.simulate_ms):.2f} ms, render {median(self.render_ms):.2f} ms (medians)",
            f"particles     peak {s.get('peak_alive', 0)} live, {s.get('spawned', 0)} spawned, "
            f"{s.get('dropped', 0)} dropped spawns, {s.get('nonfinite', 0)} non-finite",
        ]


class Progress:
    """A one-line progress bar on stderr, drawn only on a terminal."""

    def __init__(self, total: int, stream=sys.stderr):
        self.total = total
        self.stream = stream
        self.enabled = hasattr(stream, "isatty") and stream.isatty()
        self.start = time.perf_counter()

    def update(self, done: int, alive: int) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * done / self.total)
        rate = done / max(time.perf_counter() - self.start, 1e-9)
        self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} frames "
                          f"{rate:5.1f} fps {alive:8d} live")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def render_sequence(world: World, frames: int, directory: Path, progress: bool = True) -> RenderSummary:
    """Step and render ``frames`` frames of ``world`` into ``directory/frame_NNNN.png``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    bar = Progress(frames) if progress else None
    summary = RenderSummary(frames=frames, wall_seconds=0.0)
    start = time.perf_counter()
    with FrameWriter(directory) as writer:
        for index in range(frames):
            t0 = time.perf_counter()
            world.step()
            ti.sync()
            t1 = time.perf_counter()
            image = world.render()
            t2 = time.perf_counter()
            writer.put(index, image)
            summary.simulate_ms.append(1e3 * (t1 - t0))
            summary.render_ms.append(1e3 * (t2 - t1))
            if index == 0:
                summary.first_frame_seconds = t2 - start
            if bar:
                bar.update(index + 1, world.pool.alive_count())
    if bar:
        bar.close()
    summary.wall_seconds = time.perf_counter() - start
    summary.stats = world.stats()
    _remove_stale_frames(directory, frames)
    return summary


def _remove_stale_frames(directory: Path, frames: int) -> None:
    """Delete frames numbered past this render's last, left by a longer earlier run."""
    index = frames
    while frame_path(directory, index).exists():
        frame_path(directory, index).unlink()
        index += 1
