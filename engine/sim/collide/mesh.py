"""A static solid triangle mesh collider, read through a baked signed distance grid.

The grid (:mod:`.distance_grid`) is baked in NumPy the first time a world is
built with the collider, and kept on it; each world uploads it into a field of
its own. A particle or node is in contact where the trilinear distance is
below the margin; the contact normal is the normalised gradient of the same
trilinear interpolant, and the response is the planes' (:mod:`.response`).

Interpolation rounds the mesh's edges and corners by up to a cell (the
distance has a kink there that trilinear samples smooth), and a point that
moves more than half the mesh's thickness in one substep may come out of the
far side: keep ``speed · dt`` under half the thinnest part (the tests throw
particles at the presets' speeds and count none through).
"""


import functools
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim import fields
from engine.sim.collide.distance_grid import DistanceGrid, bake
from engine.sim.collide.response import check_response, respond

vec3 = ti.math.vec3

#: Grid cells along the mesh's longest side, by default.
RESOLUTION = 48


@checks.suggest_keywords
@dataclass(frozen=True, eq=False)
class MeshCollider:
    """A closed triangle mesh as a solid, in world space [m].

    Attributes:
        vertices: (V, 3) positions [m].
        triangles: (T, 3) vertex indices; every edge shared by two triangles.
        resolution: cells of the distance grid along the longest side of the mesh's box.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    elasticity: float = 0.2
    friction: float = 0.5
    margin: float = 0.0
    resolution: int = RESOLUTION
    name: str = "mesh"

    def __post_init__(self):
        vertices = np.asarray(self.vertices, dtype=np.float64)
        triangles = np.asarray(self.triangles)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or not len(vertices):
            raise EmberError(f"{self.name}.vertices must be an (n, 3) array, got shape {vertices.shape}")
        if not np.isfinite(vertices).all():
            raise EmberError(f"{self.name}.vertices must be finite")
        if triangles.ndim != 2 or triangles.shape[1] != 3 or not len(triangles) \
                or not np.issubdtype(triangles.dtype, np.integer):
            raise EmberError(f"{self.name}.triangles must be an (n, 3) array of vertex indices")
        if triangles.min() < 0 or triangles.max() >= len(vertices):
            raise EmberError(f"{self.name}.triangles refers to a vertex it does not have")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "triangles", triangles.astype(np.int64))
        check_response(self, self.name)
        checks.count(f"{self.name}.resolution", self.resolution, minimum=4, maximum=256)

    @functools.cached_property
    def distance_grid(self) -> DistanceGrid:
        """The baked grid (once per collider: a frozen spec, so it cannot go stale)."""
        return bake(self.vertices, self.triangles, self.resolution, self.margin, self.name)

    def layout(self) -> list:
        """The field a world allocates for the grid."""
        return [(fields.FieldSpec("distance", ti.f32), self.distance_grid.shape)]

    def collide_func(self):
        """``collide(x, v) -> (x, v, hit: i32)``; allocates this world's copy of the grid."""
        grid = self.distance_grid
        (spec, shape), = self.layout()
        distance = spec.allocate(shape)
        fields.fill(distance, grid.values)
        origin, inverse_cell = tuple(float(c) for c in grid.origin), 1.0 / grid.cell
        last = tuple(n - 2 for n in shape)  # the last cell's low corner
        margin, e, mu = self.margin, self.elasticity, self.friction

        @ti.func
        def collide(x: vec3, v: vec3):
            g = (x - vec3(origin)) * inverse_cell
            hit = 0
            if all(g >= 0.0) and all(g <= vec3(last) + 1.0):
                i = ti.min(ti.cast(ti.floor(g), ti.i32), ti.Vector(last))
                f = g - ti.cast(i, float)
                # Trilinear value and its gradient (the derivative of the interpolant, in cells).
                value, gradient = 0.0, vec3(0.0)
                for corner in ti.static(range(8)):
                    o = ti.static((corner & 1, (corner >> 1) & 1, (corner >> 2) & 1))
                    weights = vec3(f.x if o[0] else 1.0 - f.x, f.y if o[1] else 1.0 - f.y,
                                   f.z if o[2] else 1.0 - f.z)
                    signs = vec3(1.0 if o[0] else -1.0, 1.0 if o[1] else -1.0, 1.0 if o[2] else -1.0)
                    d = ti.cast(distance[i.x + o[0], i.y + o[1], i.z + o[2]], float)
                    value += d * weights.x * weights.y * weights.z
                    gradient += d * signs * vec3(weights.y * weights.z, weights.x * weights.z,
                                                 weights.x * weights.y)
                if value < margin:
                    hit = 1
                    n = vec3(0.0, 1.0, 0.0)  # a flat spot of the interpolant (deep inside): push up
                    if gradient.norm() > 1e-12:
                        n = gradient.normalized()
                    x, v = respond(x, v, n, value - margin, e, mu)
            return x, v, hit
        return collide
