"""Props: solid shapes drawn in the scene, each of which may also collide.

A prop is drawn with a pattern (:class:`~engine.render.looks.Solid`,
``Checker``, ``Stripes``) under the scene's light, through the depth buffer
with everything else opaque (:mod:`engine.render.geometry`). With
``collide=True`` (or a :class:`~engine.sim.collide.Contact` giving elasticity,
friction and margin) it is also a collider of the same shape and name, so
what is seen is what particles and cloth hit; leave it out for a backdrop.

* :class:`Ball`: a sphere, ray-traced per sample (and it casts a shadow on the floor);
* :class:`Box`: an axis-aligned box;
* :class:`Heightfield`: ground y = h(x, z) over a rectangle, from a grid of
  heights or a greyscale image (rocks, a basin, terrain);
* :class:`MeshProp`: a triangle mesh from an OBJ or a USD file, placed, scaled and turned.

Every shape but the ball is drawn as triangles (:class:`DrawnMesh`, made
once per prop); patterns are laid out in world units, ``tile`` metres to one
unit of uv, projected on the plane a face is most nearly parallel to.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field

import numpy as np
from PIL import Image, UnidentifiedImageError

from engine import checks
from engine.errors import EmberError
from engine.render.looks import PATTERNS, Solid
from engine.sim.collide import BoxCollider, HeightfieldCollider, MeshCollider, SphereCollider
from engine.sim.collide.heightfield import check_heights, rectangle
from engine.sim.collide.mesh import RESOLUTION
from engine.sim.collide.response import contact
from engine.sim.emit.obj import load_obj
from engine.sim.emit.usd_mesh import load_usd_mesh

#: File suffixes a MeshProp reads with the USD reader (the rest, as OBJ).
USD_SUFFIXES = (".usd", ".usda", ".usdc")
#: Heightfield grid points along a side that a prop draws at most (the collider keeps every height).
DRAWN_HEIGHTS = 129


@dataclass(frozen=True, eq=False)
class DrawnMesh:
    """A prop's triangles as the geometry pass draws them.

    Attributes:
        positions: (V, 3) float32 world positions [m].
        normals: (V, 3) float32 unit shading normals.
        uvs: (V, 2) float32 pattern coordinates.
        triangles: (T, 3) int32 vertex indices.
        pattern: the prop's pattern.
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    triangles: np.ndarray
    pattern: object


def _check_pattern(name: str, pattern) -> None:
    if not isinstance(pattern, PATTERNS):
        raise EmberError(f"{name}.pattern must be one of {', '.join(p.__name__ for p in PATTERNS)}, got {pattern!r}")


def _planar_uvs(positions: np.ndarray, normals: np.ndarray, tile: float) -> np.ndarray:
    """Each vertex's two world coordinates across its normal's largest axis, per ``tile`` metres."""
    axis = np.abs(normals).argmax(axis=1)
    across = np.array([[2, 1], [0, 2], [0, 1]])[axis]  # x-facing: (z, y); y-facing: (x, z); z-facing: (x, y)
    rows = np.arange(len(positions))
    return (np.stack([positions[rows, across[:, 0]], positions[rows, across[:, 1]]], axis=1) / tile)


def _flat(corners: np.ndarray, tile: float, pattern) -> DrawnMesh:
    """Triangles ``corners`` (T, 3, 3) with a vertex per corner and each face's own normal."""
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    positions = corners.reshape(-1, 3)
    normals = np.repeat(normal, 3, axis=0)
    return DrawnMesh(positions.astype(np.float32), normals.astype(np.float32),
                     _planar_uvs(positions, normals, tile).astype(np.float32),
                     np.arange(len(positions), dtype=np.int32).reshape(-1, 3), pattern)


def _smooth(positions: np.ndarray, triangles: np.ndarray, tile: float, pattern) -> DrawnMesh:
    """Shared vertices, each with the area-weighted mean of its triangles' normals."""
    corners = positions[triangles]
    face = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # length: twice the area
    normals = np.zeros_like(positions)
    for k in range(3):
        np.add.at(normals, triangles[:, k], face)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    return DrawnMesh(positions.astype(np.float32), normals.astype(np.float32),
                     _planar_uvs(positions, normals, tile).astype(np.float32), triangles.astype(np.int32), pattern)


