"""A signed distance grid baked from a closed triangle mesh, in NumPy, once per collider.

The grid samples the signed distance to the mesh surface at the corners of
cubic cells (negative inside); a kernel reads it back by trilinear
interpolation (:mod:`engine.sim.collide.mesh`). Two facts are baked:

* the unsigned distance of each grid point to the nearest triangle: exact
  (the distance to the triangle's plane where the point projects inside it,
  else to the nearest of its three edges; Ericson, "Real-Time Collision
  Detection", 2005, §5.1.5, in its region form) for every point within
  :data:`BAND` cells (and the margin) of a triangle's bounding box, which is
  every point a contact or a push-out in one substep reads; farther out, a
  chamfer estimate spread from that band (:func:`spread`), which keeps the
  sign and the direction away from the surface;
* the sign, by ray parity: along each grid line parallel to x, the crossings
  of the line with the triangles are counted, and a point is inside where an
  odd number lie beyond it (Jordan's theorem for a closed surface). The lines
  are moved by a fixed, irrational fraction of a cell, off the vertices and
  edges a grid-aligned mesh puts on the grid lines, so no crossing counts
  twice; the sign is taken at the moved line, the distance at the point.

A mesh must be closed (every edge shared by exactly two triangles) for
inside to mean anything; :func:`check_closed` refuses it otherwise.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from engine.errors import EmberError

#: Point-triangle pairs evaluated in one NumPy chunk (about 60 MB of float64 temporaries).
CHUNK_PAIRS = 1 << 19
#: Cells past a triangle's bounding box within which its distance is exact (more where the margin is wider).
BAND = 2
#: The parity lines' offset from the grid lines, in cells (irrational, so off any grid-aligned edge).
LINE_SHIFT = (np.sqrt(2.0) - 1.0) * 1e-3, (np.sqrt(3.0) - 1.0) * 1e-3


@dataclass(frozen=True, eq=False)
class DistanceGrid:
    """Signed distances [m] at the corners of a grid of cubic cells.

    Attributes:
        origin: (3,) position [m] of corner (0, 0, 0).
        cell: the cells' side [m].
        values: (nx, ny, nz) float32 signed distance at corner (i, j, k), which
            lies at ``origin + cell · (i, j, k)``; negative inside the mesh.
    """

    origin: np.ndarray
    cell: float
    values: np.ndarray

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.values.shape)

    def sample(self, points: np.ndarray) -> np.ndarray:
        """The trilinear interpolation at ``points`` (N, 3) [m], as the kernel reads it (tests; inside the grid)."""
        g = (np.asarray(points, float) - self.origin) / self.cell
        i = np.clip(np.floor(g).astype(int), 0, np.array(self.shape) - 2)
        f = g - i
        out = np.zeros(len(g))
        for corner in range(8):
            o = np.array([corner & 1, (corner >> 1) & 1, (corner >> 2) & 1])
            weight = np.prod(np.where(o == 1, f, 1.0 - f), axis=1)
            out += weight * self.values[i[:, 0] + o[0], i[:, 1] + o[1], i[:, 2] + o[2]]
        return out


def check_closed(triangles: np.ndarray, name: str) -> None:
    """Refuse a mesh some edge of which does not border exactly two triangles (it has no inside)."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _unique, counts = np.unique(edges, axis=0, return_counts=True)
    open_edges = int(np.count_nonzero(counts != 2))
    if open_edges:
        raise EmberError(f"{name} must be a closed mesh to collide (every edge shared by two triangles); "
                         f"{open_edges} edges are not: close it, or collide with a Heightfield or a Box")


def _blocks(lo: np.ndarray, hi: np.ndarray, limit) -> tuple[np.ndarray, np.ndarray]:
    """Every (item, grid index) pair of the index boxes [lo, hi] (M, d), clipped to [0, limit): (P,), (P, d)."""
    lo = np.clip(lo, 0, np.asarray(limit) - 1)
    hi = np.clip(hi, 0, np.asarray(limit) - 1)
    sizes = np.maximum(hi - lo + 1, 0)
    counts = np.prod(sizes, axis=1)
    item = np.repeat(np.arange(len(lo)), counts)
    local = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    index = np.empty((len(item), lo.shape[1]), np.int64)
    for axis in range(lo.shape[1] - 1, -1, -1):  # the last axis varies fastest
        size = sizes[item, axis]
        index[:, axis] = lo[item, axis] + local % size
        local //= size
    return item, index


