"""A wedge sheet: every variant of a wedge at the same few frames, on one labelled grid, to judge side by side.

Rows and columns are the values of the first two varied parameters (the
rows also step through any further ones); with one varied parameter the
variants form a single column. Each cell is a strip of the chosen frames of
one variant, each tile labelled with its frame number and time, as on a
contact sheet (:mod:`engine.outputs.sheet`, whose tiles and labels these
are). Column values head the columns, row values stand to the left of their
row; a variant not rendered (a stopped wedge) shows an empty tile.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from engine.outputs.sheet import GAP, GAP_COLOR, _font, label_tile, over_checkerboard, shrink

#: Widest tile of a wedge sheet [px].
WEDGE_TILE_WIDTH = 240
#: Text size of the row and column headings, and of the title [px].
HEADING_SIZE = 14
#: Colour of the headings, and of an empty tile (sRGB).
HEADING_COLOR, EMPTY_COLOR = (235, 235, 235), (60, 60, 64)
#: Panel behind each variant's strip, so the strips of neighbouring columns read apart (sRGB).
CELL_COLOR = (48, 48, 52)


def tile_of(image: np.ndarray, width: int = WEDGE_TILE_WIDTH) -> Image.Image:
    """(H, W, 3|4) uint8 -> an opaque RGB tile at most ``width`` wide (transparent frames over a checkerboard)."""
    return over_checkerboard(shrink(image, width)).convert("RGB")


def compose_wedge(cells: dict, rows: list[str], columns: list[str], frames: list[int], fps: float,
                  title: str, tile_size: tuple[int, int]) -> Image.Image:
    """The sheet: RGB.

    Args:
        cells: ``(row, column) -> {frame: RGB tile}`` (a tile missing, or a cell missing, is drawn empty).
        rows, columns: the heading of each row and column (``["rate=5"]``; ``[""]`` for a single column).
        frames: the frame numbers of each strip, in order.
        tile_size: (width, height) of a tile [px].
    """
    font, small = _font(HEADING_SIZE), _font(HEADING_SIZE - 2)
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))

    def text_size(text, which=font):
        left, top, right, bottom = measure.textbbox((0, 0), text, font=which)
        return right - left, bottom - top

    tile_w, tile_h = tile_size
    strip_w = len(frames) * tile_w + (len(frames) - 1) * GAP
    label_w = max((text_size(r)[0] for r in rows if r), default=0)
    label_w = label_w + 2 * GAP if label_w else 0
    line_h = text_size("Ag")[1] + 2 * GAP
    title_h = line_h
    header_h = line_h if any(columns) else 0
    width = max(label_w + len(columns) * (strip_w + 2 * GAP) + GAP, text_size(title)[0] + 2 * GAP)
    height = title_h + header_h + len(rows) * (tile_h + 2 * GAP) + GAP
    sheet = Image.new("RGB", (width, height), GAP_COLOR)
    draw = ImageDraw.Draw(sheet)
    draw.text((GAP, GAP), title, font=font, fill=HEADING_COLOR)
    for c, heading in enumerate(columns):
        x = label_w + GAP + c * (strip_w + 2 * GAP)
        if heading:
            w, _ = text_size(heading)
            draw.text((x + (strip_w - w) // 2, title_h + GAP // 2), heading, font=font, fill=HEADING_COLOR)
    for r, heading in enumerate(rows):
        y = title_h + header_h + GAP + r * (tile_h + 2 * GAP)
        if heading:
            _, h = text_size(heading)
            draw.text((GAP, y + (tile_h - h) // 2), heading, font=font, fill=HEADING_COLOR)
        for c in range(len(columns)):
            x = label_w + GAP + c * (strip_w + 2 * GAP)
            strip = cells.get((r, c), {})
            draw.rectangle((x - GAP // 2, y - GAP // 2, x + strip_w + GAP // 2 - 1, y + tile_h + GAP // 2 - 1),
                           fill=CELL_COLOR)
            for k, frame in enumerate(frames):
                tile = strip.get(frame)
                if tile is None:
                    tile = Image.new("RGB", (tile_w, tile_h), EMPTY_COLOR)
                    ImageDraw.Draw(tile).text((GAP, GAP), "not rendered", font=small, fill=HEADING_COLOR)
                else:
                    tile = tile.copy()
                    label_tile(tile, f"#{frame}  {frame / fps:.2f} s")
                sheet.paste(tile, (x + k * (tile_w + GAP), y))
    return sheet
