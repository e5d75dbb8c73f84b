"""A flipbook atlas: chosen frames of a transparent render tiled in one PNG, with a JSON beside it.

``ember render --format atlas`` bakes an effect into the texture a game
engine plays as a sprite (Niagara's SubUV, Unity's Texture Sheet Animation):
every k-th frame, shrunk to a cell, laid out row by row from the top-left in
a grid of columns × rows, each cell inside a clear gutter
(:data:`engine.render.atlas_layout.DEFAULT_PADDING`) so mipmaps do not bleed
one frame into the next. The layout and the JSON fields are
:mod:`engine.render.atlas_layout`'s.

A frame becomes a cell in linear light: its straight sRGB colour is decoded
and premultiplied by alpha (in float32), each channel is shrunk with an
area-average (box) filter, and the result is stored straight (divided by
alpha and encoded) or premultiplied (encoded as it is). Filtering
premultiplied colour keeps transparent pixels' black out of the edges (no
dark fringes); the box filter has no negative lobes, so it never rings
around a bright spark nor lifts colour above alpha, and averaging light
rather than its sRGB code values keeps a shrunk glow as bright as the
original. A cell at the render's own size is the frame itself (straight) or
the frame premultiplied (within the rounding of one 8-bit level).

The atlas is written when its last cell arrives, through a temporary name
(``NAME.png.tmp``, then ``NAME.json.tmp``) and renamed, the JSON last, so a
JSON under its final name always describes a whole PNG beside it; a render
that stops early writes no atlas. With checkpoints the cells gathered so
far are saved at each checkpoint (:meth:`FlipbookAtlas.flush`), before the
checkpoint itself, to ``NAME.cells.npz`` beside the atlas, so a resumed bake
finishes byte-identical to one never interrupted.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np
from PIL import Image

from engine.build.checkpoint import write_durably
from engine.errors import EmberError
from engine.outputs.sink import FrameSink
from engine.render.atlas_layout import ALPHA_MODES, DEFAULT_PADDING, AtlasLayout

#: Widest and tallest atlas the default cell size makes [px].
DEFAULT_MAX_SIDE = 4096
#: Widest and tallest atlas baked at all [px]: the largest texture most GPUs take.
MAX_ATLAS_SIDE = 16384
#: Deflate level of the atlas PNG (Pillow's default: the file ships with a game).
PNG_COMPRESSION = 6

_HEADER = "__header__"


def sidecar_path(out: Path) -> Path:
    """The JSON beside ``renders/boom_atlas.png``: ``renders/boom_atlas.json``."""
    return Path(out).with_suffix(".json")


def cells_path(out: Path) -> Path:
    """The cells saved at each checkpoint: ``renders/boom_atlas.cells.npz``."""
    out = Path(out)
    return out.with_name(out.stem + ".cells.npz")


def checkpoint_path(out: Path) -> Path:
    """The checkpoint of a bake: ``renders/boom_atlas.checkpoint.npz``."""
    out = Path(out)
    return out.with_name(out.stem + ".checkpoint.npz")


def chosen_frames(total: int, every: int) -> tuple[int, ...]:
    """The frames an atlas keeps: 0, every, 2 every, ... below ``total``."""
    return tuple(range(0, total, every))


def default_grid(count: int) -> tuple[int, int]:
    """(columns, rows) of the smallest near-square grid holding ``count`` cells: ceil(√count) columns."""
    columns = max(1, math.isqrt(count - 1) + 1) if count > 0 else 1
    return columns, max(1, -(-count // columns))


def default_cell(width: int, height: int, columns: int, rows: int, padding: int) -> tuple[int, int]:
    """(width, height) [px] of a cell: the frame's, shrunk (aspect kept) until the atlas fits
    :data:`DEFAULT_MAX_SIDE` on both sides; never enlarged."""
    room_x = DEFAULT_MAX_SIDE // columns - 2 * padding
    room_y = DEFAULT_MAX_SIDE // rows - 2 * padding
    scale = min(1.0, room_x / width, room_y / height)
    return max(1, math.floor(width * scale + 1e-9)), max(1, math.floor(height * scale + 1e-9))


def plan_layout(total: int, width: int, height: int, fps: float, every: int = 1,
                grid: tuple[int, int] | None = None, cell: tuple[int, int] | None = None,
                padding: int = DEFAULT_PADDING, alpha: str = "straight",
                scene: str = "") -> tuple[AtlasLayout | None, list[str]]:
    """The layout of an atlas of every ``every``-th of ``total`` frames of ``width`` × ``height`` px at
    ``fps``, and what is wrong with the request (one line each; the layout is ``None`` then).

    ``grid`` (columns, rows) defaults to :func:`default_grid` and ``cell``
    (width, height) [px] to :func:`default_cell`.
    """
    problems = []
    if every < 1:
        problems.append(f"--atlas-frames must be at least 1 (keep every K-th frame), got {every}")
    if padding < 0:
        problems.append(f"--atlas-padding must be 0 or more pixels, got {padding}")
    if alpha not in ALPHA_MODES:
        problems.append(f"--atlas-alpha must be one of {', '.join(ALPHA_MODES)}, got {alpha!r}")
    if problems:
        return None, problems
    frames = chosen_frames(total, every)
    columns, rows = grid or default_grid(len(frames))
    if columns * rows < len(frames):
        fits, needed = default_grid(len(frames)), -(-total // (columns * rows))
        every_k = f"--atlas-frames {needed}" if needed > every else ""
        options = [f"--atlas-grid {fits[0]}x{fits[1]}", every_k, f"--frames {columns * rows * every}"]
        kept = f"every {every}{_ordinal(every)} of {total}" if every > 1 else "all rendered"
        problems.append(f"{len(frames)} frames ({kept}) do not fit the {columns}x{rows} grid's "
                        f"{columns * rows} cells; pass {' or '.join(o for o in options if o)}")
    cell_width, cell_height = cell or default_cell(width, height, columns, rows, padding)
    if cell is not None and (cell_width > width or cell_height > height):
        problems.append(f"--atlas-cell {cell_width}x{cell_height} is larger than the {width}x{height} frames; a "
                        "cell is a frame shrunk, never enlarged (render a larger --size)")
    atlas_width, atlas_height = columns * (cell_width + 2 * padding), rows * (cell_height + 2 * padding)
    if max(atlas_width, atlas_height) > MAX_ATLAS_SIDE:
        problems.append(f"the atlas would be {atlas_width}x{atlas_height} px, over the {MAX_ATLAS_SIDE} px most "
                        "GPUs take; pass a smaller --atlas-cell, --atlas-frames K to keep every K-th frame, or "
                        "fewer --frames")
    if problems:
        return None, problems
    return AtlasLayout(columns=columns, rows=rows, cell_width=cell_width, cell_height=cell_height,
                       padding=padding, alpha=alpha, source_frames=frames, source_fps=float(fps), every=every,
                       source_width=width, source_height=height, scene=scene), []


def _ordinal(n: int) -> str:
    return "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decoding, encoded [0, 1] to linear [0, 1] (float32)."""
    return np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4).astype(np.float32)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 encoding, linear [0, 1] to encoded [0, 1] (float32)."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear,
                    1.055 * np.power(linear, 1.0 / 2.4) - 0.055).astype(np.float32)