def band_distance(origin: np.ndarray, cell: float, shape: tuple, corners: np.ndarray, band: int) -> np.ndarray:
    """(nx, ny, nz) distance [m] to the nearest triangle of ``corners`` (T, 3, 3) at every grid point
    within ``band`` cells of a triangle's bounding box, exact; ``inf`` elsewhere."""
    lo = np.floor((corners.min(axis=1) - origin) / cell).astype(np.int64) - band
    hi = np.ceil((corners.max(axis=1) - origin) / cell).astype(np.int64) + band
    best = np.full(shape, np.inf)
    triangles = _Triangles.of(corners)
    start = 0
    per_chunk = []  # triangles in runs of at most CHUNK_PAIRS pairs
    counts = np.prod(np.maximum(np.minimum(hi, np.array(shape) - 1) - np.maximum(lo, 0) + 1, 0), axis=1)
    total = 0
    for t, n in enumerate(counts):
        if total and total + n > CHUNK_PAIRS:
            per_chunk.append((start, t))
            start, total = t, 0
        total += n
    per_chunk.append((start, len(corners)))
    for first, last in per_chunk:
        item, index = _blocks(lo[first:last], hi[first:last], shape)
        points = origin + cell * index
        d = _pair_squared_distance(points, triangles, item + first)
        flat = np.ravel_multi_index(index.T, shape)
        order = np.argsort(flat, kind="stable")
        flat, d = flat[order], d[order]
        starts = np.flatnonzero(np.diff(flat, prepend=-1))
        view = best.reshape(-1)
        view[flat[starts]] = np.minimum(view[flat[starts]], np.minimum.reduceat(d, starts))
    return np.sqrt(best)


@dataclass(frozen=True)
class _Triangles:
    """What the distance of a point to each triangle needs that the point does not change: (T, ...) arrays."""

    corners: np.ndarray  # (T, 3, 3)
    unit: np.ndarray  # (T, 3) unit normal (zero for a degenerate triangle)
    inward: np.ndarray  # (T, 3, 3) per edge u -> w: n × (w − u), pointing into the triangle in its plane
    edge: np.ndarray  # (T, 3, 3) per edge: w − u
    inverse_length2: np.ndarray  # (T, 3) per edge: 1 / |w − u|² (0 for a zero edge)

    @classmethod
    def of(cls, corners: np.ndarray) -> "_Triangles":
        a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
        normal = np.cross(b - a, c - a)
        length = np.linalg.norm(normal, axis=1)
        unit = normal / np.where(length > 0.0, length, 1.0)[:, None]
        edge = np.stack([b - a, c - b, a - c], axis=1)
        length2 = np.einsum("tej,tej->te", edge, edge)
        return cls(corners, unit, np.cross(unit[:, None, :], edge), edge,
                   np.where(length2 > 0.0, 1.0 / np.where(length2 > 0.0, length2, 1.0), 0.0))


def _pair_squared_distance(p: np.ndarray, triangles: _Triangles, item: np.ndarray) -> np.ndarray:
    """Squared distance of each point ``p`` (P, 3) to triangle ``item`` (P,) of ``triangles``: (P,)."""
    corners = triangles.corners[item]
    unit = triangles.unit[item]
    height = np.einsum("ij,ij->i", p - corners[:, 0], unit)
    foot = p - height[:, None] * unit
    # Inside where the foot lies on the inner side of all three edges (a degenerate triangle never is).
    inside = np.einsum("ij,ij->i", unit, unit) > 0.0
    inward, edge, inverse_length2 = triangles.inward[item], triangles.edge[item], triangles.inverse_length2[item]
    out = np.full(len(p), np.inf)
    for e in range(3):
        u = corners[:, e]
        inside &= np.einsum("ij,ij->i", foot - u, inward[:, e]) >= 0.0
        t = np.clip(np.einsum("ij,ij->i", p - u, edge[:, e]) * inverse_length2[:, e], 0.0, 1.0)
        offset = p - u - t[:, None] * edge[:, e]
        np.minimum(out, np.einsum("ij,ij->i", offset, offset), out=out)
    return np.where(inside, height * height, out)


def spread(distance: np.ndarray, cell: float) -> np.ndarray:
    """Fill the ``inf`` of ``distance`` with the city-block path length [m] from the band around them.

    Sweeps forward and back along each axis in turn (a chamfer transform with
    the six face neighbours; Rosenfeld and Pfaltz, "Sequential operations in
    digital picture processing", J. ACM 13, 1966): the result is at least the
    true distance and at most √3 times it, which is all the far field needs,
    the sign and a gradient that points away from the surface.
    """
    out = distance.copy()
    for axis in range(3):
        moved = np.moveaxis(out, axis, 0)  # a view: sweeping it sweeps ``out``
        for i in range(1, len(moved)):
            np.minimum(moved[i], moved[i - 1] + cell, out=moved[i])
        for i in range(len(moved) - 2, -1, -1):
            np.minimum(moved[i], moved[i + 1] + cell, out=moved[i])
    return out


