"""Emitter shapes: a random point and its surface normal.

Each shape is a frozen spec with :meth:`sampler`, which compiles it into::

    sample(seed: u32, key: u32) -> (position: vec3 [m], normal: vec3 [unit])

All shapes sample uniformly by length, area or volume. The normal feeds
:class:`engine.sim.distributions.AlongNormal`.
"""


import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim import fields
from engine.sim.distributions import basis_of, cap_direction_in_frame
from engine.sim.emit.obj import load_obj
from engine.sim.emit.usd_mesh import load_usd_mesh
from engine.sim.precision import numpy_dtype
from engine.sim.rng import StreamAllocator, uniform01

vec3 = ti.math.vec3


class StillShape:
    """Base of the shapes whose points carry no velocity of their own."""

    def emission_samplers(self, streams: StreamAllocator, make_velocity):
        """(shape sampler, velocity sampler) for an emitter: this shape's points
        and the emitter's own velocity draw (``make_velocity()`` builds it)."""
        return self.sampler(streams), make_velocity()


@checks.suggest_keywords
@dataclass(frozen=True)
class Point(StillShape):
    """A single point; its ``normal`` orients :class:`AlongNormal` velocities."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "position", checks.vec3("Point.position", self.position))
        object.__setattr__(self, "normal", checks.unit_vec3("Point.normal", self.normal))

    def sampler(self, streams: StreamAllocator):
        position, normal = self.position, self.normal

        @ti.func
        def sample(seed: ti.u32, key: ti.u32):
            return vec3(position), vec3(normal)
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Points(StillShape):
    """One of a list of points, chosen uniformly (nozzles, launch tubes)."""

    positions: tuple[tuple[float, float, float], ...]
    normal: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def __post_init__(self):
        positions = tuple(checks.vec3(f"Points.positions[{i}]", p) for i, p in enumerate(self.positions))
        if not positions:
            raise EmberError("Points.positions must not be empty")
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "normal", checks.unit_vec3("Points.normal", self.normal))

    def sampler(self, streams: StreamAllocator):
        first = streams.take(1)
        positions, normal, count = self.positions, self.normal, len(self.positions)

        @ti.func
        def sample(seed: ti.u32, key: ti.u32):
            chosen = ti.min(ti.i32(uniform01(seed, key, ti.u32(first)) * count), count - 1)
            out = vec3(0.0)
            for k in ti.static(range(count)):
                if chosen == k:
                    out = vec3(positions[k])
            return out, vec3(normal)
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Segment(StillShape):
    """A line segment from ``start`` to ``end``, uniform by length."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    normal: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "start", checks.vec3("Segment.start", self.start))
        object.__setattr__(self, "end", checks.vec3("Segment.end", self.end))
        object.__setattr__(self, "normal", checks.unit_vec3("Segment.normal", self.normal))

    def sampler(self, streams: StreamAllocator):
        first = streams.take(1)
        start, end, normal = self.start, self.end, self.normal

        @ti.func
        def sample(seed: ti.u32, key: ti.u32):
            u = uniform01(seed, key, ti.u32(first))
            return vec3(start) + (vec3(end) - vec3(start)) * u, vec3(normal)
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Disk(StillShape):
    """A filled disk of ``radius`` [m] facing ``normal``, uniform by area."""

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 1.0, 0.0)
    radius: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "center", checks.vec3("Disk.center", self.center))
        object.__setattr__(self, "normal", checks.unit_vec3("Disk.normal", self.normal))
        object.__setattr__(self, "radius", checks.non_negative("Disk.radius", self.radius))

    def sampler(self, streams: StreamAllocator):
        first = streams.take(2)
        center, normal, radius = self.center, self.normal, self.radius
        tangent, bitangent = basis_of(normal)

        @ti.func
        def sample(seed: ti.u32, key: ti.u32):
            n = vec3(normal)
            t, s = vec3(tangent), vec3(bitangent)
            r = radius * ti.sqrt(uniform01(seed, key, ti.u32(first)))  # sqrt: uniform by area
            phi = 2.0 * math.pi * uniform01(seed, key, ti.u32(first + 1))
            return vec3(center) + (t * ti.cos(phi) + s * ti.sin(phi)) * r, n
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Sphere(StillShape):
    """A sphere's surface (``surface=True``) or its volume; normal points out."""

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 1.0
    surface: bool = True

    def __post_init__(self):
        object.__setattr__(self, "center", checks.vec3("Sphere.center", self.center))
        object.__setattr__(self, "radius", checks.non_negative("Sphere.radius", self.radius))
        checks.boolean("Sphere.surface", self.surface)

    def sampler(self, streams: StreamAllocator):
        first = streams.take(3)
        center, radius, surface = self.center, self.radius, self.surface

        @ti.func
        def sample(seed: ti.u32, key: ti.u32):
            n = cap_direction_in_frame(vec3(0.0, 0.0, 1.0), vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0), -1.0,
                                       uniform01(seed, key, ti.u32(first)), uniform01(seed, key, ti.u32(first + 1)))
            r = radius
            if ti.static(not surface):
                r = radius * ti.pow(uniform01(seed, key, ti.u32(first + 2)), 1.0 / 3.0)  # uniform by volume
            return vec3(center) + n * r, n
        return sample


