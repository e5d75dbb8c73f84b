"""Mesh particles: each living particle of a :class:`~engine.render.looks.Mesh` kind drawn as its mesh.

Instancing without copies: the unit meshes of every mesh kind sit once in
small fields, and :class:`~engine.render.geometry.GeometryRenderer` runs one
parallel loop over (slot, triangle) pairs, placing each triangle at draw time
(scaled by the particle's size, turned about its axis, moved to its
position) and rasterising its bounding box into the visibility buffer. A
mesh triangle's primitive id is ``first + slot · per_slot + triangle``, so
ties between equal depths still go to the lower id, whatever the thread
order, and the shading pass recovers slot and triangle from the id alone.

The orientation is not a particle attribute: the angle is rotation + spin ·
age, and the rotation matrix follows from it and the particle's unit axis by
Rodrigues' formula, once per slot and frame into the renderer's own scratch
field, so neither rasterising nor shading evaluates a sine. Closed meshes
skip their back faces. The solver never reads any of it; the renderer never
writes a particle field.
"""


import numpy as np
import taichi as ti

from engine.errors import EmberError
from engine.render.looks import Mesh
from engine.sim import fields
from engine.sim.creation import constant_or_none
from engine.sim.pool import ParticlePool, SlotState

vec3 = ti.math.vec3
vec2 = ti.math.vec2
mat3 = ti.math.mat3


@ti.func
def rotation_matrix(axis: vec3, angle: float) -> mat3:
    """The rotation by ``angle`` [rad] about ``axis`` (normalised here; a zero axis gives the identity).

    Rodrigues' formula, R = I + sin θ K + (1 − cos θ) K², with K the
    cross-product matrix of the unit axis (Murray, Li and Sastry, "A
    Mathematical Introduction to Robotic Manipulation", 1994, §2.2).
    """
    k = axis.normalized(1e-30)
    cross = mat3([[0.0, -k.z, k.y], [k.z, 0.0, -k.x], [-k.y, k.x, 0.0]])
    return ti.Matrix.identity(float, 3) + ti.sin(angle) * cross + (1.0 - ti.cos(angle)) * (cross @ cross)


def triangles_per_slot(kinds) -> int:
    """Primitive ids a slot needs: the triangles of the largest mesh among ``kinds`` (0 without meshes)."""
    return max((len(k.look.data.triangles) for k in kinds if isinstance(k.look, Mesh)), default=0)


def check_ids(capacity: int, per_slot: int, available: int) -> None:
    """Refuse mesh particles whose triangle ids would not fit the ``available`` primitive ids."""
    if capacity * per_slot >= available:
        raise EmberError(f"{capacity} particles of up to {per_slot} mesh triangles each need more primitive ids "
                         f"than the depth buffer has ({available}); lower the capacity or use a smaller mesh")