def box_triangles(low, high) -> tuple[np.ndarray, np.ndarray]:
    """The 8 corners and 12 outward-wound triangles of the box from ``low`` to ``high``."""
    lo, hi = np.asarray(low, float), np.asarray(high, float)
    corners = np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]]
                        for i in range(8)])
    faces = ((0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5))
    return corners, np.array([t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))], np.int64)


class _Prop:
    """What every prop shares: its contact, and the collider that contact makes."""

    @property
    def collides(self) -> bool:
        return self.collide is not None

    def collider(self):
        """The collider of the same shape and name (``None`` when the prop does not collide), made once."""
        return self._collider


def _finish(prop, collider_of) -> None:
    """Check the common fields of ``prop`` and make its collider with ``collider_of(contact)``."""
    if not isinstance(prop.name, str) or not prop.name:
        raise EmberError(f"a prop's name must be a non-empty string, got {prop.name!r}")
    _check_pattern(prop.name, prop.pattern)
    object.__setattr__(prop, "collide", contact(f"{prop.name}.collide", prop.collide))
    object.__setattr__(prop, "_collider", collider_of(prop.collide) if prop.collide is not None else None)


@checks.suggest_keywords
@dataclass(frozen=True)
class Ball(_Prop):
    """A sphere of ``radius`` [m] about ``center``; its pattern's uv is longitude and latitude, each over [0, 1].

    It casts a shadow on the floor under the scene's light.
    """

    center: tuple[float, float, float]
    radius: float
    pattern: object = field(default_factory=lambda: Solid((0.7, 0.7, 0.72)))
    collide: object = None
    name: str = "ball"

    def __post_init__(self):
        object.__setattr__(self, "center", checks.vec3("ball.center", self.center))
        checks.positive("ball.radius", self.radius)
        _finish(self, lambda c: SphereCollider(self.center, self.radius, c.elasticity, c.friction, c.margin,
                                               self.name))

    def drawn_mesh(self) -> None:
        """None: a ball is ray-traced, not drawn as triangles."""
        return None


