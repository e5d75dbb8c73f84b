"""A static heightfield collider: everything below a bilinear surface y = h(x, z) is solid.

The heights sit on a regular grid over a rectangle of the xz-plane; between
grid points the surface is their bilinear interpolation. A point below the
surface (by more than the margin, measured along the surface's normal, which
is the tangent plane's distance) is pushed out along that normal, and the
response is the planes' (:mod:`.response`). Nothing collides outside the
rectangle. Since the solid reaches down without end, no speed tunnels
through it.
"""


from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim import fields
from engine.sim.collide.response import check_response, respond

vec2, vec3 = ti.math.vec2, ti.math.vec3


def check_heights(name: str, heights) -> np.ndarray:
    """``heights`` as an (nz, nx) float64 array of at least 2 × 2 finite values."""
    array = np.asarray(heights, dtype=np.float64)
    if array.ndim != 2 or min(array.shape) < 2:
        raise EmberError(f"{name} must be a 2-d grid of at least 2 x 2 heights, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise EmberError(f"{name} must be finite")
    return array


@checks.suggest_keywords
@dataclass(frozen=True, eq=False)
class HeightfieldCollider:
    """Solid ground below heights [m] over the rectangle from ``low`` to ``high`` = (x, z) [m].

    Attributes:
        heights: (nz, nx) heights [m]: row r at z = low.z + r (high.z - low.z) / (nz - 1),
            column c likewise along x.
    """

    heights: np.ndarray
    low: tuple[float, float] = (-5.0, -5.0)
    high: tuple[float, float] = (5.0, 5.0)
    elasticity: float = 0.2
    friction: float = 0.5
    margin: float = 0.0
    name: str = "heightfield"

    def __post_init__(self):
        object.__setattr__(self, "heights", check_heights(f"{self.name}.heights", self.heights))
        low, high = rectangle(self.name, self.low, self.high)
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        check_response(self, self.name)

    def layout(self) -> list:
        """The field a world allocates for the heights."""
        return [(fields.FieldSpec("heights", ti.f32), self.heights.shape)]

    def collide_func(self):
        """``collide(x, v) -> (x, v, hit: i32)``; allocates this world's copy of the heights."""
        (spec, shape), = self.layout()
        grid = spec.allocate(shape)
        fields.fill(grid, self.heights.astype(np.float32))
        rows, columns = shape
        low = self.low
        per_metre = ((columns - 1) / (self.high[0] - low[0]), (rows - 1) / (self.high[1] - low[1]))
        margin, e, mu = self.margin, self.elasticity, self.friction

        @ti.func
        def collide(x: vec3, v: vec3):
            g = vec2((x.x - low[0]) * per_metre[0], (x.z - low[1]) * per_metre[1])  # (column, row)
            hit = 0
            if 0.0 <= g.x <= columns - 1.0 and 0.0 <= g.y <= rows - 1.0:
                c, r = ti.min(ti.i32(g.x), columns - 2), ti.min(ti.i32(g.y), rows - 2)
                fx, fz = g.x - c, g.y - r
                h00, h01 = ti.cast(grid[r, c], float), ti.cast(grid[r, c + 1], float)
                h10, h11 = ti.cast(grid[r + 1, c], float), ti.cast(grid[r + 1, c + 1], float)
                h = (h00 * (1.0 - fx) + h01 * fx) * (1.0 - fz) + (h10 * (1.0 - fx) + h11 * fx) * fz
                slope_x = ((h01 - h00) * (1.0 - fz) + (h11 - h10) * fz) * per_metre[0]
                slope_z = ((h10 - h00) * (1.0 - fx) + (h11 - h01) * fx) * per_metre[1]
                n = vec3(-slope_x, 1.0, -slope_z).normalized()
                depth = (x.y - h) * n.y - margin  # the tangent plane's distance, less the margin
                if depth < 0.0:
                    hit = 1
                    x, v = respond(x, v, n, depth, e, mu)
            return x, v, hit
        return collide


def rectangle(name: str, low, high) -> tuple[tuple[float, float], tuple[float, float]]:
    """``low`` and ``high`` as (x, z) pairs with low below high on both axes."""
    pairs = []
    for label, value in (("low", low), ("high", high)):
        try:
            pair = tuple(float(c) for c in value)
        except (TypeError, ValueError):
            raise EmberError(f"{name}.{label} must be two numbers (x, z), got {value!r}") from None
        if len(pair) != 2:
            raise EmberError(f"{name}.{label} must be two numbers (x, z), got {len(pair)}")
        for c in pair:
            checks.finite(f"{name}.{label}", c)
        pairs.append(pair)
    if pairs[0][0] >= pairs[1][0] or pairs[0][1] >= pairs[1][1]:
        raise EmberError(f"{name}.low must be below {name}.high in x and z, got {pairs[0]} and {pairs[1]}")
    return pairs[0], pairs[1]