def _levels(values: np.ndarray) -> np.ndarray:
    """[0, 1] -> uint8, rounded half up."""
    return np.floor(np.clip(values, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def cell_pixels(frame: np.ndarray, width: int, height: int, alpha: str = "straight") -> np.ndarray:
    """A frame as an atlas cell: (H, W, 4) uint8 straight sRGB -> (height, width, 4) uint8 in ``alpha`` mode.

    Premultiplied in linear light, box-filtered per channel, then stored
    straight or premultiplied; colour under an alpha that rounds to 0 is
    black, as the renderer leaves it.
    """
    if frame.ndim != 3 or frame.shape[2] != 4 or frame.dtype != np.uint8:
        raise ValueError(f"an atlas cell is made of an (H, W, 4) uint8 frame, got {frame.shape} {frame.dtype}")
    rgba = frame.astype(np.float32) / 255.0
    premultiplied = np.empty_like(rgba)
    premultiplied[..., :3] = srgb_decode(rgba[..., :3]) * rgba[..., 3:4]
    premultiplied[..., 3] = rgba[..., 3]
    if (width, height) != (frame.shape[1], frame.shape[0]):
        premultiplied = np.stack([np.asarray(Image.fromarray(np.ascontiguousarray(premultiplied[..., c]), "F")
                                             .resize((width, height), Image.Resampling.BOX))
                                  for c in range(4)], axis=-1)
    coverage = _levels(premultiplied[..., 3])
    if alpha == "premultiplied":
        colour = srgb_encode(premultiplied[..., :3])
    else:
        a = premultiplied[..., 3:4]
        colour = srgb_encode(np.where(a > 0.0, premultiplied[..., :3] / np.maximum(a, 1e-12), 0.0))
    cell = np.empty((height, width, 4), np.uint8)
    cell[..., :3] = np.where(coverage[..., None] > 0, _levels(colour), 0)
    cell[..., 3] = coverage
    return cell


def compose(layout: AtlasLayout, cells: dict[int, np.ndarray]) -> np.ndarray:
    """(height, width, 4) uint8 atlas of ``cells`` (source frame number -> cell); gutters and empty cells clear."""
    atlas = np.zeros((layout.height, layout.width, 4), np.uint8)
    for slot, frame in enumerate(layout.source_frames):
        x, y = layout.cell_origin(slot)
        atlas[y:y + layout.cell_height, x:x + layout.cell_width] = cells[frame]
    return atlas


def sidecar_text(layout: AtlasLayout, image: str) -> str:
    """The JSON beside the atlas ``image``: one field a line."""
    fields = layout.to_json(image)
    return "{\n" + ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in fields.items()) + "\n}\n"


def save_cells(path: Path, layout: AtlasLayout, cells: dict[int, np.ndarray]) -> None:
    """Write the cells gathered so far, with the layout, to ``path`` atomically and durably."""
    frames = sorted(cells)
    stack = np.stack([cells[f] for f in frames]) if frames else \
        np.zeros((0, layout.cell_height, layout.cell_width, 4), np.uint8)
    header = np.frombuffer(json.dumps(layout.to_json("")).encode(), np.uint8)
    write_durably(path, lambda handle: np.savez(handle, frames=np.asarray(frames, np.int64), cells=stack,
                                                **{_HEADER: header}))


def read_cells_layout(path: Path) -> AtlasLayout:
    """The layout saved with the cells at ``path``; one-line :class:`EmberError` if it cannot be read."""
    with _opened(path) as data:
        try:
            return AtlasLayout.from_json(json.loads(bytes(data[_HEADER]).decode()))
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise EmberError(f"{path} cannot be read as the cells of an atlas ({error})") from None


def load_cells(path: Path, before: int) -> dict[int, np.ndarray]:
    """The cells saved at ``path`` of the frames numbered below ``before`` (source frame number -> cell)."""
    with _opened(path) as data:
        frames, stack = data["frames"], data["cells"]
        return {int(f): stack[k].copy() for k, f in enumerate(frames) if f < before}


def _opened(path: Path):
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise EmberError(f"{path} cannot be read: {str(error).splitlines()[0] or type(error).__name__}") from None


class FlipbookAtlas(FrameSink):
    """Gathers the chosen frames of a transparent render as cells and writes the atlas and its JSON at the end.

    Attributes:
        layout: where each frame goes.
        cells: source frame number -> (cell_height, cell_width, 4) uint8 cell, so far.
        progress: where :meth:`flush` saves the cells (``None``: nowhere, no checkpoints are kept).
    """

    name = "atlas"

    def __init__(self, path: Path, layout: AtlasLayout, progress: Path | None = None,
                 cells: dict[int, np.ndarray] | None = None):
        super().__init__(path, planned=layout.frames)
        self.layout = layout
        self.progress = Path(progress) if progress is not None else None
        self.cells: dict[int, np.ndarray] = dict(cells or {})
        self._wanted = set(layout.source_frames)

    @property
    def sidecar(self) -> Path:
        return sidecar_path(self.path)

    @property
    def _sidecar_partial(self) -> Path:
        return self.sidecar.with_name(self.sidecar.name + ".tmp")

    def __enter__(self) -> "FlipbookAtlas":
        self._sidecar_partial.unlink(missing_ok=True)  # left by a process killed while writing
        super().__enter__()
        return self

    def flush(self) -> None:
        """Wait for the queued frames and, when checkpoints are kept, save the cells so far durably."""
        super().flush()
        if self.progress is not None:
            save_cells(self.progress, self.layout, self.cells)

    def _handle(self, index: int, image: np.ndarray) -> None:
        if index in self._wanted:
            self.cells[index] = cell_pixels(image, self.layout.cell_width, self.layout.cell_height,
                                            self.layout.alpha)

    def _ready(self) -> bool:
        return self._wanted.issubset(self.cells)

    def _encode(self, partial: Path) -> None:
        with open(partial, "wb") as stream:
            Image.fromarray(compose(self.layout, self.cells), "RGBA").save(
                stream, format="PNG", compress_level=PNG_COMPRESSION)
        self._sidecar_partial.write_text(sidecar_text(self.layout, self.path.name), encoding="utf-8")
        self.sidecar.unlink(missing_ok=True)  # an earlier JSON never describes the new PNG

    def __exit__(self, kind, value, traceback) -> None:
        super().__exit__(kind, value, traceback)
        if self.finished:
            os.replace(self._sidecar_partial, self.sidecar)

    def _abandon(self) -> None:
        try:
            super()._abandon()
        finally:
            self._sidecar_partial.unlink(missing_ok=True)

    def report(self) -> str:
        layout = self.layout
        if not self.finished:
            missing = [f for f in layout.source_frames if f not in self.cells]
            saved = " (its cells so far are saved with the checkpoint)" if self.progress is not None else ""
            why = f": the render stopped before frame {missing[0]}{saved}" if missing else ""
            return f"atlas         {self.path} not written{why}"
        size = self.path.stat().st_size
        return (f"atlas         {self.path} and {self.sidecar.name}: {layout.frames} frames in {layout.columns}x"
                f"{layout.rows} cells of {layout.cell_width}x{layout.cell_height} px (+{layout.padding} px "
                f"gutters), {layout.width}x{layout.height} px, {layout.alpha} alpha, {layout.fps:g} fps, "
                f"{size / 2**20:.2f} MiB")
