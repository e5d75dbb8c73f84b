"""An image as a surface pattern: a PNG laid over uv, repeating, box-filtered through a summed-area table.

A surface pattern answers the mean colour over a box of uv (the pixel's
footprint, :mod:`engine.render.geometry`). For an image that mean comes from
its summed-area table (Crow, "Summed-area tables for texture mapping",
SIGGRAPH 1984): S[i, j] is the sum of the texels below row i and left of
column j, and the integral of the piecewise-constant image from the origin
to any point is S interpolated bilinearly there (within a texel the
integral is bilinear in the point), so the mean over any box is four such
reads, however large the box. The image repeats: the integral to a point
past a tile is the whole tiles' columns and rows plus the remainder. Colours
are stored less the image's mean, which keeps the sums near zero and their
float32 rounding small however many texels they add.

A box under four texels a side is read as a bilinear sample of the texels
at its centre instead: there the table's float32 rounding, divided by the
box's small area, would show, and a bilinear sample of a box that small
differs from its mean by less than the texels vary over it. uv (0, 0) is the
image's bottom-left corner and (1, 1) its top-right.
"""

import functools
import os
from dataclasses import dataclass

import numpy as np
import taichi as ti
from PIL import Image

from engine import checks
from engine.errors import EmberError
from engine.render.textures import open_rgba
from engine.sim import fields

vec2, vec3 = ti.math.vec2, ti.math.vec3

#: Texels a side an image is read at most (larger ones are resampled down to fit).
MAX_SIDE = 1024
#: Boxes narrower than this [texels] on either axis are read as a bilinear sample at their centre.
TABLE_FROM = 4.0


def summed_area(texels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mean colour (3,), the (H + 1, W + 1, 3) float64 summed-area table of ``texels`` (H, W, 3) less it)."""
    mean = texels.reshape(-1, 3).mean(axis=0)
    table = np.zeros((texels.shape[0] + 1, texels.shape[1] + 1, 3))
    table[1:, 1:] = np.cumsum(np.cumsum(texels - mean, axis=0), axis=1)
    return mean, table


@checks.suggest_keywords
@dataclass(frozen=True)
class Picture:
    """An image (a PNG, or anything Pillow reads) over the uv square, repeating: a wall, a label, a map.

    Colours are decoded from sRGB to linear albedo; alpha is left out. Images over
    :data:`MAX_SIDE` texels a side are resampled to fit.
    """

    path: str

    def __post_init__(self):
        if not isinstance(self.path, (str, os.PathLike)):
            raise EmberError(f"Picture.path must be the path of an image file, got {self.path!r}")
        object.__setattr__(self, "path", os.fspath(self.path))
        self.texels()  # a missing or unreadable file is refused when the spec is made

    #: An image varies across the uv square: a surface needs its uv to shade it.
    uniform = False

    def texels(self) -> np.ndarray:
        """(H, W, 3) float64 linear colour, row 0 at the bottom (v = 0); read once."""
        return self._texels

    @functools.cached_property
    def _texels(self) -> np.ndarray:
        rgba = open_rgba("Picture", self.path)
        if min(rgba.shape[:2]) < 1:
            raise EmberError(f"Picture {self.path!r} has no pixels")
        height, width = rgba.shape[:2]
        if max(height, width) > MAX_SIDE:
            scale = MAX_SIDE / max(height, width)
            size = (max(1, round(width * scale)), max(1, round(height * scale)))
            rgba = np.stack([np.asarray(Image.fromarray(rgba[..., c], mode="F").resize(size, Image.Resampling.BOX))
                             for c in range(3)], axis=-1)
        return rgba[::-1, :, :3].astype(np.float64)

    def _table_func(self):
        """The texels and their summed-area table in fields of their own; ``integral(x, y)`` over texel
        coordinates and ``sample(x, y)``, the texels bilinearly, both repeating."""
        texels = self.texels()
        height, width = texels.shape[:2]
        mean, table = summed_area(texels)
        sums = fields.vector(3, ti.f32, table.shape[:2])
        fields.fill(sums, table.astype(np.float32))
        colors = fields.vector(3, ti.f32, (height, width))
        fields.fill(colors, texels.astype(np.float32))

        @ti.func
        def sample(x: float, y: float) -> vec3:
            """The texels bilinearly at (x, y) [texels], between texel centres, the image repeating."""
            gx, gy = x - 0.5, y - 0.5
            j0, i0 = ti.i32(ti.floor(gx)), ti.i32(ti.floor(gy))
            fx, fy = gx - j0, gy - i0
            j0, i0 = j0 % width, i0 % height  # Python's sign: a negative index wraps to the last texel
            j1, i1 = (j0 + 1) % width, (i0 + 1) % height
            low = colors[i0, j0] * (1.0 - fx) + colors[i0, j1] * fx
            high = colors[i1, j0] * (1.0 - fx) + colors[i1, j1] * fx
            return low * (1.0 - fy) + high * fy

        @ti.func
        def within(x: float, y: float) -> vec3:
            """The table bilinearly at (x, y) in [0, width] x [0, height] (texels)."""
            i = ti.min(ti.i32(y), height - 1)
            j = ti.min(ti.i32(x), width - 1)
            fy, fx = y - i, x - j
            low = sums[i, j] * (1.0 - fx) + sums[i, j + 1] * fx
            high = sums[i + 1, j] * (1.0 - fx) + sums[i + 1, j + 1] * fx
            return low * (1.0 - fy) + high * fy

        @ti.func
        def integral(x: float, y: float) -> vec3:
            """The integral of (image − mean) from (0, 0) to (x, y) [texels], the image repeating."""
            tiles_x, tiles_y = ti.floor(x / width), ti.floor(y / height)
            rest_x, rest_y = x - tiles_x * width, y - tiles_y * height
            # Whole tiles add nothing (the mean is taken out): only their edges' strips remain.
            return (tiles_x * within(float(width), rest_y) + tiles_y * within(rest_x, float(height))
                    + within(rest_x, rest_y))

        return mean, (width, height), integral, sample

    def filtered_func(self):
        """``@ti.func color(lo: vec2, hi: vec2) -> vec3``: the mean albedo over the uv box [lo, hi]."""
        mean, (width, height), integral, sample = self._table_func()
        size = vec2(width, height)

        @ti.func
        def filtered(lo: vec2, hi: vec2) -> vec3:
            a, b = lo * size, hi * size
            centre, half = 0.5 * (a + b), 0.5 * ti.abs(b - a)
            out = vec3(0.0)
            if half.x < 0.5 * TABLE_FROM or half.y < 0.5 * TABLE_FROM:
                out = sample(centre.x, centre.y)
            else:
                a, b = centre - half, centre + half
                total = integral(b.x, b.y) - integral(a.x, b.y) - integral(b.x, a.y) + integral(a.x, a.y)
                out = ti.max(vec3(mean) + total / (4.0 * half.x * half.y), 0.0)
            return out

        return filtered

    def color_func(self):
        """``@ti.func color(uv: vec2) -> vec3``: the albedo at ``uv``, bilinear between texel centres."""
        _mean, (width, height), _integral, sample = self._table_func()

        @ti.func
        def shade(uv: vec2) -> vec3:
            return sample(uv.x * width, uv.y * height)

        return shade
