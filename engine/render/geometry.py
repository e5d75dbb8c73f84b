"""Opaque geometry: spring-network surfaces, tubes, props and mesh particles through a depth buffer.

Rasterisation writes a *visibility buffer*: each (supersampled) pixel keeps
the 64-bit minimum of ``depth_bits << 32 | primitive``, by integer atomic
min. Positive float32 depths order like their bit patterns, so the nearest
primitive wins, and ties go to the lower primitive id: the result does not
depend on thread order. A second pass shades each pixel's winner (two-sided
diffuse under the scene's directional light, with the look's pattern) and
averages the ``supersample``² samples of each output pixel, which
anti-aliases every edge. Sprites are then depth-tested against the samples
(:mod:`engine.render.sprites`), so geometry and particles composite by depth.

The floor is never rasterised. The shade pass meets each pixel's ray with
the floor plane in closed form (:mod:`engine.render.floor`): a pixel none of whose samples holds a
primitive is shaded once, with the floor pattern box-filtered over the
pixel's footprint on the plane. A pixel that one smooth surface covers (every
sample holds the same primitive, or triangles that share an edge, and the
floor lies behind them all) is shaded once too, at its centre, the surface's
pattern box-filtered over the pixel's footprint in uv. Only a pixel that an
outline, a second surface or the floor crosses is shaded per sample, the
pattern filtered over each sample's own footprint so that the two kinds of
pixel match.

Nothing clears the visibility buffer: it starts empty, and the shade pass,
which reads every key, resets each one it finds set, so the next rasterise
finds it empty again (a quiet frame writes no key at all).

Triangles use perspective-correct interpolation (1/z and uv/z are linear in
screen space). Tubes are capsules around each segment, with the depth of the
round surface facing the camera, so a rope in front of itself overlaps
correctly. Particles of a :class:`~engine.render.looks.Mesh` look are drawn
as small meshes through the same buffer (:mod:`engine.render.instances`), and
the props' triangles too (:mod:`engine.render.prop_meshes`; balls are
ray-traced per sample).

While the camera holds still, what does not move (the floor, the props and
the balls) is kept: the props and balls in a static buffer of keys made once,
all of it in the framebuffer's backdrop; each frame rasterises only what
moves and merges its keys with the static ones (:meth:`GeometryRenderer.draw`).
Where particles light the scene (:mod:`engine.render.particle_light`), the
pixels their light reaches are shaded each frame.
"""

import math

import numpy as np
import taichi as ti

from engine.render.floor import FloorShader
from engine.render.framebuffer import SPAN, Framebuffer, span_count
from engine.render.instances import MeshInstances, check_ids, triangles_per_slot
from engine.render.looks import Mesh, Surface, Tube
from engine.render.prop_meshes import PropMeshes
from engine.render.props import split_props
from engine.render.view import NEAR, Raster, View, project, sample_ray
from engine.sim import fields
from engine.sim.pool import ParticlePool, SlotState
from engine.sim.schedule import dealt, dealt_range, dealt_row, each_slot
from engine.sim.springs.topology import adjacency
from engine.sim.timing import NO_CLOCK, StageClock

vec3 = ti.math.vec3
vec2 = ti.math.vec2

#: An empty sample's key: farther than everything.
EMPTY = 0xFFFFFFFFFFFFFFFF
#: Slack [samples] added to each end of a triangle's row span, so that triangles
#: sharing an edge leave no sample between them to rounding; overlaps are harmless
#: (the nearer key wins).
SPAN_SLACK = 1.0e-3
#: The primitive id of the first ball; the others count down from it. (The
#: floor has no id: it is never in the visibility buffer.)
BALL_BASE = 0x7FFFFF00


def check_scene(scene) -> None:
    """Refuse, before any field exists, a scene whose geometry would overflow the 32-bit primitive ids."""
    triangles = sum(len(n.triangles) for n in scene.networks if isinstance(n.look, Surface))
    segments = sum(len(n.segments) for n in scene.networks if isinstance(n.look, Tube))
    balls, meshes = split_props(scene.props)
    props = sum(len(m.triangles) for m in meshes)
    check_ids(scene.capacity, triangles_per_slot(scene.kinds), BALL_BASE - len(balls) - triangles - segments - props)


#: Samples per pixel side of the visibility buffer.
SUPERSAMPLE = 2


