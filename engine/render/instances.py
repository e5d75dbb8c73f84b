"""Mesh particles: each living particle of a :class:`~engine.render.looks.Mesh` kind drawn as its mesh.

Instancing without copies: the unit meshes of every mesh kind sit once in
small fields, and :class:`~engine.render.geometry.GeometryRenderer` runs one
parallel loop over (slot, triangle) pairs, placing each triangle at draw time
(scaled by the particle's size, turned about its axis, moved to its
position) and rasterising its bounding box into the visibility buffer. A
mesh triangle's primitive id is ``first + slot · per_slot + triangle``, so
ties between equal depths still go to the lower id, whatever the thread
order, and the shading pass recovers slot and triangle from the id alone.

The orientation is never stored: the angle is rotation + spin · age and the
rotation matrix follows from it and the particle's unit axis by Rodrigues'
formula. The solver never reads any of it; the renderer never writes a
particle field.
"""


from dataclasses import dataclass

import numpy as np
import taichi as ti

from .. import fields
from ..creation import constant_or_none
from ..errors import EmberError
from ..pool import ParticlePool, SlotState
from .looks import Mesh

vec3 = ti.math.vec3
vec2 = ti.math.vec2
mat3 = ti.math.mat3


@ti.func
def rotation_matrix(axis: vec3, angle: ti.f32) -> mat3:
    """The rotation by ``angle`` [rad] about ``axis`` (normalised here; a zero axis gives the identity).

    Rodrigues' formula, R = I + sin θ K + (1 − cos θ) K², with K the
    cross-product matrix of the unit axis (Murray, Li and Sastry, "A
    Mathematical Introduction to Robotic Manipulation", 1994, §2.2).
    """
    k = axis.normalized(1e-30)
    cross = mat3([[0.0, -k.z, k.y], [k.z, 0.0, -k.x], [-k.y, k.x, 0.0]])
    return ti.Matrix.identity(ti.f32, 3) + ti.sin(angle) * cross + (1.0 - ti.cos(angle)) * (cross @ cross)


@dataclass
class MeshKind:
    """What the kernels need of one mesh kind, as compile-time constants."""

    index: int  # the kind's position in the scene
    offset: int  # its first triangle in the shared fields
    count: int  # its triangles
    scale: tuple
    size: float | None  # constant size [m], or None to read the attribute
    rotates: bool
    axis: tuple | None  # constant unit axis, or None to read the attribute
    color: tuple | None  # constant colour, or None to read the attribute
    pattern: object  # ``color(uv) -> vec3`` or None for the particle's colour

    def __post_init__(self):
        self.has_constant_size = self.size is not None
        self.has_constant_axis = self.axis is not None
        self.has_constant_color = self.color is not None
        self.has_pattern = self.pattern is not None


