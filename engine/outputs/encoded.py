"""Frames encoded to PNG bytes and kept in memory, for a process that sends them on rather than writing them.

A chunk of a split render (:mod:`engine.app.split_render`) runs where the
output folder may not exist; it hands its frames back to the driver as the
bytes of their PNG files, which the driver writes with
:func:`engine.outputs.png.write_bytes_atomically`. The bytes are those
:class:`engine.outputs.png.FrameWriter` writes, so a frame is byte-identical
whichever process encoded it.
"""

from __future__ import annotations

import numpy as np

from engine.outputs.frame_queue import FrameQueue
from engine.outputs.png import ENCODER_THREADS, encode_png


class EncodedFrames(FrameQueue):
    """Collects ``{frame index: PNG file bytes}``, encoded on background threads.

    Use as a context manager; leaving it waits for every frame and re-raises
    the first encoding error.
    """

    name = "png in memory"

    def __init__(self, depth: int = 4, threads: int = ENCODER_THREADS):
        super().__init__("png-encoder", threads, depth)
        self.frames: dict[int, bytes] = {}

    def _handle(self, index: int, image: np.ndarray) -> None:
        data = encode_png(np.ascontiguousarray(image))
        with self._lock:
            self.frames[index] = data

    def report(self) -> str:
        return f"output        {len(self.frames)} frames encoded in memory"
