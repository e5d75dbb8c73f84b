"""The triangles of a scene's props (:mod:`engine.render.props`), in fields the geometry pass reads.

Props do not move: their vertices, normals, uvs and face normals are
uploaded once at build. Each frame the rasteriser projects every triangle's
corners once (:meth:`PropMeshes.project`), for the shade pass to find the
perspective-correct uv of a sample without projecting them again. A prop
triangle's primitive id is ``first + k``, k its index in the joined list.
"""

import numpy as np
import taichi as ti

from engine.render.view import project
from engine.sim import fields

vec3 = ti.math.vec3


@ti.data_oriented
class PropMeshes:
    """Every drawn prop's triangles, joined.

    Args:
        meshes: the props' :class:`~engine.render.props.DrawnMesh` list.
        first: the primitive id of the first triangle.
        raster: the visibility buffer's :class:`~engine.render.view.Raster` (what ``project`` maps to).
    """

    def __init__(self, meshes, first: int, raster):
        self.raster = raster
        offsets = np.cumsum([0] + [len(m.positions) for m in meshes])
        triangles = np.concatenate([m.triangles + offset for m, offset in zip(meshes, offsets)]).astype(np.int32)
        positions = np.concatenate([m.positions for m in meshes]).astype(np.float32)
        looks = np.concatenate([np.full(len(m.triangles), i, np.int32) for i, m in enumerate(meshes)])
        corners = positions.astype(np.float64)[triangles]
        self.count = len(triangles)
        self.first, self.end = first, first + self.count
        self.vertex = fields.vector(3, float, len(positions))
        self.normal = fields.vector(3, float, len(positions))
        self.uv = fields.vector(2, float, len(positions))
        self.triangle = fields.vector(3, ti.i32, self.count)
        self.look = fields.scalar(ti.i32, self.count)
        self.face = fields.vector(3, float, self.count)  # (w1 − w0) × (w2 − w0), for the two-sided test
        self.screen = fields.matrix(3, 3, float, self.count)  # corners on the sample grid, (x, y, depth) a row
        fields.fill(self.vertex, positions)
        fields.fill(self.normal, np.concatenate([m.normals for m in meshes]).astype(np.float32))
        fields.fill(self.uv, np.concatenate([m.uvs for m in meshes]).astype(np.float32))
        fields.fill(self.triangle, triangles)
        fields.fill(self.look, looks)
        fields.fill(self.face, np.cross(corners[:, 1] - corners[:, 0],
                                        corners[:, 2] - corners[:, 0]).astype(np.float32))
        self.patterns = [m.pattern.filtered_func() for m in meshes]

    def stage_names(self) -> list[str]:
        return [f"render: {self.count} prop triangles, depth-buffered"]

    @ti.func
    def corners(self, k: ti.i32):
        """The world corners [m] of prop triangle ``k``."""
        nodes = self.triangle[k]
        return self.vertex[nodes[0]], self.vertex[nodes[1]], self.vertex[nodes[2]]

    @ti.func
    def project(self, view: ti.template()):
        """Project every triangle's corners for this frame's shade pass."""
        for k in range(self.count):
            w0, w1, w2 = self.corners(k)
            s0, z0 = project(view, self.raster, w0)
            s1, z1 = project(view, self.raster, w1)
            s2, z2 = project(view, self.raster, w2)
            self.screen[k] = ti.Matrix.rows([vec3(s0, z0), vec3(s1, z1), vec3(s2, z2)])

    @ti.func
    def albedo(self, k: ti.i32, lo: ti.math.vec2, hi: ti.math.vec2) -> vec3:
        """Triangle ``k``'s pattern, box-filtered over the uv box [lo, hi]."""
        out = vec3(0.0)
        for look, filtered in ti.static(enumerate(self.patterns)):
            if self.look[k] == look:
                out = filtered(lo, hi)
        return out

    @ti.func
    def shares_edge(self, a: ti.i32, b: ti.i32) -> bool:
        """Whether prop triangles ``a`` and ``b`` share two vertices (one smooth piece across the edge)."""
        na, nb = self.triangle[a], self.triangle[b]
        shared = 0
        for i, j in ti.static(ti.ndrange(3, 3)):
            if na[i] == nb[j]:
                shared += 1
        return shared >= 2

