"""The layout of a baked flipbook atlas, and the JSON file that describes it beside the PNG.

``ember render --format atlas`` writes it (:mod:`engine.outputs.atlas`) and
:meth:`engine.render.textures.Flipbook.from_atlas` reads it back, so both
sides share this one description.

An atlas is a grid of ``columns`` × ``rows`` cells, filled row by row from
the top-left. Each cell holds one frame of ``cell_width`` × ``cell_height``
pixels inside a clear gutter of ``padding`` pixels on every side, so the
cells lie ``cell_width + 2 padding`` apart and two frames are ``2 padding``
pixels apart (see :data:`DEFAULT_PADDING` for why). Colour is 8-bit sRGB;
``alpha`` says whether it is straight or premultiplied (in linear light,
then sRGB-encoded, so a GPU that decodes the sRGB texture gets the
premultiplied linear colour that ``One, OneMinusSrcAlpha`` blending expects).

The JSON (version 1) holds::

    format         "ember-flipbook-atlas"
    version        1
    image          the PNG's file name, in the JSON's folder
    size           [width, height] of the atlas [px]
    columns, rows  the grid
    cell           [width, height] of a frame [px], the gutter left out
    padding        clear pixels on each side of every cell [px]
    stride         [width, height] from one cell to the next [px]: cell + 2 padding
    frames         cells that hold frames: the first ``frames`` in order
    order          "row-major from the top-left"
    fps            frames per second of the baked frames: the scene's fps / every
    alpha          "straight" or "premultiplied"
    color          "sRGB"
    cells          [x, y, width, height] of each frame in playing order [px, from the top-left]
    every          every how many rendered frames one was kept
    source_frames  the rendered frame number of each cell
    source_fps     the scene's frames per second
    source_size    [width, height] of the rendered frames [px]
    scene          the scene's name
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from engine.errors import EmberError

#: The ``format`` field of every atlas JSON, and the version this engine writes and reads.
ATLAS_FORMAT, ATLAS_VERSION = "ember-flipbook-atlas", 1

#: How colour is stored under alpha.
ALPHA_MODES = ("straight", "premultiplied")

#: Clear pixels on each side of a cell. A texel of mip level m averages 2^m
#: pixels and bilinear filtering reads one texel past the sample, so a sample
#: at a frame's edge reaches 2^(m+1) pixels out; two frames 2 P apart stay
#: apart down to the level with 2^m = P: 8 keeps levels 0 to 3 (a cell / 8)
#: clean.
DEFAULT_PADDING = 8

#: Playing order of the cells, as the JSON states it.
ORDER = "row-major from the top-left"


@dataclass(frozen=True)
class AtlasLayout:
    """Where each baked frame lies in an atlas, and how to play it.

    Attributes:
        columns, rows: the grid.
        cell_width, cell_height: a frame's pixels, gutter left out [px].
        padding: clear gutter on each side of every cell [px].
        alpha: one of :data:`ALPHA_MODES`.
        source_frames: the rendered frame number of each cell, in playing order.
        source_fps: the scene's frame rate [frames/s].
        every: one rendered frame in ``every`` is kept.
        source_width, source_height: size of the rendered frames [px].
        scene: the scene's name.
    """

    columns: int
    rows: int
    cell_width: int
    cell_height: int
    padding: int
    alpha: str
    source_frames: tuple[int, ...]
    source_fps: float
    every: int
    source_width: int
    source_height: int
    scene: str = ""

    @property
    def frames(self) -> int:
        """Cells that hold frames."""
        return len(self.source_frames)

    @property
    def stride(self) -> tuple[int, int]:
        """(x, y) from one cell to the next [px]."""
        return self.cell_width + 2 * self.padding, self.cell_height + 2 * self.padding

    @property
    def width(self) -> int:
        """Atlas width [px]."""
        return self.columns * self.stride[0]

    @property
    def height(self) -> int:
        """Atlas height [px]."""
        return self.rows * self.stride[1]

    @property
    def fps(self) -> float:
        """Frame rate of the baked frames [frames/s]."""
        return self.source_fps / self.every

    def cell_origin(self, slot: int) -> tuple[int, int]:
        """(x, y) of the top-left pixel of frame ``slot``'s pixels (inside the gutter) [px]."""
        row, column = divmod(slot, self.columns)
        return column * self.stride[0] + self.padding, row * self.stride[1] + self.padding

    def to_json(self, image: str) -> dict:
        """The JSON description, ``image`` being the PNG's file name."""
        cells = [[*self.cell_origin(k), self.cell_width, self.cell_height] for k in range(self.frames)]
        return {
            "format": ATLAS_FORMAT, "version": ATLAS_VERSION, "image": image,
            "size": [self.width, self.height], "columns": self.columns, "rows": self.rows,
            "cell": [self.cell_width, self.cell_height], "padding": self.padding, "stride": list(self.stride),
            "frames": self.frames, "order": ORDER, "fps": self.fps, "alpha": self.alpha, "color": "sRGB",
            "cells": cells, "every": self.every, "source_frames": list(self.source_frames),
            "source_fps": self.source_fps, "source_size": [self.source_width, self.source_height],
            "scene": self.scene,
        }

    @classmethod
    def from_json(cls, data: dict) -> "AtlasLayout":
        """The layout of a JSON description (:meth:`to_json`); ``KeyError``, ``TypeError`` or
        ``ValueError`` when it is not one."""
        return cls(columns=int(data["columns"]), rows=int(data["rows"]), cell_width=int(data["cell"][0]),
                   cell_height=int(data["cell"][1]), padding=int(data["padding"]), alpha=str(data["alpha"]),
                   source_frames=tuple(int(f) for f in data["source_frames"]),
                   source_fps=float(data["source_fps"]), every=int(data["every"]),
                   source_width=int(data["source_size"][0]), source_height=int(data["source_size"][1]),
                   scene=str(data.get("scene", "")))


def read_atlas_json(path: str | Path) -> tuple[AtlasLayout, Path]:
    """The layout in the atlas JSON at ``path`` and the path of its PNG; one-line :class:`EmberError`
    when the file is missing, is not an atlas JSON, or is of another version."""
    path = Path(path)
    if not path.is_file():
        raise EmberError(f"Flipbook.from_atlas: no atlas JSON at {str(path)!r}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise EmberError(f"Flipbook.from_atlas: {str(path)!r} is not JSON ({error})") from None
    if not isinstance(data, dict) or data.get("format") != ATLAS_FORMAT:
        raise EmberError(f"Flipbook.from_atlas: {str(path)!r} is not a flipbook atlas JSON "
                         f"(its format is not {ATLAS_FORMAT!r})")
    if data.get("version") != ATLAS_VERSION:
        raise EmberError(f"Flipbook.from_atlas: {str(path)!r} is version {data.get('version')}, this engine reads "
                         f"version {ATLAS_VERSION}")
    try:
        layout = AtlasLayout.from_json(data)
        image = path.parent / str(data["image"])
    except (KeyError, TypeError, ValueError, IndexError) as error:
        raise EmberError(f"Flipbook.from_atlas: {str(path)!r} lacks or mangles field {error}") from None
    if layout.alpha not in ALPHA_MODES:
        raise EmberError(f"Flipbook.from_atlas: {str(path)!r} has alpha {layout.alpha!r}, not one of "
                         f"{', '.join(ALPHA_MODES)}")
    return layout, image
