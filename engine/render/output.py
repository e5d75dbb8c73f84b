"""Writing frames: PNG files written whole or not at all, encoded off the main thread.

A frame is encoded to ``frame_NNNN.png.tmp`` and renamed to its final name
only when complete, so an interrupted render never leaves a truncated PNG
(a process killed mid-write leaves at most a ``.tmp`` file, which the next
render into the folder removes). Encoding runs on a background thread (zlib
releases the GIL), overlapping the next frame's simulation; at most
``depth`` frames wait in the queue.
"""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path

import numpy as np
from PIL import Image

#: zlib level for PNGs: 1 encodes about 4x faster than the default 6 for
#: about 10 % larger files on these mostly dark frames.
PNG_COMPRESSION = 1


#: Frame files, and the temporary files they are written through.
FRAME_GLOB, PARTIAL_GLOB = "frame_*.png", "*.tmp"


def frame_path(directory: Path, index: int) -> Path:
    """``directory/frame_0000.png`` for index 0."""
    return directory / f"frame_{index:04d}.png"


def existing_frames(directory: Path) -> list[Path]:
    """The frame files in ``directory``, sorted (none if it does not exist)."""
    directory = Path(directory)
    return sorted(directory.glob(FRAME_GLOB)) if directory.is_dir() else []


def frame_index(path: Path) -> int | None:
    """12 for ``frame_0012.png``; ``None`` for a name that is not a frame's."""
    stem = Path(path).name[len("frame_"):-len(".png")]
    return int(stem) if Path(path).name.startswith("frame_") and stem.isdigit() else None


def remove_partial_files(directory: Path) -> None:
    """Delete temporary files left by a process killed while writing."""
    for path in Path(directory).glob(PARTIAL_GLOB):
        path.unlink(missing_ok=True)


def remove_frames(directory: Path, first: int = 0) -> int:
    """Delete the frames numbered ``first`` and above, and any partial files; return how many."""
    removed = 0
    for path in existing_frames(directory):
        index = frame_index(path)
        if index is not None and index >= first:
            path.unlink(missing_ok=True)
            removed += 1
    remove_partial_files(directory)
    return removed


def write_png(path: Path, image: np.ndarray) -> None:
    """Write (H, W, 3|4) uint8 ``image`` to ``path`` atomically."""
    temporary = path.with_name(path.name + ".tmp")
    Image.fromarray(image).save(temporary, format="PNG", compress_level=PNG_COMPRESSION)
    os.replace(temporary, path)


class FrameWriter:
    """Writes numbered frames into ``directory`` on a background thread.

    Use as a context manager; leaving it waits for every queued frame and
    re-raises the first write error.
    """

    def __init__(self, directory: Path, depth: int = 4):
        self.directory = Path(directory)
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="frame-writer", daemon=True)
        self.written = 0

    def __enter__(self) -> "FrameWriter":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._queue.put(None)
        self._thread.join()
        if self._error is not None and exc[0] is None:
            raise self._error

    def put(self, index: int, image: np.ndarray) -> None:
        """Queue frame ``index``; blocks while ``depth`` frames are waiting."""
        if self._error is not None:
            raise self._error
        self._queue.put((index, image))

    def flush(self) -> None:
        """Wait until every queued frame is on disk; re-raise a write error."""
        self._queue.join()
        if self._error is not None:
            raise self._error

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                if self._error is None:
                    try:
                        write_png(frame_path(self.directory, item[0]), item[1])
                        self.written += 1
                    except BaseException as error:  # reported on the main thread
                        self._error = error
            finally:
                self._queue.task_done()