@ti.data_oriented
class GeometryRenderer:
    """Draws network surfaces, tubes, props and mesh particles into ``framebuffer``'s geometry layer.

    Args:
        pool: node positions are ``pool.position[k]`` for node k.
        networks, offsets: the scene's networks and their first node indices.
        light: :class:`engine.render.looks.Light`.
        props: the scene's props (:mod:`engine.render.props`): balls ray-traced, the rest as triangles.
        particle_light: a :class:`~engine.render.particle_light.ParticleLighting` whose grid lights the
            floor, the props and the balls, or ``None``.
        kinds: the scene's particle kinds; those with a Mesh look are drawn here.
        supersample: samples per pixel side (:data:`SUPERSAMPLE`: 4 samples per pixel).
        depth_read: whether sprites depth-test against ``sample_depth``; without
            them the shade pass does not write it.
        count_shading: keep ``pixel_shadings`` (height, width) int32: how many
            times the last shade pass evaluated a primitive's surface in each
            pixel (1 where it shaded the pixel once, one per sample where it
            supersampled). For tests and profiling; off, nothing is compiled in.
    """

    def __init__(self, pool: ParticlePool, networks, offsets, light, framebuffer: Framebuffer, floor=None,
                 props=(), kinds=(), constants=None, supersample: int = SUPERSAMPLE, depth_read: bool = True,
                 count_shading: bool = False, particle_light=None):
        self.pool = pool
        self.framebuffer = framebuffer
        self.ss = supersample
        self.depth_read = depth_read
        self.width, self.height = framebuffer.width * supersample, framebuffer.height * supersample
        self.raster = Raster(self.width, self.height, supersample)
        self.light_direction = light.direction
        self.light_intensity = light.intensity
        self.ambient = light.ambient
        self._allocate_networks(networks, offsets)
        balls, prop_meshes = split_props(props)
        # What does not move (the floor, props and balls) is kept while the camera is still (see draw).
        self.has_static = bool(balls) or bool(prop_meshes)
        self.particle_light = particle_light
        self.has_particle_light = particle_light is not None
        self.caches_still = floor is not None or self.has_static
        fields.allocate(self, self.sample_layout(framebuffer.width, framebuffer.height, supersample,
                                                 still=self.caches_still, static=self.has_static))
        # Every key is empty between frames: the shade pass resets each key it reads, so
        # no pass clears the buffer; a new buffer starts empty.
        samples = (framebuffer.height * supersample, framebuffer.width * supersample)
        fields.fill(self.visibility, np.full(samples, EMPTY, np.uint64))
        self.counts_shading = count_shading
        if count_shading:
            self.pixel_shadings = fields.scalar(ti.i32, (framebuffer.height, framebuffer.width))
        self.has_triangles = self.triangle_count > 0
        self.has_segments = self.segment_count > 0
        # (centre, radius, pattern, solid): a solid ball is shaded once where it covers a whole pixel.
        self.balls = [(b.center, b.radius, b.pattern.color_func(), b.pattern.uniform) for b in balls]
        self.has_balls = bool(self.balls)
        # The props' triangles take the ids after the tubes', the mesh particles' those after them.
        self.has_props = bool(prop_meshes)
        self.props = PropMeshes(prop_meshes, self.triangle_count + self.segment_count, self.raster) \
            if self.has_props else None
        props_end = self.props.end if self.has_props else self.triangle_count + self.segment_count
        self.has_meshes = any(isinstance(k.look, Mesh) for k in kinds)
        self.meshes = None
        if self.has_meshes:
            self.meshes = MeshInstances(pool, kinds, props_end, BALL_BASE - len(self.balls), constants)
        self.orients_meshes = self.has_meshes and self.meshes.any_rotates
        self.has_floor = floor is not None
        self.floor = FloorShader(floor, light, self.balls) if floor is not None else None
        # The image's own grid, for the ray through each pixel's centre.
        self.pixel_raster = Raster(framebuffer.width, framebuffer.height)
        # Each ball's bounding rectangle of samples this frame: x0, y0, x1, y1.
        self.ball_box = fields.vector(4, ti.i32, max(len(self.balls), 1))
        # The still scene (see draw): which pixels held a moving primitive last frame, so must get
        # the still scene back once empty; the framebuffer's backdrop holds the rest.
        if self.caches_still:  # its floor_dirty is in the sample layout
            framebuffer.attach_still_layer(self)
        self.cached = False  # whether the last draw used the still scene
        self.still_version = 0  # counts the changes of the still scene's view, for the backdrop
        self.view = None  # the View of the last draw

    def _allocate_networks(self, networks, offsets) -> None:
        """The networks' surfaces (triangles, each node's uv and smooth normal) and tubes (segments), in
        fields; each look's pattern compiled once."""
        triangles, triangle_look, segments, segment_look = [], [], [], []
        self.surface_filtered, self.tubes = [], []
        uvs = np.zeros((max(int(offsets[-1]), 1), 2), np.float32)
        for network, offset in zip(networks, offsets):
            look = network.look
            if isinstance(look, Surface) and len(network.triangles):
                triangles.append(network.triangles + offset)
                triangle_look.append(np.full(len(network.triangles), len(self.surface_filtered)))
                self.surface_filtered.append(look.pattern.filtered_func())
                uvs[offset:offset + network.node_count] = network.uvs
            elif isinstance(look, Tube) and len(network.segments):
                segments.append(network.segments + offset)
                segment_look.append(np.full(len(network.segments), len(self.tubes)))
                self.tubes.append((look.radius, look.color))
        self.triangle_count = int(sum(len(t) for t in triangles))
        self.segment_count = int(sum(len(s) for s in segments))
        self.triangle_nodes = fields.vector(3, ti.i32, max(self.triangle_count, 1))
        self.triangle_look = fields.scalar(ti.i32, max(self.triangle_count, 1))
        self.segment_nodes = fields.vector(2, ti.i32, max(self.segment_count, 1))
        self.segment_look = fields.scalar(ti.i32, max(self.segment_count, 1))
        if self.triangle_count:
            all_triangles = np.concatenate(triangles)
            fields.fill(self.triangle_nodes, all_triangles.astype(np.int32))
            fields.fill(self.triangle_look, np.concatenate(triangle_look).astype(np.int32))
            # Smooth shading: each node's normal is the area-weighted mean of its
            # triangles' normals, gathered through a fixed adjacency list.
            start, rows, _corners = adjacency(len(uvs), all_triangles)
            self.node_triangle_start = fields.scalar(ti.i32, len(start))
            fields.fill(self.node_triangle_start, start)
            self.node_triangle = fields.scalar(ti.i32, max(len(rows), 1))
            fields.fill(self.node_triangle, rows)
            self.node_normal = fields.vector(3, float, len(uvs))
            self.triangle_normal = fields.vector(3, float, self.triangle_count)
            # Each triangle's corners on the sample grid, (x, y, view depth) a row, projected once a frame.
            self.triangle_screen = fields.matrix(3, 3, float, self.triangle_count)
        if self.segment_count:
            fields.fill(self.segment_nodes, np.concatenate(segments).astype(np.int32))
            fields.fill(self.segment_look, np.concatenate(segment_look).astype(np.int32))
        self.node_uv = fields.vector(2, float, len(uvs))
        fields.fill(self.node_uv, uvs)

    @staticmethod
    def sample_layout(width: int, height: int, supersample: int = SUPERSAMPLE, still: bool = False,
                      static: bool = False) -> list:
        """The visibility buffer of a ``width`` × ``height`` image: each sample's key and depth; where
        something does not move (``still``: a floor or props), what the still scene (:meth:`draw`) keeps:
        each pixel's mark that it must get the still scene back, and each row span's marks that the
        rasteriser reached it this frame and the frame before; with props or balls (``static``), their
        own buffer of keys."""
        samples = (height * supersample, width * supersample)
        spec = fields.FieldSpec
        layout = [(spec("visibility", ti.u64), samples), (spec("sample_depth", float), samples)]
        if still:
            spans = (height, span_count(width))
            layout += [(spec("floor_dirty", ti.u8), (height, width)), (spec("raster_marks", ti.u8), spans),
                       (spec("raster_marks_before", ti.u8), spans)]
        if static:
            layout.append((spec("static_visibility", ti.u64), samples))
        return layout

    def stage_names(self) -> list[str]:
        names = ["render: floor (ray-plane, shaded per pixel; kept in the backdrop while the camera is still)"] \
            if self.has_floor else []
        names += [f"render: ball of radius {radius:g} m" for _c, radius, _p, _s in self.balls]
        if self.has_triangles:
            names.append(f"render: {self.triangle_count} triangles, depth-buffered, {self.ss ** 2}x supersampled")
        if self.has_segments:
            names.append(f"render: {self.segment_count} tube segments, depth-buffered")
        if self.has_props:
            names += self.props.stage_names()
        if self.has_meshes:
            names += self.meshes.stage_names()
        return names

    # -- helpers --------------------------------------------------------------

    @ti.func
    def _key(self, depth: float, primitive: ti.i32) -> ti.u64:
        # The depth sorts as its float32 bits (positive floats order as their bits), whatever the precision.
        bits = ti.bit_cast(ti.cast(depth, ti.f32), ti.u32)
        return (ti.cast(bits, ti.u64) << ti.u64(32)) | ti.cast(primitive, ti.u64)

    @ti.func
    def _edge(self, a: vec2, b: vec2, p: vec2) -> float:
        return (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)

    @ti.func
    def _barycentric(self, s0: vec2, s1: vec2, s2: vec2, q: vec2):
        area = self._edge(s0, s1, s2)
        b = vec3(0.0)
        if ti.abs(area) > 1e-12:
            b = vec3(self._edge(s1, s2, q), self._edge(s2, s0, q), self._edge(s0, s1, q)) / area
        return b, ti.abs(area) > 1e-12

    @ti.func
    def _capsule(self, s0: vec2, s1: vec2, r0: float, r1: float, q: vec2):
        """Closest parameter t on the segment, distance to it, and the radius there."""
        axis = s1 - s0
        length2 = axis.dot(axis)
        t = 0.0
        if length2 > 1e-12:
            t = ti.math.clamp((q - s0).dot(axis) / length2, 0.0, 1.0)
        return t, (q - (s0 + axis * t)).norm(), r0 + (r1 - r0) * t

    # -- pass 1: visibility -------------------------------------------------

    @ti.kernel
    def rasterize(self, view: View, cached: ti.i32):
        """Fill the visibility buffer with the nearest primitive of every sample.

        ``cached`` (the camera still, :meth:`draw`): the props and balls are in
        the static buffer already (:meth:`rasterize_static`), and are left out.
        """
        p = self.pool
        if ti.static(self.orients_meshes):
            each_slot(p.capacity, self.meshes.orient)  # each mesh particle's rotation, once per frame
        # The floor is not drawn here: the shade pass meets each pixel's ray with its plane.
        # Nor is the buffer cleared: the last shade pass left every key empty.
        if ti.static(self.has_static):
            if not cached:
                self._rasterize_props(view, self.visibility, True)
        if ti.static(self.has_particle_light and self.caches_still):
            # The shade must visit where the particles' light may fall on the still scene.
            low, high, any_light = self.particle_light.lit_bounds()
            if any_light:
                box = self._box_rect(0.5 * (low + high), 0.5 * (high - low), view)
                x0, y0 = ti.max(box[0], 0), ti.max(box[1], 0)
                x1, y1 = ti.min(box[2], self.width - 1), ti.min(box[3], self.height - 1)
                for y in range(y0, y1 + 1):
                    self._mark_samples(y, x0, x1)
        if ti.static(self.has_triangles):
            for k in range(self.triangle_count):
                nodes = self.triangle_nodes[k]
                w0, w1, w2 = p.position[nodes[0]], p.position[nodes[1]], p.position[nodes[2]]
                self.triangle_normal[k] = (w1 - w0).cross(w2 - w0)  # length = twice the area
                s0, z0 = project(view, self.raster, w0)
                s1, z1 = project(view, self.raster, w1)
                s2, z2 = project(view, self.raster, w2)
                self.triangle_screen[k] = ti.Matrix.rows([vec3(s0, z0), vec3(s1, z1), vec3(s2, z2)])
            for i in range(self.node_triangle_start.shape[0] - 1):
                n = vec3(0.0)
                for k in range(self.node_triangle_start[i], self.node_triangle_start[i + 1]):
                    n += self.triangle_normal[self.node_triangle[k]]
                self.node_normal[i] = n.normalized(1e-20)
            # Dealt to the threads: near the camera a cloth's triangles cover a hundred times the
            # samples of far ones (keys only fall, so the order of the atomic minima is free).
            for j in range(ti.static(dealt_range(self.triangle_count))):
                k = dealt(j, self.triangle_count)
                if k < 0:
                    continue
                nodes = self.triangle_nodes[k]
                if (p.state[nodes[0]] == SlotState.ALIVE and p.state[nodes[1]] == SlotState.ALIVE
                        and p.state[nodes[2]] == SlotState.ALIVE):
                    self._fill_triangle(p.position[nodes[0]], p.position[nodes[1]], p.position[nodes[2]], k, view,
                                        self.visibility, True)
        if ti.static(self.has_meshes):
            m = self.meshes
            # One parallel loop over every (slot, triangle) pair of the mesh kinds, the slots dealt.
            for k in range(ti.static(dealt_range(p.capacity, m.per_slot))):
                i, t = dealt_row(k, p.capacity, m.per_slot)
                if i < 0:
                    continue
                drawn, w0, w1, w2 = m.corners(i, t, view.eye)
                if drawn:
                    self._fill_triangle(w0, w1, w2, m.first + i * m.per_slot + t, view, self.visibility, True)
        if ti.static(self.has_segments):
            for j in range(ti.static(dealt_range(self.segment_count))):  # dealt, as the triangles
                k = dealt(j, self.segment_count)
                if k < 0:
                    continue
                a, b = self.segment_nodes[k][0], self.segment_nodes[k][1]
                if p.state[a] == SlotState.ALIVE and p.state[b] == SlotState.ALIVE:
                    s0, z0 = project(view, self.raster, p.position[a])
                    s1, z1 = project(view, self.raster, p.position[b])
                    if z0 > NEAR and z1 > NEAR:
                        radius = 0.0
                        for look, tube in ti.static(enumerate(self.tubes)):
                            if self.segment_look[k] == look:
                                radius = tube[0]
                        r0 = radius * view.focal * self.ss / z0
                        r1 = radius * view.focal * self.ss / z1
                        reach = ti.max(r0, r1) + 1.0
                        lo = ti.max(ti.floor(ti.min(s0, s1) - reach), 0.0)
                        hi = ti.min(ti.ceil(ti.max(s0, s1) + reach), vec2(self.width - 1, self.height - 1))
                        for py in range(ti.i32(lo.y), ti.i32(hi.y) + 1):
                            self._mark_samples(py, ti.i32(lo.x), ti.i32(hi.x))
                            for px in range(ti.i32(lo.x), ti.i32(hi.x) + 1):
                                t, distance, r = self._capsule(s0, s1, r0, r1, vec2(px + 0.5, py + 0.5))
                                if distance < r:
                                    axis_depth = 1.0 / ((1.0 - t) / z0 + t / z1)
                                    bulge = radius * ti.sqrt(1.0 - (distance / r) ** 2)
                                    key = self._key(ti.max(axis_depth - bulge, NEAR), self.triangle_count + k)
                                    ti.atomic_min(self.visibility[py, px], key)

    @ti.func
    def _rasterize_props(self, view: ti.template(), target: ti.template(), marks: ti.template()):
        """The balls and the props' triangles into ``target`` (the visibility buffer or the static one),
        marking the row spans they reach where ``marks``."""
        for b, ball in ti.static(enumerate(self.balls)):
            self.ball_box[b] = self._ball_box(vec3(ball[0]), ball[1], view)
        # Each ball fills only its own rectangle; one loop per ball, so a plain min is race-free.
        for b, ball in ti.static(enumerate(self.balls)):
            box = self.ball_box[b]
            x0, y0 = ti.max(box[0], 0), ti.max(box[1], 0)
            x1, y1 = ti.min(box[2], self.width - 1), ti.min(box[3], self.height - 1)
            if ti.static(marks):
                for y in range(y0, y1 + 1):
                    self._mark_samples(y, x0, x1)
            for y, x in ti.ndrange((y0, y1 + 1), (x0, x1 + 1)):
                t = self._ball_distance(y, x, vec3(ball[0]), ball[1], view)
                if t > 0.0:
                    target[y, x] = ti.min(target[y, x], self._key(t, BALL_BASE - b))
        if ti.static(self.has_props):
            props = self.props
            props.project(view)
            for j in range(ti.static(dealt_range(props.count))):  # dealt, as the networks' triangles
                k = dealt(j, props.count)
                if k < 0:
                    continue
                w0, w1, w2 = props.corners(k)
                self._fill_triangle(w0, w1, w2, props.first + k, view, target, marks)

    @ti.kernel
    def rasterize_static(self, view: View):
        """The static buffer anew: the props and balls alone, seen from ``view`` (see :meth:`draw`)."""
        for y, x in self.static_visibility:
            self.static_visibility[y, x] = ti.u64(EMPTY)
        self._rasterize_props(view, self.static_visibility, False)

    @ti.func
    def _mark_samples(self, py: ti.i32, x0: ti.i32, x1: ti.i32):
        """Mark the row spans holding samples ``x0`` to ``x1`` of sample row ``py`` as reached this frame
        (for the still floor's :meth:`shade`; every thread that marks writes the same 1)."""
        if ti.static(self.caches_still):
            if x0 <= x1:
                s = ti.static(self.ss)
                for span in range(self.framebuffer.span_of(x0 // s), self.framebuffer.span_of(x1 // s) + 1):
                    self.raster_marks[py // s, span] = ti.u8(1)

    @ti.func
    def _clip_span(self, a: vec2, b: vec2, sign: float, y: float, x_min: float, x_max: float):
        """Narrow [x_min, x_max] on row ``y`` to where edge a -> b's function, times ``sign``, is >= 0."""
        # edge(a, b, q) = (b.x - a.x)(q.y - a.y) - (b.y - a.y)(q.x - a.x) = slope · q.x + offset
        slope = -(b.y - a.y) * sign
        offset = ((b.x - a.x) * (y - a.y) + (b.y - a.y) * a.x) * sign
        if slope > 0.0:
            x_min = ti.max(x_min, -offset / slope)
        elif slope < 0.0:
            x_max = ti.min(x_max, -offset / slope)
        elif offset < 0.0:
            x_max = x_min - 1.0  # parallel to the row and outside it: empty
        return x_min, x_max

    @ti.func
    def _fill_triangle(self, w0: vec3, w1: vec3, w2: vec3, primitive: ti.i32, view: ti.template(),
                       target: ti.template(), marks: ti.template()):
        """Rasterise a world-space triangle into ``target`` (a buffer of keys), one span of samples per row,
        marking the row spans it reaches where ``marks``.

        A row's span is where all three edge functions are non-negative (Pineda,
        "A Parallel Algorithm for Polygon Rasterization", SIGGRAPH 1988), so no
        sample of the bounding box outside the triangle is visited. 1/z is
        affine in screen space, which makes the depth perspective-correct.
        """
        s0, z0 = project(view, self.raster, w0)
        s1, z1 = project(view, self.raster, w1)
        s2, z2 = project(view, self.raster, w2)
        area = self._edge(s0, s1, s2)
        if z0 > NEAR and z1 > NEAR and z2 > NEAR and ti.abs(area) > 1e-12:
            sign = 1.0 if area > 0.0 else -1.0
            e1, e2 = s1 - s0, s2 - s0
            d1, d2 = 1.0 / z1 - 1.0 / z0, 1.0 / z2 - 1.0 / z0
            gradient = vec2(d1 * e2.y - d2 * e1.y, d2 * e1.x - d1 * e2.x) / area  # of 1/z over the screen
            lo = ti.max(ti.floor(ti.min(ti.min(s0, s1), s2)), 0.0)
            hi = ti.min(ti.ceil(ti.max(ti.max(s0, s1), s2)), vec2(self.width - 1, self.height - 1))
            for py in range(ti.i32(lo.y), ti.i32(hi.y) + 1):
                y = py + 0.5
                x_min, x_max = lo.x, hi.x + 1.0
                x_min, x_max = self._clip_span(s1, s2, sign, y, x_min, x_max)
                x_min, x_max = self._clip_span(s2, s0, sign, y, x_min, x_max)
                x_min, x_max = self._clip_span(s0, s1, sign, y, x_min, x_max)
                first = ti.max(ti.i32(ti.ceil(x_min - SPAN_SLACK - 0.5)), ti.i32(lo.x))
                last = ti.min(ti.i32(ti.floor(x_max + SPAN_SLACK - 0.5)), ti.i32(hi.x))
                if ti.static(marks):
                    self._mark_samples(py, first, last)
                for px in range(first, last + 1):
                    inverse_depth = 1.0 / z0 + gradient.dot(vec2(px + 0.5, y) - s0)
                    key = self._key(1.0 / ti.max(inverse_depth, 1e-30), primitive)
                    if key < target[py, px]:  # keys only fall: skipping a nearer one's atomic is exact
                        ti.atomic_min(target[py, px], key)

    @ti.func
    def _ball_box(self, centre: vec3, radius: float, view: ti.template()):
        """The rectangle of samples (x0, y0, x1, y1) that a ball can cover, the whole grid if unsure:
        its bounding cube's (:meth:`_box_rect`)."""
        return self._box_rect(centre, vec3(radius), view)

    @ti.func
    def _box_rect(self, centre: vec3, half: vec3, view: ti.template()):
        """The rectangle of samples (x0, y0, x1, y1) that the box ``centre`` ± ``half`` [m] covers, the
        whole grid if unsure.

        With all eight corners in front of the near plane, projection maps the
        box's convex hull into the convex hull of the projected corners, so
        their bounding box holds everything in the box.
        """
        lo, hi = vec2(3.0e38), vec2(-3.0e38)
        in_front = True
        for corner in ti.static(range(8)):
            offset = vec3(1.0 if corner & 1 else -1.0, 1.0 if corner & 2 else -1.0, 1.0 if corner & 4 else -1.0)
            s, z = project(view, self.raster, centre + offset * half)
            if z <= NEAR:
                in_front = False
            lo, hi = ti.min(lo, s), ti.max(hi, s)
        grid = vec2(self.width - 1.0, self.height - 1.0)
        first, last = vec2(0.0), grid
        if in_front:  # clamped before the cast: a corner just past the near plane projects far off the grid
            first = ti.math.clamp(ti.floor(lo) - 1.0, -1.0, grid + 1.0)
            last = ti.math.clamp(ti.ceil(hi) + 1.0, -1.0, grid + 1.0)
        return ti.Vector([ti.i32(first.x), ti.i32(first.y), ti.i32(last.x), ti.i32(last.y)])

    @ti.func
    def _ball_distance(self, y: ti.i32, x: ti.i32, centre: vec3, radius: float, view: ti.template()) -> float:
        """View depth of the nearest hit of sample (y, x)'s ray on a ball, or -1."""
        ray = sample_ray(view, self.raster, y, x)
        offset = view.eye - centre
        a, b, c = ray.dot(ray), ray.dot(offset), offset.dot(offset) - radius * radius
        disc = b * b - a * c
        t = -1.0
        if disc >= 0.0:
            t = (-b - ti.sqrt(disc)) / a
        return t

    # -- pass 2: shading ------------------------------------------------------

    @ti.func
    def _lit(self, albedo: vec3, n: vec3) -> vec3:
        diffuse = ti.max(n.dot(vec3(self.light_direction)), 0.0) * self.light_intensity
        return albedo * (self.ambient + (1.0 - self.ambient) * diffuse)

    @ti.func
    def _surface_uv(self, corners, uv0: vec2, uv1: vec2, uv2: vec2, q: vec2, footprint: ti.template()):
        """At sample-grid point ``q`` of the triangle whose projected ``corners`` (x, y, depth a row) carry
        ``uv0``, ``uv1``, ``uv2``: the perspective-correct corner weights (b_i / z_i, in proportion), the uv there, and
        the half-size of the uv box that a ``footprint``-sided square of samples covers.

        With w_i = b_i / z_i (b the screen barycentrics, affine in q),
        uv = Σ w_i uv_i / Σ w_i, so d uv = Σ d w_i (uv_i - uv) / Σ w_i (the
        quotient rule); the box is the bounding box of the footprint that this
        linearisation maps the square to, as for the floor.
        """
        s0, z0 = vec2(corners[0, 0], corners[0, 1]), corners[0, 2]
        s1, z1 = vec2(corners[1, 0], corners[1, 1]), corners[1, 2]
        s2, z2 = vec2(corners[2, 0], corners[2, 1]), corners[2, 2]
        b, _ok = self._barycentric(s0, s1, s2, q)
        weights = vec3(b[0] / z0, b[1] / z1, b[2] / z2)
        total = weights.sum()
        uv = (uv0 * weights[0] + uv1 * weights[1] + uv2 * weights[2]) / total
        # The screen gradients of b, from the edge functions of _barycentric.
        area = self._edge(s0, s1, s2)
        inverse_area = 1.0 / area if ti.abs(area) > 1e-12 else 0.0
        inverse_z = vec3(1.0 / z0, 1.0 / z1, 1.0 / z2)
        dw_dx = vec3(s1.y - s2.y, s2.y - s0.y, s0.y - s1.y) * (inverse_area * inverse_z)
        dw_dy = vec3(s2.x - s1.x, s0.x - s2.x, s1.x - s0.x) * (inverse_area * inverse_z)
        duv_dx = ((uv0 - uv) * dw_dx[0] + (uv1 - uv) * dw_dx[1] + (uv2 - uv) * dw_dx[2]) / total
        duv_dy = ((uv0 - uv) * dw_dy[0] + (uv1 - uv) * dw_dy[1] + (uv2 - uv) * dw_dy[2]) / total
        half = (0.5 * footprint) * (ti.abs(duv_dx) + ti.abs(duv_dy))
        return weights, uv, half

    @ti.func
    def _facing(self, n: vec3, face: vec3, corner: vec3, view: ti.template()) -> vec3:
        """The shading normal ``n`` turned to the camera's side of the face ``face`` through ``corner`` [m]
        (two-sided: a sheet is lit on the side it is seen from)."""
        if face.dot(view.eye - corner) * n.dot(face) < 0.0:
            n = -n
        return n

    @ti.func
    def _shade_triangle(self, k: ti.i32, q: vec2, view: ti.template(), footprint: ti.template()) -> vec3:
        """Network triangle k lit at sample-grid point ``q``, its pattern box-filtered over ``footprint``
        samples a side (:meth:`_surface_uv`)."""
        nodes = self.triangle_nodes[k]
        uv0, uv1, uv2 = self.node_uv[nodes[0]], self.node_uv[nodes[1]], self.node_uv[nodes[2]]
        # The corners as the rasteriser projected them this frame.
        weights, uv, half = self._surface_uv(self.triangle_screen[k], uv0, uv1, uv2, q, footprint)
        n = (self.node_normal[nodes[0]] * weights[0] + self.node_normal[nodes[1]] * weights[1]
             + self.node_normal[nodes[2]] * weights[2]).normalized(1e-20)
        n = self._facing(n, self.triangle_normal[k], self.pool.position[nodes[0]], view)
        albedo = vec3(0.0)
        for look, filtered in ti.static(enumerate(self.surface_filtered)):
            if self.triangle_look[k] == look:
                albedo = filtered(uv - half, uv + half)
        return self._lit(albedo, n)

    @ti.func
    def _shade_prop(self, k: ti.i32, q: vec2, view: ti.template(), footprint: ti.template(),
                    particles: ti.template()) -> vec3:
        """Prop triangle k lit at sample-grid point ``q``, as a network triangle (:meth:`_shade_triangle`)."""
        props = self.props
        nodes = props.triangle[k]
        weights, uv, half = self._surface_uv(props.screen[k], props.uv[nodes[0]], props.uv[nodes[1]],
                                             props.uv[nodes[2]], q, footprint)
        n = (props.normal[nodes[0]] * weights[0] + props.normal[nodes[1]] * weights[1]
             + props.normal[nodes[2]] * weights[2]).normalized(1e-20)
        n = self._facing(n, props.face[k], props.vertex[nodes[0]], view)
        albedo = props.albedo(k, uv - half, uv + half)
        color = self._lit(albedo, n)
        if ti.static(self.has_particle_light and particles):
            x = (props.vertex[nodes[0]] * weights[0] + props.vertex[nodes[1]] * weights[1]
                 + props.vertex[nodes[2]] * weights[2]) / weights.sum()
            color += albedo * self.particle_light.irradiance(x, n)
        return color

    @ti.func
    def _shade_mesh(self, primitive: ti.i32, q: vec2, view: ti.template()) -> vec3:
        m = self.meshes
        rel = primitive - m.first
        i, t = rel // m.per_slot, rel % m.per_slot
        weights = vec3(1.0 / 3.0)
        if ti.static(m.has_patterns):
            if m.patterned(i):  # a pattern needs the sample's uv: perspective-correct barycentrics
                _drawn, w0, w1, w2 = m.corners(i, t, view.eye)
                s0, z0 = project(view, self.raster, w0)
                s1, z1 = project(view, self.raster, w1)
                s2, z2 = project(view, self.raster, w2)
                b, _ok = self._barycentric(s0, s1, s2, q)
                weights = vec3(b[0] / z0, b[1] / z1, b[2] / z2)
                weights /= weights.sum()
        return self._lit(m.albedo(i, t, weights), m.normal(i, t, view.eye))  # flat: one facet, one normal

    @ti.func
    def _shade_segment(self, k: ti.i32, q: vec2, view: ti.template()) -> vec3:
        p = self.pool
        a, b = p.position[self.segment_nodes[k][0]], p.position[self.segment_nodes[k][1]]
        s0, z0 = project(view, self.raster, a)
        s1, z1 = project(view, self.raster, b)
        radius, albedo = 0.0, vec3(0.0)
        for look, tube in ti.static(enumerate(self.tubes)):
            if self.segment_look[k] == look:
                radius, albedo = tube[0], vec3(tube[1])
        r0, r1 = radius * view.focal * self.ss / z0, radius * view.focal * self.ss / z1
        t, distance, r = self._capsule(s0, s1, r0, r1, q)
        centre = a + (b - a) * t
        axis = (b - a).normalized(1e-20)
        toward_eye = (view.eye - centre).normalized(1e-20)
        facing = (toward_eye - toward_eye.dot(axis) * axis).normalized(1e-20)
        side = axis.cross(toward_eye).normalized(1e-20)
        # Which way ``side`` points on screen decides the sign of the offset.
        screen_axis = (s1 - s0).normalized(1e-20)
        offset = q - (s0 + (s1 - s0) * t)
        across = screen_axis.x * offset.y - screen_axis.y * offset.x
        side_on_screen = vec2(side.dot(view.right), -side.dot(view.up))
        sign = 1.0 if screen_axis.x * side_on_screen.y - screen_axis.y * side_on_screen.x >= 0.0 else -1.0
        u = ti.math.clamp(sign * across / ti.max(r, 1e-6), -1.0, 1.0)
        n = side * u + facing * ti.sqrt(ti.max(0.0, 1.0 - u * u))
        return self._lit(albedo, n)

    @ti.func
    def _pixel_steps(self, view: ti.template()):
        """The eye [m], and how a :func:`sample_ray` changes over one image pixel to the right and down."""
        eye, right, up, focal = view.eye, view.right, view.up, view.focal
        return eye, right / focal, -up / focal

    @ti.kernel
    def shade(self, view: View, cached: ti.i32, every_span: ti.i32):
        """Resolve each output pixel's samples, and the floor under them, into the framebuffer's geometry layer.

        The floor is never in the visibility buffer: each pixel's ray meets its
        plane here. A pixel none of whose samples hold a primitive (most of a
        quiet frame) sees only floor or background and is shaded once, at its
        centre, with the pattern box-filtered over its footprint (ball shadows,
        which have hard edges, are still looked up at every sample). A pixel that
        one smooth surface covers whole is shaded once as well (see
        :meth:`_shades_once` and :meth:`_joined`). Only the rest is shaded per
        sample, the floor at a sample where it is nearer than the sample's
        primitive or where there is none. Each key read is reset to empty.

        ``cached`` (the camera as in the last frame, the backdrop holding the
        floor: see :meth:`draw`): an empty pixel that was empty last frame
        holds its floor already and is left alone; each pixel a primitive
        covers marks its span for the resolve. Unless ``every_span`` (the
        first such frame, when every pixel must get its floor back), a row
        span the rasteriser reached neither this frame nor the one before
        holds only such pixels, and is passed over without reading it.
        """
        fb = self.framebuffer
        # Rows dealt to the threads (engine.sim.schedule), each row's spans in order: the covered
        # spans gather where the objects are.
        for k in range(ti.static(dealt_range(fb.height, fb.spans))):
            y, span = dealt_row(k, fb.height, fb.spans)
            if y < 0:
                continue
            busy = 1
            if ti.static(self.caches_still and not self.counts_shading):
                reached, reached_before = self.raster_marks[y, span], self.raster_marks_before[y, span]
                if reached_before != reached:
                    self.raster_marks_before[y, span] = reached
                if reached:
                    self.raster_marks[y, span] = ti.u8(0)
                if every_span == 0 and reached == 0 and reached_before == 0:
                    busy = 0
            if busy:
                for x in range(span * SPAN, ti.min(span * SPAN + SPAN, fb.width)):
                    self._shade_pixel(y, x, view, cached)

    @ti.func
    def _shade_pixel(self, y: ti.i32, x: ti.i32, view: ti.template(), cached: ti.i32):
        """Shade output pixel (y, x) from its samples and the floor (see :meth:`shade`)."""
        fb = self.framebuffer
        s = ti.static(self.ss)
        keys = ti.Vector([ti.u64(EMPTY)] * (s * s), dt=ti.u64)
        empty = True  # of moving primitives: the still ones are in the backdrop while cached
        for sy, sx in ti.static(ti.ndrange(s, s)):
            key = self.visibility[y * s + sy, x * s + sx]
            if key != ti.u64(EMPTY):
                empty = False
                # Reset for the next rasterise: no pass clears the buffer.
                self.visibility[y * s + sy, x * s + sx] = ti.u64(EMPTY)
            if ti.static(self.has_static):
                if cached:
                    key = ti.min(key, self.static_visibility[y * s + sy, x * s + sx])
            keys[sy * s + sx] = key
        restore = True  # whether an empty pixel must be drawn (else it holds the still scene already)
        lit = False  # whether the particles' light falls on the still scene here (the backdrop lacks it)
        if ti.static(self.caches_still):
            if cached:
                restore = self.floor_dirty[y, x] != 0
                if empty:
                    if restore:
                        self.floor_dirty[y, x] = ti.u8(0)
                elif not restore:
                    self.floor_dirty[y, x] = ti.u8(1)
                if ti.static(self.has_particle_light):
                    if empty:
                        lit = self._reached_by_particle_light(y, x, keys, view)
                        if lit:  # drawn lit now, and given its unlit backdrop back the frame it goes dark
                            restore = True
                            self.floor_dirty[y, x] = ti.u8(1)
        if restore or not empty:
            color, coverage, shadings = self._light(y, x, keys, view, True, True)
            fb.geometry_color[y, x] = color
            fb.geometry_coverage[y, x] = coverage
            if ti.static(self.counts_shading):
                self.pixel_shadings[y, x] = shadings
        elif ti.static(self.counts_shading):
            self.pixel_shadings[y, x] = 0
        if ti.static(self.caches_still):
            if cached and (not empty or lit):  # the resolve must draw this span: the backdrop differs here
                fb.lit[y, fb.span_of(x)] = ti.u8(1)

    @ti.func
    def _reached_by_particle_light(self, y: ti.i32, x: ti.i32, keys, view: ti.template()) -> bool:
        """Whether the still scene's surface at output pixel (y, x) (the first sample's prop or ball, else
        the floor under the pixel's centre) lies where the particles' light may reach this frame."""
        origin = view.eye
        ray = sample_ray(view, self.pixel_raster, y, x)
        depth = self._key_depth(keys[0])
        if keys[0] == ti.u64(EMPTY):
            depth = -1.0
            if ti.static(self.has_floor):
                depth = self.floor.distance(ray, origin)
        out = False
        if depth > 0.0:
            out = self.particle_light.reaches(origin + ray * depth)
        return out

    @ti.func
    def _light(self, y: ti.i32, x: ti.i32, keys, view: ti.template(), write_depth: ti.template(),
               particles: ti.template()):
        """Output pixel (y, x)'s light (premultiplied by coverage), coverage and number of surface
        shadings, from its samples' ``keys`` and the floor; where ``write_depth`` (and sprites read
        it), each sample's depth into ``sample_depth``; with the particles' light where ``particles``."""
        s = ti.static(self.ss)
        # The ray moves by step_x, step_y over one image pixel (rays are affine in the pixel position).
        origin, step_x, step_y = self._pixel_steps(view)
        ray = sample_ray(view, self.pixel_raster, y, x)
        empty = True
        for i in ti.static(range(s * s)):
            if keys[i] != ti.u64(EMPTY):
                empty = False
        color = vec3(0.0)
        coverage = 0.0
        shadings = 0
        if empty:
            color, coverage, t = self._floor_pixel(ray, origin, step_x, step_y, particles)
            if ti.static(self.depth_read and write_depth):
                for sy, sx in ti.static(ti.ndrange(s, s)):
                    depth = 3.0e38
                    if ti.static(self.has_floor):
                        if t > 0.0:
                            cell = ray + step_x * ((sx + 0.5) / s - 0.5) + step_y * ((sy + 0.5) / s - 0.5)
                            depth = self.floor.distance(cell, origin)
                    self.sample_depth[y * s + sy, x * s + sx] = depth if depth > 0.0 else 3.0e38
        else:
            primitive = ti.cast(keys[0] & ti.u64(0xFFFFFFFF), ti.i32)
            once = self._shades_once(primitive)
            for i in ti.static(range(1, s * s)):
                other = ti.cast(keys[i] & ti.u64(0xFFFFFFFF), ti.i32)
                if other != primitive and not self._joined(primitive, other):
                    once = False
            if ti.static(self.has_floor):
                if once:  # the floor must lie behind every sample
                    for sy, sx in ti.static(ti.ndrange(s, s)):
                        cell = ray + step_x * ((sx + 0.5) / s - 0.5) + step_y * ((sy + 0.5) / s - 0.5)
                        t = self.floor.distance(cell, origin)
                        if 0.0 < t < self._key_depth(keys[sy * s + sx]):  # as the per-sample test below
                            once = False
            if once:
                # One surface covers every sample: shade it once at the pixel's centre, its
                # pattern filtered over the whole pixel (through the first sample's triangle,
                # extended past its edge where the centre lies in a neighbour: uv and the
                # normal are continuous across the edge they share).
                color = self._shade_primitive(primitive, vec2((x + 0.5) * s, (y + 0.5) * s), view, s, particles)
                for b, ball in ti.static(enumerate(self.balls)):
                    if ti.static(ball[3]):
                        if primitive == BALL_BASE - b:
                            color = self._shade_ball(ball, origin + ray * self._ray_ball(ray, origin, ball),
                                                     particles)
                coverage = 1.0
                shadings = 1
                if ti.static(self.depth_read and write_depth):
                    for sy, sx in ti.static(ti.ndrange(s, s)):
                        self.sample_depth[y * s + sy, x * s + sx] = self._key_depth(keys[sy * s + sx])
            else:
                color, coverage, shadings = self._light_per_sample(y, x, keys, view, write_depth, particles)
        return color, coverage, shadings

    @ti.func
    def _light_per_sample(self, y: ti.i32, x: ti.i32, keys, view: ti.template(), write_depth: ti.template(),
                          particles: ti.template()):
        """:meth:`_light` of a pixel that an outline, a second surface or the floor crosses: each sample
        shaded on its own, its primitive or the floor nearer than it, and the average taken."""
        s = ti.static(self.ss)
        origin, step_x, step_y = self._pixel_steps(view)
        ray = sample_ray(view, self.pixel_raster, y, x)
        color = vec3(0.0)
        shadings = 0
        covered = 0.0
        for sy, sx in ti.static(ti.ndrange(s, s)):
            py, px = y * s + sy, x * s + sx
            key = keys[sy * s + sx]
            depth = 3.0e38
            primitive = -1
            if key != ti.u64(EMPTY):
                depth = self._key_depth(key)
                primitive = ti.cast(key & ti.u64(0xFFFFFFFF), ti.i32)
            if ti.static(self.has_floor):
                cell = ray + step_x * ((sx + 0.5) / s - 0.5) + step_y * ((sy + 0.5) / s - 0.5)
                t = self.floor.distance(cell, origin)
                if 0.0 < t < depth:  # a tie goes to the primitive, as its lower id did
                    ground = origin + cell * t
                    fade = self.floor.fade(ground, origin)
                    if fade > 0.0:
                        albedo = self.floor.albedo(cell, t, step_x / s, step_y / s, origin)
                        color += albedo * (self.floor.light(ground, origin) * fade)
                        if ti.static(self.has_particle_light and particles):
                            color += albedo * self.particle_light.irradiance(
                                ground, self.floor.normal(origin)) * fade
                        covered += fade
                    depth, primitive = t, -1
            if primitive >= 0:
                q = vec2(px + 0.5, py + 0.5)
                covered += 1.0
                shadings += 1
                for b, ball in ti.static(enumerate(self.balls)):
                    if primitive == BALL_BASE - b:
                        color += self._shade_ball(ball, origin + sample_ray(view, self.raster, py, px)
                                                  * depth, particles)
                color += self._shade_primitive(primitive, q, view, 1, particles)
            if ti.static(self.depth_read and write_depth):
                self.sample_depth[py, px] = depth
        color /= s * s
        coverage = covered / (s * s)
        return color, coverage, shadings

    @ti.func
    def _floor_pixel(self, ray: vec3, origin: vec3, step_x: vec3, step_y: vec3, particles: ti.template()):
        """What the output pixel whose centre's ray is ``ray`` from the eye ``origin`` [m] shows of the
        floor alone (``step_x``, ``step_y``: the ray's change over one pixel): its light (premultiplied by
        coverage), coverage, and the view depth [m] of ``ray`` on the plane (-1: it misses the floor)."""
        s = ti.static(self.ss)
        color = vec3(0.0)
        coverage = 0.0
        t = -1.0
        if ti.static(self.has_floor):
            t = self.floor.distance(ray, origin)
            if t > 0.0:
                fade = self.floor.fade(origin + ray * t, origin)
                if fade > 0.0:
                    light = 0.0
                    ground = origin + ray * t
                    if ti.static(self.has_balls):
                        if self.floor.near_shadow_edge(ground, self.floor.footprint_reach(ray, t, step_x, step_y)):
                            for sy, sx in ti.static(ti.ndrange(s, s)):
                                cell = ray + step_x * ((sx + 0.5) / s - 0.5) + step_y * ((sy + 0.5) / s - 0.5)
                                light += self.floor.light(origin + cell * self.floor.distance(cell, origin),
                                                           origin) / (s * s)
                        else:  # every sample on the same side of every shadow's edge
                            light = self.floor.light(ground, origin)
                    else:
                        light = self.floor.light(ground, origin)
                    albedo = self.floor.albedo(ray, t, step_x, step_y, origin)
                    color = albedo * (light * fade)
                    if ti.static(self.has_particle_light and particles):
                        color += albedo * self.particle_light.irradiance(ground, self.floor.normal(origin)) * fade
                    coverage = fade
        return color, coverage, t

    @ti.func
    def still_light(self, y: ti.i32, x: ti.i32, view: ti.template()):
        """Pixel (y, x)'s light and coverage from what does not move (the floor, the props and balls of the
        static buffer), for the framebuffer's backdrop."""
        s = ti.static(self.ss)
        keys = ti.Vector([ti.u64(EMPTY)] * (s * s), dt=ti.u64)
        if ti.static(self.has_static):
            for sy, sx in ti.static(ti.ndrange(s, s)):
                keys[sy * s + sx] = self.static_visibility[y * s + sy, x * s + sx]
        color, coverage, _shadings = self._light(y, x, keys, view, False, False)  # the backdrop: unlit by particles
        return color, coverage

    @ti.func
    def _key_depth(self, key: ti.u64) -> float:
        """The view depth [m] a visibility key holds (3.4e38 for an empty one, whose bits are a NaN's)."""
        depth = 3.0e38
        if key != ti.u64(EMPTY):
            depth = ti.bit_cast(ti.cast(key >> ti.u64(32), ti.u32), ti.f32)
        return depth

    @ti.func
    def _shades_once(self, primitive: ti.i32) -> bool:
        """Whether a pixel all of whose samples hold ``primitive`` may be shaded once, at its centre.

        Triangles (their pattern box-filtered over the pixel), tubes and plain
        mesh facets vary smoothly across a pixel; patterned balls and mesh
        facets point-sample their pattern, so they keep one shading per sample;
        a solid ball is shaded once too.
        """
        out = False
        for b, ball in ti.static(enumerate(self.balls)):
            if ti.static(ball[3]):  # a solid colour: only the light varies, smoothly
                if primitive == BALL_BASE - b:
                    out = True
        if ti.static(self.has_triangles):
            if 0 <= primitive < self.triangle_count:
                out = True
        if ti.static(self.has_segments):
            if self.triangle_count <= primitive < self.triangle_count + self.segment_count:
                out = True
        if ti.static(self.has_props):
            if self.props.first <= primitive < self.props.end:
                out = True
        if ti.static(self.has_meshes):
            if self.meshes.first <= primitive < self.meshes.end:
                out = True
                if ti.static(self.meshes.has_patterns):
                    if self.meshes.patterned((primitive - self.meshes.first) // self.meshes.per_slot):
                        out = False
        return out

    @ti.func
    def _shade_ball(self, ball: ti.template(), surface: vec3, particles: ti.template()) -> vec3:
        """Ball ``ball`` (centre, radius, pattern, solid) lit at the point ``surface`` [m] of its sphere."""
        n = (surface - vec3(ball[0])) / ball[1]
        uv = vec2(0.5 + ti.atan2(n.z, n.x) / (2.0 * math.pi), ti.acos(ti.math.clamp(n.y, -1.0, 1.0)) / math.pi)
        albedo = ball[2](uv)
        color = self._lit(albedo, n)
        if ti.static(self.has_particle_light and particles):
            color += albedo * self.particle_light.irradiance(surface, n)
        return color

    @ti.func
    def _ray_ball(self, ray: vec3, eye: vec3, ball: ti.template()) -> float:
        """View depth where ``ray`` first meets ball ``ball``'s sphere, its closest approach if it misses."""
        offset = eye - vec3(ball[0])
        a, b, c = ray.dot(ray), ray.dot(offset), offset.dot(offset) - ball[1] * ball[1]
        return (-b - ti.sqrt(ti.max(b * b - a * c, 0.0))) / a

    @ti.func
    def _joined(self, a: ti.i32, b: ti.i32) -> bool:
        """Whether primitives ``a`` and ``b`` are triangles of one network, or of the props, that share an
        edge (two nodes or vertices).

        Two such triangles are one smooth piece of their surface, with the same
        uv and normal along the edge, so a pixel that only they cover has no edge
        of the surface in it: the pixel is shaded once. Triangles that touch only
        at a corner, or lie on layers of a fold, are kept apart: supersampled.
        """
        out = False
        if ti.static(self.has_triangles):
            if 0 <= a < self.triangle_count and 0 <= b < self.triangle_count:
                na, nb = self.triangle_nodes[a], self.triangle_nodes[b]
                shared = 0
                for i, j in ti.static(ti.ndrange(3, 3)):
                    if na[i] == nb[j]:
                        shared += 1
                out = shared >= 2
        if ti.static(self.has_props):
            props = self.props
            if props.first <= a < props.end and props.first <= b < props.end:
                out = props.shares_edge(a - props.first, b - props.first)
        return out

    @ti.func
    def _shade_primitive(self, primitive: ti.i32, q: vec2, view: ti.template(), footprint: ti.template(),
                         particles: ti.template()) -> vec3:
        """A triangle, tube, prop triangle or mesh facet lit at sample-grid point ``q`` (black for anything else)."""
        color = vec3(0.0)
        if ti.static(self.has_triangles):
            if 0 <= primitive < self.triangle_count:
                color = self._shade_triangle(primitive, q, view, footprint)
        if ti.static(self.has_segments):
            if self.triangle_count <= primitive < self.triangle_count + self.segment_count:
                color = self._shade_segment(primitive - self.triangle_count, q, view)
        if ti.static(self.has_props):
            if self.props.first <= primitive < self.props.end:
                color = self._shade_prop(primitive - self.props.first, q, view, footprint, particles)
        if ti.static(self.has_meshes):
            if self.meshes.first <= primitive < self.meshes.end:
                color = self._shade_mesh(primitive, q, view)
        return color

    @ti.func
    def visible_fraction(self, y: ti.i32, x: ti.i32, depth: float) -> float:
        """Share of output pixel (y, x)'s samples whose geometry lies behind ``depth``."""
        s = ti.static(self.ss)
        seen = 0
        for sy, sx in ti.static(ti.ndrange(s, s)):
            if self.sample_depth[y * s + sy, x * s + sx] > depth:
                seen += 1
        return seen / (s * s)

    def draw(self, view: View, clock: StageClock = NO_CLOCK, moved: bool = True) -> None:
        """Rasterise, then shade, everything opaque seen from ``view``; ``clock`` times the two passes.

        ``moved``: whether the view changed since the last draw. The floor, the
        props and the balls do not move, so from the second frame the camera
        holds still, they are rasterised once into the static buffer
        (:meth:`rasterize_static`) and drawn into the framebuffer's backdrop
        once (with the background, tone-mapped and dithered), and each frame
        rasterises only what moves, and shades and resolves only the pixels
        it covers, or covered in the frame before (:meth:`shade`'s ``cached``),
        against the static buffer's keys; the frames are the same.
        """
        cached = self.caches_still and not moved and self.view is not None
        every_span = not (cached and self.cached)
        if cached and not self.cached:
            self.floor_dirty.fill(1)  # every pixel holds the moving camera's still scene
            self.still_version += 1
            if self.has_static:
                with clock.stage("geometry: rasterise"):
                    self.rasterize_static(view)
        self.cached, self.view = cached, view
        with clock.stage("geometry: rasterise"):
            self.rasterize(view, int(cached))  # mesh instances and tubes too: one launch
        with clock.stage("geometry: shade"):
            self.shade(view, int(cached), int(every_span))