@checks.suggest_keywords
@dataclass(frozen=True)
class Box(_Prop):
    """An axis-aligned box from ``low`` to ``high`` [m] (a ledge, a step, a crate)."""

    low: tuple[float, float, float] = (-0.5, 0.0, -0.5)
    high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    pattern: object = field(default_factory=lambda: Solid((0.5, 0.5, 0.52)))
    tile: float = 1.0
    collide: object = None
    name: str = "box"

    def __post_init__(self):
        low, high = checks.vec3(f"{self.name}.low", self.low), checks.vec3(f"{self.name}.high", self.high)
        if any(a >= b for a, b in zip(low, high)):
            raise EmberError(f"{self.name}.low must be below {self.name}.high in every axis, got {low} and {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        checks.positive(f"{self.name}.tile", self.tile)
        _finish(self, lambda c: BoxCollider(low, high, c.elasticity, c.friction, c.margin, self.name))

    @functools.cached_property
    def _mesh(self) -> DrawnMesh:
        corners, triangles = box_triangles(self.low, self.high)
        return _flat(corners[triangles], self.tile, self.pattern)

    def drawn_mesh(self) -> DrawnMesh:
        return self._mesh


def _read_heights(name: str, heights, height: float) -> np.ndarray:
    """A grid of heights, or a greyscale image's path read as 0 (black) to ``height`` [m] (white)."""
    if isinstance(heights, (str, os.PathLike)):
        try:
            with Image.open(heights) as image:
                grey = np.asarray(image.convert("I;16") if image.mode.startswith("I;16") else image.convert("L"))
        except FileNotFoundError:
            raise EmberError(f"{name}.heights: no image at {heights}") from None
        except (OSError, UnidentifiedImageError) as error:
            raise EmberError(f"{name}.heights: cannot read {heights}: {error}") from None
        top = 65535.0 if grey.dtype == np.uint16 else 255.0
        return check_heights(f"{name}.heights", grey[::-1].astype(np.float64) * (height / top))
    return check_heights(f"{name}.heights", heights)


@checks.suggest_keywords
@dataclass(frozen=True, eq=False)
class Heightfield(_Prop):
    """Ground y = h(x, z) [m] over the rectangle from ``low`` to ``high`` = (x, z) [m].

    Attributes:
        heights: an (nz, nx) grid of heights [m] (row r at z = low.z + r · (high.z − low.z) / (nz − 1),
            column c likewise along x), or the path of a greyscale image (its bottom row at ``low``'s z)
            read as 0 for black to ``height`` for white.
        height: [m] of white, for an image.
        base: [m] added to every height.
    """

    heights: object
    low: tuple[float, float] = (-5.0, -5.0)
    high: tuple[float, float] = (5.0, 5.0)
    height: float = 1.0
    base: float = 0.0
    pattern: object = field(default_factory=lambda: Solid((0.45, 0.42, 0.38)))
    tile: float = 1.0
    collide: object = None
    name: str = "heightfield"

    def __post_init__(self):
        checks.finite(f"{self.name}.height", self.height)
        checks.finite(f"{self.name}.base", self.base)
        read = _read_heights(self.name, self.heights, self.height)  # checked once, the image read once
        if not isinstance(self.heights, (str, os.PathLike)):
            object.__setattr__(self, "heights", read)
        object.__setattr__(self, "_grid", read + self.base)
        low, high = rectangle(self.name, self.low, self.high)
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        checks.positive(f"{self.name}.tile", self.tile)
        _finish(self, lambda c: HeightfieldCollider(self._grid, low, high, c.elasticity, c.friction, c.margin,
                                                    self.name))

    @property
    def grid(self) -> np.ndarray:
        """(nz, nx) heights [m] as drawn and collided with: the image read, ``base`` added."""
        return self._grid

    @functools.cached_property
    def _mesh(self) -> DrawnMesh:
        rows, columns = self.grid.shape
        step_r, step_c = max(1, math.ceil(rows / DRAWN_HEIGHTS)), max(1, math.ceil(columns / DRAWN_HEIGHTS))
        r = np.unique(np.append(np.arange(0, rows, step_r), rows - 1))
        c = np.unique(np.append(np.arange(0, columns, step_c), columns - 1))
        (x0, z0), (x1, z1) = self.low, self.high
        xs = x0 + (x1 - x0) * c / (columns - 1)
        zs = z0 + (z1 - z0) * r / (rows - 1)
        h = self.grid[np.ix_(r, c)]
        xx, zz = np.meshgrid(xs, zs)
        positions = np.stack([xx.ravel(), h.ravel(), zz.ravel()], axis=1)
        # The normal of the drawn grid's own surface: (-dh/dx, 1, -dh/dz) by differences.
        dh_dz, dh_dx = np.gradient(h, zs, xs)
        normals = np.stack([-dh_dx.ravel(), np.ones(h.size), -dh_dz.ravel()], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        n = len(c)
        quads = [(i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1)
                 for i in range(len(r) - 1) for j in range(n - 1)]
        triangles = np.array([t for a, b, cc, d in quads for t in ((a, b, cc), (a, cc, d))], np.int32)
        uvs = positions[:, [0, 2]] / self.tile
        return DrawnMesh(positions.astype(np.float32), normals.astype(np.float32), uvs.astype(np.float32),
                         triangles, self.pattern)

    def drawn_mesh(self) -> DrawnMesh:
        return self._mesh


@checks.suggest_keywords
@dataclass(frozen=True, eq=False)
class MeshProp(_Prop):
    """A triangle mesh (an OBJ file, in its own units, or a USD file's mesh) scaled, turned about +y and
    moved into place.

    A world vertex is ``position + R_y(yaw) (scale ∘ v)``.

    Attributes:
        path: a Wavefront OBJ file (``.obj``), or a USD file (``.usd``, ``.usda``, ``.usdc``) whose
            ``UsdGeomMesh`` at ``prim`` is read in its world space, metres and Y up
            (:mod:`engine.sim.emit.usd_mesh`; needs ``usd-core``).
        prim: the mesh's absolute prim path in a USD file (``"/set/rock"``).
        scale: a factor, or one per axis.
        yaw: turn about +y [degrees], counter-clockwise seen from above.
        smooth: shade with vertex normals averaged over the triangles that share a vertex
            (curved surfaces); off, each face is flat (hard-edged ones).
        resolution: cells along the longest side of the collider's distance grid.
    """

    path: str
    prim: str | None = None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: object = 1.0
    yaw: float = 0.0
    smooth: bool = False
    pattern: object = field(default_factory=lambda: Solid((0.5, 0.5, 0.52)))
    tile: float = 1.0
    collide: object = None
    resolution: int = RESOLUTION
    name: str = "mesh"

    def __post_init__(self):
        if not isinstance(self.path, (str, os.PathLike)):
            raise EmberError(f"{self.name}.path must be the path of an OBJ or USD file, got {self.path!r}")
        object.__setattr__(self, "path", os.fspath(self.path))
        object.__setattr__(self, "position", checks.vec3(f"{self.name}.position", self.position))
        scale = checks.scalar_or_vec3(f"{self.name}.scale", self.scale)
        for value in np.atleast_1d(scale):
            checks.positive(f"{self.name}.scale", float(value))
        object.__setattr__(self, "scale", scale)
        checks.finite(f"{self.name}.yaw", self.yaw)
        checks.boolean(f"{self.name}.smooth", self.smooth)
        checks.positive(f"{self.name}.tile", self.tile)
        mesh = self._read()
        if not len(mesh.triangles):
            raise EmberError(f"{self.name}.path: {self.path} has no faces")
        turn = math.radians(self.yaw)
        rotation = np.array([[math.cos(turn), 0.0, math.sin(turn)], [0.0, 1.0, 0.0],
                             [-math.sin(turn), 0.0, math.cos(turn)]])
        world = (mesh.vertices * np.asarray(scale, float)) @ rotation.T + np.asarray(self.position)
        object.__setattr__(self, "_world", (world, mesh.triangles.astype(np.int64)))
        _finish(self, lambda c: MeshCollider(world, mesh.triangles, c.elasticity, c.friction, c.margin,
                                             self.resolution, self.name))

    def _read(self):
        """The file's mesh (vertices, triangles), by the reader its suffix names."""
        usd = os.path.splitext(self.path)[1].lower() in USD_SUFFIXES
        if usd and self.prim is None:
            raise EmberError(f"{self.name}: prim= names the mesh to read from the USD file {self.path}")
        if not usd and self.prim is not None:
            raise EmberError(f"{self.name}: prim= is read from a USD file ({', '.join(USD_SUFFIXES)}), "
                             f"not {self.path}")
        return load_usd_mesh(self.path, self.prim) if usd else load_obj(self.path)

    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) world positions [m]."""
        return self._world[0]

    @property
    def triangles(self) -> np.ndarray:
        """(T, 3) vertex indices."""
        return self._world[1]

    @functools.cached_property
    def _mesh(self) -> DrawnMesh:
        if self.smooth:
            return _smooth(self.vertices, self.triangles, self.tile, self.pattern)
        return _flat(self.vertices[self.triangles], self.tile, self.pattern)

    def drawn_mesh(self) -> DrawnMesh:
        return self._mesh


#: Every prop type a scene may list.
PROPS = (Ball, Box, Heightfield, MeshProp)


def split_props(props) -> tuple[list, list]:
    """``props`` as the geometry pass draws them: the balls (ray-traced), and every other prop's
    :class:`DrawnMesh`, in the scene's order."""
    drawn = [(p, p.drawn_mesh()) for p in props]
    return [p for p, mesh in drawn if mesh is None], [mesh for _p, mesh in drawn if mesh is not None]