@ti.data_oriented
class MeshInstances:
    """The meshes of a scene's mesh kinds, and how to place and paint their triangles.

    Args:
        pool: the particles, read only.
        kinds: the scene's :class:`~engine.spec.ParticleKind` tuple.
        first: the primitive id of slot 0's first triangle.
        limit: ids must stay below this one (the depth buffer's reserved ids begin there).
        pattern_func: turns a look's pattern into ``color(uv) -> vec3``.
    """

    def __init__(self, pool: ParticlePool, kinds, first: int, limit: int, pattern_func):
        self.pool = pool
        self.first = first
        vertices, triangles, uvs, self.kinds = [], [], [], []
        vertex_count = triangle_count = 0
        for index, kind in enumerate(kinds):
            if not isinstance(kind.look, Mesh):
                continue
            data, look = kind.look.data, kind.look
            vertices.append(data.vertices)
            triangles.append(data.triangles + vertex_count)
            uvs.append(data.uvs.reshape(-1, 2))
            axis = constant_or_none(kind.spin_axis) if kind.spin_axis is not None else None
            if axis is not None:
                axis = tuple(float(a) for a in np.asarray(axis) / np.linalg.norm(axis))
            self.kinds.append(MeshKind(index, triangle_count, len(data.triangles), look.scale,
                                       constant_or_none(kind.size), kind.tumbles, axis,
                                       constant_or_none(kind.color),
                                       None if look.pattern is None else pattern_func(look.pattern)))
            vertex_count += len(data.vertices)
            triangle_count += len(data.triangles)
        self.shapes = [kinds[k.index].look.shape for k in self.kinds]
        #: Triangles reserved per slot: the largest mesh among the kinds.
        self.per_slot = max(k.count for k in self.kinds)
        if first + pool.capacity * self.per_slot >= limit:
            raise EmberError(f"{pool.capacity} particles of up to {self.per_slot} mesh triangles each need more "
                             f"primitive ids than the depth buffer has ({limit - first}); lower the capacity "
                             f"or use a smaller mesh")
        self.vertex = fields.vector(3, ti.f32, vertex_count)
        fields.fill(self.vertex, np.concatenate(vertices).astype(np.float32))
        self.triangle_vertex = fields.vector(3, ti.i32, triangle_count)
        fields.fill(self.triangle_vertex, np.concatenate(triangles).astype(np.int32))
        self.corner_uv = fields.vector(2, ti.f32, 3 * triangle_count)
        fields.fill(self.corner_uv, np.concatenate(uvs).astype(np.float32))
        self.end = first + pool.capacity * self.per_slot

    def stage_names(self) -> list[str]:
        shapes = ", ".join(self.shapes)
        return [f"render: mesh particles ({shapes}), {self.per_slot} triangles per slot, "
                f"placed at draw time, depth-buffered"]

    @ti.func
    def _kind(self, i: ti.i32) -> ti.i32:
        k = 0
        if ti.static(self.pool.has_kind):
            k = ti.i32(self.pool.kind[i])
        return k

    @ti.func
    def corners(self, i: ti.i32, t: ti.i32):
        """World corners [m] of slot ``i``'s triangle ``t``, and whether it is drawn.

        Drawn: the slot holds a living, born particle of a mesh kind whose mesh
        has a triangle ``t``.
        """
        p = self.pool
        ok = False
        w0, w1, w2 = vec3(0.0), vec3(0.0), vec3(0.0)
        if p.state[i] == SlotState.ALIVE:
            born = True
            if ti.static(p.has_age):
                born = p.age[i] >= 0.0
            k = self._kind(i)
            for _m, mk in ti.static(enumerate(self.kinds)):
                if born and k == mk.index and t < mk.count:
                    size = 0.0
                    if ti.static(mk.has_constant_size):
                        size = mk.size
                    else:
                        size = p.size[i]
                    stretch = vec3(mk.scale) * size
                    turn = ti.Matrix.identity(ti.f32, 3)
                    if ti.static(mk.rotates):
                        angle = p.rotation[i]
                        if ti.static(p.has_spin):
                            angle += p.spin[i] * ti.max(p.age[i], 0.0)
                        axis = vec3(0.0)
                        if ti.static(mk.has_constant_axis):
                            axis = vec3(mk.axis)
                        else:
                            axis = p.spin_axis[i]
                        turn = rotation_matrix(axis, angle)
                    corner = self.triangle_vertex[mk.offset + t]
                    x = p.position[i]
                    w0 = x + turn @ (self.vertex[corner[0]] * stretch)
                    w1 = x + turn @ (self.vertex[corner[1]] * stretch)
                    w2 = x + turn @ (self.vertex[corner[2]] * stretch)
                    ok = True
        return ok, w0, w1, w2

    @ti.func
    def albedo(self, i: ti.i32, t: ti.i32, weights: vec3) -> vec3:
        """Colour of slot ``i``'s triangle ``t`` where its corners weigh ``weights`` (sum 1)."""
        k = self._kind(i)
        out = vec3(0.0)
        for _m, mk in ti.static(enumerate(self.kinds)):
            if k == mk.index:
                if ti.static(mk.has_pattern):
                    base = 3 * (mk.offset + t)
                    uv = (self.corner_uv[base] * weights[0] + self.corner_uv[base + 1] * weights[1]
                          + self.corner_uv[base + 2] * weights[2])
                    out = mk.pattern(uv)
                elif ti.static(mk.has_constant_color):
                    out = vec3(mk.color)
                else:
                    out = self.pool.color[i]
        return out