@ti.data_oriented
class MeshInstances:
    """The meshes of a scene's mesh kinds, and how to place and paint their triangles.

    What differs between kinds (mesh, scale, constant size, axis or colour)
    sits in small per-kind tables read at run time, so a scene with many mesh
    kinds compiles no more code than one with a single kind; only patterns
    are compiled per look.

    Args:
        pool: the particles, read only.
        kinds: the scene's :class:`~engine.scene.spec.ParticleKind` tuple.
        first: the primitive id of slot 0's first triangle.
        limit: ids must stay below this one (the depth buffer's reserved ids begin there).
        constants: per kind, (colour, size) all its particles share, or ``None`` for each read per
            particle (:func:`engine.build.memory.drawn_constants`); ``None``: the kinds' constants.
    """

    def __init__(self, pool: ParticlePool, kinds, first: int, limit: int, constants=None):
        self.pool = pool
        self.first = first
        n = len(kinds)
        first_triangle, triangle_counts = np.zeros(n, np.int32), np.zeros(n, np.int32)
        scale, size = np.ones((n, 3), np.float32), np.full(n, -1.0, np.float32)
        rotates, axis = np.zeros(n, np.int32), np.zeros((n, 3), np.float32)
        closed = np.zeros(n, np.int32)
        reads_color, color = np.zeros(n, np.int32), np.zeros((n, 3), np.float32)
        pattern = np.full(n, -1, np.int32)
        self.patterns, self.shapes = [], []
        vertices, triangles, uvs = [], [], []
        vertex_count = triangle_count = 0
        if constants is None:
            constants = [(constant_or_none(k.color), constant_or_none(k.size)) for k in kinds]
        for index, (kind, (constant_color, constant_size)) in enumerate(zip(kinds, constants)):
            look = kind.look
            if not isinstance(look, Mesh):
                continue
            data = look.data
            vertices.append(data.vertices)
            triangles.append(data.triangles + vertex_count)
            uvs.append(data.uvs.reshape(-1, 2))
            first_triangle[index], triangle_counts[index] = triangle_count, len(data.triangles)
            vertex_count += len(data.vertices)
            triangle_count += len(data.triangles)
            scale[index] = look.scale
            size[index] = -1.0 if constant_size is None else constant_size  # -1: read the attribute
            rotates[index] = kind.tumbles
            closed[index] = data.is_closed()  # its back faces are always hidden by its front faces
            constant_axis = constant_or_none(kind.spin_axis) if kind.spin_axis is not None else None
            if constant_axis is not None:  # else (0, 0, 0): read the attribute
                axis[index] = np.asarray(constant_axis) / np.linalg.norm(constant_axis)
            if look.pattern is not None:
                pattern[index] = len(self.patterns)
                self.patterns.append(look.pattern.color_func())
            elif constant_color is None:
                reads_color[index] = 1
            else:
                color[index] = constant_color
            self.shapes.append(look.shape)
        #: Triangles reserved per slot: the largest mesh among the kinds.
        self.per_slot = int(triangle_counts.max())
        check_ids(pool.capacity, self.per_slot, limit - first)
        self.end = first + pool.capacity * self.per_slot
        self.any_rotates = bool(rotates.any())
        self.has_patterns = bool(self.patterns)
        fields.allocate(self, self.slot_layout(pool.capacity, self.any_rotates))
        self.vertex = fields.vector(3, float, vertex_count)
        fields.fill(self.vertex, np.concatenate(vertices).astype(np.float32))
        self.triangle_vertex = fields.vector(3, ti.i32, triangle_count)
        fields.fill(self.triangle_vertex, np.concatenate(triangles).astype(np.int32))
        self.corner_uv = fields.vector(2, float, 3 * triangle_count)
        fields.fill(self.corner_uv, np.concatenate(uvs).astype(np.float32))
        self.kind_first_triangle = self._table(ti.i32, first_triangle)
        self.kind_triangles = self._table(ti.i32, triangle_counts)
        self.kind_scale = self._table(float, scale)
        self.kind_size = self._table(float, size)
        self.kind_rotates = self._table(ti.i32, rotates)
        self.kind_closed = self._table(ti.i32, closed)
        self.kind_axis = self._table(float, axis)
        self.kind_reads_color = self._table(ti.i32, reads_color)
        self.kind_color = self._table(float, color)
        self.kind_pattern = self._table(ti.i32, pattern)

    @staticmethod
    def slot_layout(capacity: int, rotates: bool) -> list:
        """The per-slot fields, as (FieldSpec, shape) pairs: with tumbling meshes (``rotates``),
        ``slot_turn``, (capacity,) mat3, each slot's rotation this frame, written by :meth:`orient`."""
        return [(fields.FieldSpec("slot_turn", float, (3, 3)), capacity)] if rotates else []

    @staticmethod
    def _table(dtype, values: np.ndarray):
        table = fields.scalar(dtype, len(values)) if values.ndim == 1 else fields.vector(3, dtype, len(values))
        fields.fill(table, values)
        return table

    def stage_names(self) -> list[str]:
        kinds = f"{len(self.shapes)} kinds" if len(self.shapes) > 1 else "1 kind"
        return [f"render: mesh particles ({', '.join(sorted(set(self.shapes)))}; {kinds}), {self.per_slot} "
                f"triangles per slot, placed at draw time, depth-buffered"]

    @ti.func
    def _drawn(self, i: ti.i32, k: ti.i32) -> bool:
        """Slot ``i`` holds a living, born particle of kind ``k``, a mesh kind."""
        p = self.pool
        drawn = p.state[i] == SlotState.ALIVE and self.kind_triangles[k] > 0
        if ti.static(p.has_age):
            drawn = drawn and p.age[i] >= 0.0
        return drawn

    @ti.func
    def orient(self, i: ti.i32):
        """Write slot ``i``'s rotation for this frame (a top-level loop before the others read it)."""
        if ti.static(self.any_rotates):
            p = self.pool
            k = self.pool.kind_of(i)
            if self._drawn(i, k):
                turn = ti.Matrix.identity(float, 3)
                if self.kind_rotates[k] != 0:
                    angle = p.rotation[i]
                    if ti.static(p.has_spin):
                        angle += p.spin[i] * ti.max(p.age[i], 0.0)
                    axis = self.kind_axis[k]
                    if ti.static(p.has_spin_axis):
                        if axis.dot(axis) == 0.0:
                            axis = p.spin_axis[i]
                    turn = rotation_matrix(axis, angle)
                self.slot_turn[i] = turn

    @ti.func
    def _turn(self, i: ti.i32) -> mat3:
        turn = ti.Matrix.identity(float, 3)
        if ti.static(self.any_rotates):
            turn = self.slot_turn[i]
        return turn

    @ti.func
    def _stretch(self, i: ti.i32, k: ti.i32) -> vec3:
        size = self.kind_size[k]
        if ti.static(self.pool.has_size):
            if size < 0.0:
                size = self.pool.size[i]
        return self.kind_scale[k] * size

    @ti.func
    def corners(self, i: ti.i32, t: ti.i32, eye: vec3):
        """World corners [m] of slot ``i``'s triangle ``t``, and whether it is drawn.

        Drawn: the slot holds a living, born particle of a mesh kind whose mesh
        has a triangle ``t``, and that triangle does not face away from ``eye``
        on a closed mesh.
        """
        ok = False
        w0, w1, w2 = vec3(0.0), vec3(0.0), vec3(0.0)
        k = self.pool.kind_of(i)
        if self._drawn(i, k) and t < self.kind_triangles[k]:
            stretch = self._stretch(i, k)
            turn = self._turn(i)
            corner = self.triangle_vertex[self.kind_first_triangle[k] + t]
            x = self.pool.position[i]
            w0 = x + turn @ (self.vertex[corner[0]] * stretch)
            w1 = x + turn @ (self.vertex[corner[1]] * stretch)
            w2 = x + turn @ (self.vertex[corner[2]] * stretch)
            ok = self.kind_closed[k] == 0 or (w1 - w0).cross(w2 - w0).dot(eye - w0) > 0.0
        return ok, w0, w1, w2

    @ti.func
    def normal(self, i: ti.i32, t: ti.i32, eye: vec3) -> vec3:
        """Unit world normal of slot ``i``'s triangle ``t``, on the side facing ``eye``."""
        k = self.pool.kind_of(i)
        stretch = self._stretch(i, k)
        turn = self._turn(i)
        corner = self.triangle_vertex[self.kind_first_triangle[k] + t]
        v0 = self.vertex[corner[0]] * stretch
        v1 = self.vertex[corner[1]] * stretch
        v2 = self.vertex[corner[2]] * stretch
        n = turn @ (v1 - v0).cross(v2 - v0)  # a rotation commutes with the cross product
        if n.dot(eye - (self.pool.position[i] + turn @ v0)) < 0.0:
            n = -n  # two-sided: light the side facing the camera
        return n.normalized(1e-30)

    @ti.func
    def patterned(self, i: ti.i32) -> bool:
        return self.kind_pattern[self.pool.kind_of(i)] >= 0

    @ti.func
    def albedo(self, i: ti.i32, t: ti.i32, weights: vec3) -> vec3:
        """Colour of slot ``i``'s triangle ``t`` where its corners weigh ``weights`` (sum 1)."""
        k = self.pool.kind_of(i)
        out = self.kind_color[k]
        if ti.static(self.pool.has_color):
            if self.kind_reads_color[k] != 0:
                out = self.pool.color[i]
        if ti.static(len(self.patterns) > 0):
            which = self.kind_pattern[k]
            base = 3 * (self.kind_first_triangle[k] + t)
            uv = (self.corner_uv[base] * weights[0] + self.corner_uv[base + 1] * weights[1]
                  + self.corner_uv[base + 2] * weights[2])
            for c, pattern in ti.static(enumerate(self.patterns)):
                if which == c:
                    out = pattern(uv)
        return out
