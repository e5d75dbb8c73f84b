"""Where rendered frames go: a PNG or EXR sequence, an animated GIF, WebP or APNG, an MP4, a contact sheet,
a flipbook atlas.

Every output is a sink with ``put(index, image)``, ``flush()``, ``report()``
and a ``with`` block (:mod:`engine.outputs.sink`); the frame loop
(:func:`engine.app.frame_loop.render_sequence`) feeds several at once through
:class:`Outputs`. :data:`FORMATS` says what each format can do, so the
command line can refuse what it cannot before anything is rendered.
"""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from engine.build.checkpoint import CHECKPOINT_NAME
from engine.outputs import atlas
from engine.outputs.animated import GIF_MAX_FPS, MAX_HELD_BYTES, PillowAnimation, frame_durations, held_bytes
from engine.outputs.atlas import FlipbookAtlas
from engine.outputs.exr import DEFAULT_COMPRESSION, ExrSequence
from engine.outputs.sequence import PngSequence
from engine.outputs.sheet import ContactSheet, chosen_frames
from engine.outputs.sink import FrameSink, partial_path
from engine.outputs.video import Mp4Video


@dataclass(frozen=True)
class OutputFormat:
    """What an output format is and can do."""

    name: str
    suffix: str | None  # of its file; None: a folder of frames
    alpha: bool  # can store a transparent background
    holds_frames: bool  # keeps every frame in memory until the render ends
    resumable: bool  # a render into it can continue from a checkpoint
    description: str
    by_suffix: bool = True  # chosen by the suffix of --out when --format is not given
    tag: str = ""  # added to the scene's name in the default file name: renders/fireworks_atlas.png


FORMATS = {f.name: f for f in (
    OutputFormat("png", None, True, False, True, "a folder of numbered PNG frames (the default)"),
    OutputFormat("exr", None, True, False, True, "a folder of numbered OpenEXR frames: half-float, scene-linear, "
                 "premultiplied (needs pip install 'ember[pipeline]')"),
    OutputFormat("gif", ".gif", False, True, False, "animated GIF, 256 colours a frame, dithered"),
    OutputFormat("webp", ".webp", True, True, False, "animated WebP, lossy at quality 90"),
    OutputFormat("apng", ".apng", True, True, False, "animated PNG, lossless"),
    OutputFormat("mp4", ".mp4", False, False, False, "H.264 video (needs pip install 'ember[video]')"),
    OutputFormat("atlas", ".png", True, False, True, "a flipbook atlas of the frames in one PNG, and a JSON",
                 by_suffix=False, tag="_atlas"),
)}

#: Format by file suffix, for ``--out shot.gif`` without ``--format``.
SUFFIXES = {f.suffix: f.name for f in FORMATS.values() if f.suffix and f.by_suffix}

#: The contact sheet of a PNG sequence, inside its folder.
SHEET_NAME = "contact_sheet.png"


def sheet_path(name: str, out: Path) -> Path:
    """Where ``--contact-sheet`` goes: ``OUT/contact_sheet.png`` for a sequence, else ``shot.sheet.png``
    beside ``shot.gif``."""
    return out / SHEET_NAME if FORMATS[name].suffix is None else out.with_name(out.stem + ".sheet.png")


def checkpoint_path(name: str, out: Path) -> Path:
    """Where the checkpoints of a render in format ``name`` go: ``OUT/checkpoint.npz`` for a sequence,
    ``NAME.checkpoint.npz`` beside an atlas ``NAME.png``."""
    return out / CHECKPOINT_NAME if FORMATS[name].suffix is None else atlas.checkpoint_path(out)


def open_output(name: str, out: Path, fps: float, width: int, height: int, planned: int,
                exr_compression: str = DEFAULT_COMPRESSION):
    """The sink of format ``name`` writing to ``out`` (a folder for ``png`` and ``exr``, else a file)."""
    if name == "png":
        return PngSequence(out)
    if name == "exr":
        return ExrSequence(out, fps, exr_compression)
    if name == "mp4":
        return Mp4Video(out, fps, width, height, planned)
    return PillowAnimation(out, name, fps, planned)


class Outputs:
    """Several sinks fed the same frames: the main output and, optionally, a contact sheet."""

    def __init__(self, *sinks):
        self.sinks = [s for s in sinks if s is not None]
        self._stack = ExitStack()

    def __enter__(self) -> "Outputs":
        with ExitStack() as stack:
            for sink in self.sinks:
                stack.enter_context(sink)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc):
        return self._stack.__exit__(*exc)

    def put(self, index: int, image) -> None:
        for sink in self.sinks:
            sink.put(index, image)

    def flush(self) -> None:
        for sink in self.sinks:
            sink.flush()

    def report(self) -> list[str]:
        return [sink.report() for sink in self.sinks]

    @property
    def handling_ms(self) -> dict:
        """Each sink's :class:`engine.sim.timing.MedianMeter` of the time to handle a frame, by the sink's name."""
        return {name: meter for sink in self.sinks for name, meter in sink.handling_ms.items()}


__all__ = ["FORMATS", "GIF_MAX_FPS", "MAX_HELD_BYTES", "SHEET_NAME", "SUFFIXES", "ContactSheet", "ExrSequence",
           "FlipbookAtlas", "FrameSink", "Mp4Video", "OutputFormat", "Outputs", "PillowAnimation", "PngSequence",
           "checkpoint_path", "chosen_frames", "frame_durations", "held_bytes", "open_output", "partial_path",
           "sheet_path"]
