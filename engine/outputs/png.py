"""Writing frames: PNG files written whole or not at all, encoded off the main thread.

A frame is encoded to ``frame_NNNN.png.tmp`` and renamed to its final name
only when complete, so an interrupted render never leaves a truncated PNG
(a process killed mid-write leaves at most a ``.tmp`` file, which the next
render into the folder removes). Encoding runs on background threads
(deflate releases the GIL), overlapping the next frame's simulation; at most
``depth`` frames wait in the queue.

PNGs are written here rather than through Pillow: every row with filter
type 0 (none) and one deflate stream at level 1, through ISA-L
(``isal``, Intel's igzip) where it is installed and zlib otherwise. Measured
on 1280x720 fireworks frames on the 2-core development machine, one thread:
Pillow at zlib level 1 (adaptive filters) 96 ms and 853 kB a frame; no
filter with zlib level 1 33 ms and 671 kB; no filter with ISA-L level 1
7 ms and 655 kB. The tone-mapped frames carry a ±0.5 LSB dither, which
leaves the row filters nothing to predict. The bytes depend only on the
image (and on which of the two deflate libraries is installed), never on
the number of threads.
"""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import numpy as np

from engine.outputs.frame_queue import FrameQueue

try:  # ISA-L's deflate: about 4.5x zlib's speed at level 1 here, and as small
    from isal import isal_zlib as _deflate_library
except ImportError:  # pragma: no cover - the dependency is declared; zlib is the fallback
    _deflate_library = zlib

#: Deflate level for PNGs: the fastest level that still finds the long runs
#: of dark pixels (level 0 stores the data uncompressed, four times larger).
PNG_COMPRESSION = 1
#: Encoder threads: two keep ahead of a 2-core machine's frame loop even
#: with plain zlib (33 ms a 720p frame, so about 60 frames/s with two).
ENCODER_THREADS = 2
#: Deflate library in use, for the render summary and the benchmark.
DEFLATE = "isal" if _deflate_library is not zlib else "zlib"

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOR_TYPE = {3: 2, 4: 6}  # channels -> PNG colour type (RGB, RGBA), 8 bits each


#: The suffixes of frame files: PNG sequences, and EXR ones (engine.outputs.exr).
FRAME_SUFFIXES = (".png", ".exr")
#: The temporary files frames are written through.
PARTIAL_GLOB = "*.tmp"


def frame_path(directory: Path, index: int, suffix: str = ".png") -> Path:
    """``directory/frame_0000.png`` for index 0 (``frame_0000.exr`` with ``suffix=".exr"``)."""
    return directory / f"frame_{index:04d}{suffix}"


def existing_frames(directory: Path, suffix: str | None = None) -> list[Path]:
    """The frame files in ``directory`` with ``suffix`` (any of :data:`FRAME_SUFFIXES` when None),
    sorted (none if it does not exist)."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    suffixes = FRAME_SUFFIXES if suffix is None else (suffix,)
    return sorted(p for s in suffixes for p in directory.glob(f"frame_*{s}") if frame_index(p) is not None)


def frame_index(path: Path) -> int | None:
    """12 for ``frame_0012.png`` (or ``.exr``); ``None`` for a name that is not a frame's."""
    name = Path(path).name
    stem = name[len("frame_"):-len(Path(name).suffix)] if Path(name).suffix in FRAME_SUFFIXES else ""
    return int(stem) if name.startswith("frame_") and stem.isdigit() else None


def remove_partial_files(directory: Path) -> None:
    """Delete temporary files left by a process killed while writing."""
    for path in Path(directory).glob(PARTIAL_GLOB):
        path.unlink(missing_ok=True)


def remove_frames(directory: Path, first: int = 0) -> int:
    """Delete the frames (of every suffix) numbered ``first`` and above, and any partial files; return
    how many."""
    removed = 0
    for path in existing_frames(directory):
        index = frame_index(path)
        if index is not None and index >= first:
            path.unlink(missing_ok=True)
            removed += 1
    remove_partial_files(directory)
    return removed


def _chunk(kind: bytes, data: bytes) -> bytes:
    """A PNG chunk: length, type, data, CRC-32 of type and data (PNG spec, section 5.3)."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))


def encode_png(image: np.ndarray) -> bytes:
    """The PNG file of (H, W, 3|4) uint8 ``image``: 8-bit RGB or RGBA, filter 0, one IDAT."""
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in _COLOR_TYPE:
        raise ValueError(f"expected an (H, W, 3|4) uint8 image, got {image.shape} {image.dtype}")
    height, width, channels = image.shape
    rows = np.empty((height, width * channels + 1), np.uint8)
    rows[:, 0] = 0  # filter type 0 (none) on every row
    rows[:, 1:] = image.reshape(height, width * channels)
    header = struct.pack(">IIBBBBB", width, height, 8, _COLOR_TYPE[channels], 0, 0, 0)
    return b"".join((_PNG_SIGNATURE, _chunk(b"IHDR", header),
                     _chunk(b"IDAT", _deflate_library.compress(rows.data, PNG_COMPRESSION)), _chunk(b"IEND", b"")))


def write_png(path: Path, image: np.ndarray) -> None:
    """Write (H, W, 3|4) uint8 ``image`` to ``path`` atomically."""
    write_bytes_atomically(path, encode_png(np.ascontiguousarray(image)))


def write_bytes_atomically(path: Path, data: bytes) -> None:
    """Write the file ``data`` (an encoded frame) to ``path`` through ``path.tmp``, so it appears whole."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_bytes(data)
    os.replace(temporary, path)


class FrameWriter(FrameQueue):
    """Writes numbered frames into ``directory`` on ``threads`` background threads.

    Use as a context manager; leaving it waits for every queued frame and
    re-raises the first write error. Frames may reach the disk out of order;
    each file is whole when it appears.
    """

    def __init__(self, directory: Path, depth: int = 4, threads: int = ENCODER_THREADS):
        super().__init__("frame-writer", threads, depth)
        self.directory = Path(directory)

    @property
    def written(self) -> int:
        """Frames on disk so far."""
        return self.handled

    def _handle(self, index: int, image: np.ndarray) -> None:
        write_png(frame_path(self.directory, index), image)