@checks.suggest_keywords
@dataclass(frozen=True, eq=False)
class MeshSurface(StillShape):
    """Points on a triangle mesh, uniform by area, with each triangle's normal.

    Args:
        vertices: (V, 3) float, m.
        triangles: (T, 3) int, counter-clockwise vertex indices; the normal
            follows the right-hand rule.
    """

    vertices: np.ndarray
    triangles: np.ndarray

    def __post_init__(self):
        vertices = np.asarray(self.vertices, dtype=np.float64)
        triangles = np.asarray(self.triangles)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
            raise EmberError(f"MeshSurface.vertices must have shape (V, 3), got {vertices.shape}")
        if triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) == 0:
            raise EmberError(f"MeshSurface.triangles must have shape (T, 3), got {triangles.shape}")
        if not np.issubdtype(triangles.dtype, np.integer):
            raise EmberError("MeshSurface.triangles must hold integer vertex indices")
        if triangles.min() < 0 or triangles.max() >= len(vertices):
            raise EmberError(f"MeshSurface.triangles index outside 0..{len(vertices) - 1}")
        if not np.isfinite(vertices).all():
            raise EmberError("MeshSurface.vertices must be finite")
        if self.triangle_areas().sum() <= 0:
            raise EmberError("MeshSurface has zero total area")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "triangles", triangles.astype(np.int32))

    @classmethod
    def from_obj(cls, path, scale: float = 1.0, offset=(0.0, 0.0, 0.0)) -> "MeshSurface":
        """The mesh of the OBJ file at ``path`` (see :mod:`engine.sim.emit.obj`),
        its positions times ``scale`` plus ``offset`` [m]."""
        return cls._placed(load_obj(path), scale, offset, "from_obj", f"{path}")

    @classmethod
    def from_usd(cls, path, prim: str, scale: float = 1.0, offset=(0.0, 0.0, 0.0)) -> "MeshSurface":
        """The mesh of the ``UsdGeomMesh`` at ``prim`` (``"/root/torus"``) in the USD file at ``path``
        (``.usd``, ``.usda``, ``.usdc``; see :mod:`engine.sim.emit.usd_mesh`), in world space and
        metres, Y up, its positions times ``scale`` plus ``offset`` [m]. Needs ``usd-core``."""
        return cls._placed(load_usd_mesh(path, prim), scale, offset, "from_usd", f"{path}:{prim}")

    @classmethod
    def _placed(cls, mesh, scale: float, offset, reader: str, source: str) -> "MeshSurface":
        """``mesh`` (vertices, triangles) read by ``reader`` from ``source``, times ``scale`` plus ``offset``
        [m]; a mesh that is no valid surface is refused naming ``source``."""
        scale = checks.positive(f"MeshSurface.{reader} scale", scale)
        offset = np.asarray(checks.vec3(f"MeshSurface.{reader} offset", offset))
        try:
            return cls(mesh.vertices * scale + offset, mesh.triangles)
        except EmberError as error:
            raise EmberError(f"{source}: {error}") from None

    def triangle_areas(self) -> np.ndarray:
        """(T,) float64, m²."""
        v = np.asarray(self.vertices, dtype=np.float64)[np.asarray(self.triangles)]
        return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)

    def sampler(self, streams: StreamAllocator):
        first = streams.take(3)
        corners = self.vertices[self.triangles]  # (T, 3 corners, 3)
        areas = self.triangle_areas()
        count = len(areas)
        cdf = np.cumsum(areas) / areas.sum()
        cdf[-1] = 1.0
        corner_field = fields.vector(3, float, shape=(count, 3))
        fields.fill(corner_field, corners.astype(numpy_dtype()))
        cdf_field = fields.scalar(float, shape=count)
        fields.fill(cdf_field, cdf.astype(numpy_dtype()))

        @ti.func
        def sample(seed: ti.u32, key: ti.u32):
            u = uniform01(seed, key, ti.u32(first))
            lo, hi = 0, count - 1  # first triangle whose cdf exceeds u
            while lo < hi:
                mid = (lo + hi) // 2
                if cdf_field[mid] > u:
                    hi = mid
                else:
                    lo = mid + 1
            a, b, c = corner_field[lo, 0], corner_field[lo, 1], corner_field[lo, 2]
            # Uniform barycentrics: Osada et al., "Shape Distributions", 2002, eq. 1.
            r1 = ti.sqrt(uniform01(seed, key, ti.u32(first + 1)))
            r2 = uniform01(seed, key, ti.u32(first + 2))
            position = (1.0 - r1) * a + r1 * (1.0 - r2) * b + r1 * r2 * c
            return position, (b - a).cross(c - a).normalized()
        return sample
