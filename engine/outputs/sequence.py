"""The PNG sequence (the default output): ``frame_NNNN.png`` files in a folder, each written whole.

The writing itself is :class:`engine.outputs.png.FrameWriter`; this adds
what every output offers the frame loop: a line for the summary.
"""

from __future__ import annotations

from pathlib import Path

from engine.outputs.png import FrameWriter, frame_path


class PngSequence(FrameWriter):
    """``directory/frame_NNNN.png``, (H, W, 3) as RGB and (H, W, 4) as RGBA PNGs."""

    name = "png"
    suffix = ".png"

    def __init__(self, directory: Path, depth: int = 4):
        super().__init__(directory, depth)
        self.first: int | None = None
        self.last: int | None = None

    def put(self, index, image) -> None:
        self.first = index if self.first is None else self.first
        self.last = index
        super().put(index, image)

    def report(self) -> str:
        if self.first is None:
            return f"output        {self.directory}/: no frames"
        return (f"output        {frame_path(self.directory, self.first, self.suffix)} to "
                f"{frame_path(self.directory, self.last, self.suffix).name} ({self.written} written)")