def inside_by_parity(origin: np.ndarray, cell: float, shape: tuple, corners: np.ndarray) -> np.ndarray:
    """(nx, ny, nz) bool: whether each grid point lies inside the closed mesh ``corners`` (T, 3, 3).

    Each line j, k runs along +x at y = origin.y + cell (j + shift), z likewise;
    a triangle crosses it where the line's (y, z) has non-negative barycentric
    coordinates in the triangle's projection on the yz-plane.
    """
    nx, ny, nz = shape
    ys = origin[1] + cell * (np.arange(ny) + LINE_SHIFT[0])
    zs = origin[2] + cell * (np.arange(nz) + LINE_SHIFT[1])
    xs = origin[0] + cell * np.arange(nx)
    beyond = np.zeros((ny, nz, nx + 1), np.int32)  # +1 at 0 and -1 past the crossing: a prefix sum counts
    for a, b, c in corners:
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        j = np.nonzero((ys >= lo[1]) & (ys <= hi[1]))[0]
        k = np.nonzero((zs >= lo[2]) & (zs <= hi[2]))[0]
        if not len(j) or not len(k):
            continue
        jj, kk = np.meshgrid(j, k, indexing="ij")
        y, z = ys[jj], zs[kk]
        det = (b[1] - a[1]) * (c[2] - a[2]) - (c[1] - a[1]) * (b[2] - a[2])
        if det == 0.0:
            continue  # edge-on to every x line: it crosses none
        w1 = ((y - a[1]) * (c[2] - a[2]) - (c[1] - a[1]) * (z - a[2])) / det
        w2 = ((b[1] - a[1]) * (z - a[2]) - (y - a[1]) * (b[2] - a[2])) / det
        hit = (w1 >= 0.0) & (w2 >= 0.0) & (w1 + w2 <= 1.0)
        if not hit.any():
            continue
        x_hit = a[0] + w1[hit] * (b[0] - a[0]) + w2[hit] * (c[0] - a[0])
        # The points before the crossing (x < x_hit) have it beyond them.
        stop = np.searchsorted(xs, x_hit)
        np.add.at(beyond, (jj[hit], kk[hit], 0), 1)
        np.add.at(beyond, (jj[hit], kk[hit], stop), -1)
    crossings = np.cumsum(beyond, axis=2)[:, :, :nx]
    return np.transpose(crossings % 2 == 1, (2, 0, 1))


def bake(vertices: np.ndarray, triangles: np.ndarray, resolution: int, pad: float, name: str) -> DistanceGrid:
    """:func:`bake_anew`, remembered for the process by the mesh's bytes, ``resolution`` and ``pad``
    (a scene is made anew at every load; its meshes seldom change)."""
    vertices = np.ascontiguousarray(vertices, float)
    triangles = np.ascontiguousarray(triangles, np.int64)
    key = (hashlib.sha256(vertices.tobytes() + b"|" + triangles.tobytes()).hexdigest(), vertices.shape,
           triangles.shape, int(resolution), float(pad))
    if key not in _BAKED:
        if len(_BAKED) >= BAKED_KEPT:
            _BAKED.pop(next(iter(_BAKED)))
        _BAKED[key] = bake_anew(vertices, triangles, resolution, pad, name)
    return _BAKED[key]


#: Grids kept by :func:`bake`, oldest first, and how many.
_BAKED: dict = {}
BAKED_KEPT = 16


def bake_anew(vertices: np.ndarray, triangles: np.ndarray, resolution: int, pad: float, name: str) -> DistanceGrid:
    """The signed distance grid of a closed mesh, ``resolution`` cells along its longest side.

    ``pad`` [m]: how far past the mesh's bounding box the grid reaches (at
    least a cell more), so that every point within ``pad`` of the surface is
    inside the grid.
    """
    vertices = np.asarray(vertices, float)
    triangles = np.asarray(triangles, np.int64)
    check_closed(triangles, name)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    cell = float((hi - lo).max()) / resolution
    if cell <= 0.0:
        raise EmberError(f"{name} is flat in every direction: it has no inside to collide with")
    margin = pad + 1.5 * cell
    origin = lo - margin
    shape = tuple(int(n) for n in np.ceil((hi + margin - origin) / cell).astype(int) + 1)
    corners = vertices[triangles]
    band = BAND + int(np.ceil(pad / cell))
    distance = spread(band_distance(origin, cell, shape, corners, band), cell)
    inside = inside_by_parity(origin, cell, shape, corners)
    values = np.where(inside, -distance, distance).astype(np.float32)
    return DistanceGrid(origin=origin, cell=cell, values=values)
