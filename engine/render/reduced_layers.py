"""Big soft sprites at reduced resolution: the translucent pass's half- and quarter-resolution layers.

Most of a smoke frame's cost is big puffs covering thousands of pixels each,
whose images have no detail a pixel wide. As in game engines' off-screen
particles (Cantlay, "High-Speed, Off-Screen Particles", GPU Gems 3 ch. 23),
such sprites are composited into smaller buffers and upsampled. The rule, per
sprite and per frame, from its drawn screen radius r [px]: a ``"soft"`` or
``"smoke"`` sprite with r >= ``HALF_FROM`` (12 px) goes to the half-resolution
layer, with r >= ``QUARTER_FROM`` (40 px) to the quarter-resolution one, so a
reduced sprite always spans at least 6 (half) or 10 (quarter) of its layer's
pixels in radius, and bilinear upsampling blurs it by under a sixth of its
radius, which its falloff already hides; every other sprite (textures,
stars, flares, flipbooks, and small soft ones) stays at full resolution.

The two reduced layers live in one packed field (half above quarter) and are
binned into their own 32-pixel tiles in the same entry list, so the pass is
still one launch: tiles of all three layers composite in parallel, each in
depth order. Each layer also keeps its opacity-weighted depth sum Σ T α z.
Against opaque geometry a reduced pixel tests the nearest of the samples it
covers, so smoke never reaches across an object's edge; upsampling is
bilateral (bilinear weights times (1 − (Δ / σ)²)², Δ the relative depth
difference to the full-resolution pixel's farthest sample, nearest-depth
where no neighbour matches, as in Bavoil's nearest-depth upsampling), then
scaled by the share of the pixel's samples behind the layer's mean depth, so
an antialiased edge pixel takes as much smoke as at full resolution.

The three layers meet per pixel in the order of their mean depths: two
layers whose mean depths differ by more than ``ORDER_BLEND`` (10 %) of the
depth are composited strictly nearer over farther, closer ones blend the two
orders linearly, so a sprite that changes layer never flips what is in front
and no pixel pops between frames. Order is exact within a layer and between
layers that do not interleave in depth at a pixel.

:class:`ReducedLayers` owns the two layers: :meth:`ReducedLayers.prepare`
clears them and finds the opaque depth each pixel covers before the pass
composites (:class:`engine.render.translucent.TranslucentRenderer` writes
their pixels as it writes the full layer's), and :meth:`ReducedLayers.join`
upsamples them into the full layer after.
"""

import taichi as ti

from engine.render.framebuffer import Framebuffer
from engine.render.view import NEAR
from engine.sim import fields

vec4 = ti.math.vec4

#: Drawn radius [px] from which a soft sprite goes to the half- and to the
#: quarter-resolution layer (see the module docstring for why these values).
HALF_FROM, QUARTER_FROM = 12.0, 40.0
#: Reach of the upsampling's depth weight (1 − (Δ / σ)²)², Δ the relative depth
#: difference: a sloping floor changes depth by under 6 % across four pixels
#: near the horizon, an object's edge by far more.
DEPTH_SIGMA = 0.15
#: Relative difference of two layers' mean depths over which their order blends.
ORDER_BLEND = 0.1


@ti.data_oriented
class ReducedLayers:
    """The half- and quarter-resolution layers of a translucent pass, packed into one field each.

    ``levels``: the pass's layers (:meth:`engine.render.translucent.TranslucentRenderer.level_grids`:
    full, half, quarter); ``tile``: its tile side [px of each layer]; ``geometry``: the opaque
    pass (its sample depths) or ``None``.
    """

    def __init__(self, framebuffer: Framebuffer, geometry, levels: list, tile: int):
        self.framebuffer = framebuffer
        self.geometry = geometry
        self.has_geometry = geometry is not None
        self.samples_per_side = geometry.ss if geometry is not None else 1  # opaque depth samples a pixel
        self.levels = levels
        self.tile = tile
        fields.allocate(self, self.layout(levels))

    @staticmethod
    def layout(levels: list) -> list:
        """The layers' fields, as (FieldSpec, shape) pairs: the half layer's rows, then the quarter
        layer's, as wide as the half layer."""
        spec = fields.FieldSpec
        packed = (levels[1][3] + levels[2][3], levels[1][2])
        return [(spec("tile_joins", ti.i32), levels[0][4] * levels[0][5]),  # full tiles to upsample into
                (spec("over", float, (4,)), packed),  # premultiplied colour, transmittance
                (spec("layer_depth", float), packed),  # Σ T α z [m]
                (spec("nearest_depth", float), packed)]  # nearest opaque depth it covers [m]

    @ti.func
    def prepare(self):
        """Clear both layers and find each pixel's nearest opaque depth: two parallel loops, at the
        top level of the kernel that calls it, before the pass composites."""
        for qy, qx in ti.ndrange(self.levels[1][3], self.levels[1][2]):
            self._prepare_half(qy, qx)
        for qy, qx in ti.ndrange(self.levels[2][3], self.levels[2][2]):
            self._prepare_quarter(qy, qx)

    @ti.func
    def seen(self, row: ti.i32, x: ti.i32, depth: float, soft: ti.template()) -> float:
        """Share of the packed layers' pixel (row, x) in front of opaque geometry, against the nearest
        opaque depth it covers (soft: fading over ``soft`` m of depth)."""
        behind = self.nearest_depth[row, x] - depth
        seen = 1.0 if behind > 0.0 else 0.0
        if ti.static(soft > 0.0):
            seen = ti.math.clamp(behind / soft, 0.0, 1.0)
        return seen

    @ti.func
    def _prepare_half(self, qy: ti.i32, qx: ti.i32):
        """Clear a half layer's pixel and find the nearest opaque depth it covers."""
        self.over[qy, qx] = vec4(0.0, 0.0, 0.0, 1.0)
        self.layer_depth[qy, qx] = 0.0
        if ti.static(self.has_geometry):
            g = self.geometry
            s = ti.static(g.ss)
            nearest = 3.0e38
            for sy, sx in ti.static(ti.ndrange(2 * s, 2 * s)):
                y, x = qy * 2 * s + sy, qx * 2 * s + sx
                if y < self.framebuffer.height * s and x < self.framebuffer.width * s:
                    nearest = ti.min(nearest, g.sample_depth[y, x])
            self.nearest_depth[qy, qx] = nearest

    @ti.func
    def _prepare_quarter(self, qy: ti.i32, qx: ti.i32):
        """Clear a quarter layer's pixel and take the nearest depth of the half pixels it covers."""
        row0, half_w, half_h = ti.static(self.levels[2][1], self.levels[1][2], self.levels[1][3])
        self.over[row0 + qy, qx] = vec4(0.0, 0.0, 0.0, 1.0)
        self.layer_depth[row0 + qy, qx] = 0.0
        if ti.static(self.has_geometry):
            nearest = 3.0e38
            for sy, sx in ti.static(ti.ndrange(2, 2)):
                y, x = qy * 2 + sy, qx * 2 + sx
                if y < half_h and x < half_w:
                    nearest = ti.min(nearest, self.nearest_depth[y, x])
            self.nearest_depth[row0 + qy, qx] = nearest

    @ti.func
    def _upsample(self, level: ti.template(), y: ti.i32, x: ti.i32, farthest: float, samples: ti.template()):
        """Layer ``level`` at image pixel (y, x): (premultiplied colour, transmittance) and Σ T α z."""
        row = ti.static(self.levels[level][1])
        x0, x1, y0, y1, fx, fy = self._corners(level, y, x)
        held = vec4(0.0, 0.0, 0.0, 1.0)
        depth_sum = 0.0
        if self._near(level, y, x):  # not in most pixels of most frames
            total = 0.0
            held = vec4(0.0)
            best = 2.0
            best_held = vec4(0.0, 0.0, 0.0, 1.0)
            best_depth = 0.0
            for dy, dx in ti.static(ti.ndrange(2, 2)):
                qy, qx = y1 if dy else y0, x1 if dx else x0
                weight = (fx if dx else 1.0 - fx) * (fy if dy else 1.0 - fy)
                sample = self.over[row + qy, qx]
                sample_depth = self.layer_depth[row + qy, qx]
                if ti.static(self.has_geometry):
                    # Bilateral: neighbours whose opaque depth differs from this pixel's count less.
                    z = self.nearest_depth[row + qy, qx]
                    rel = 1.0 - ti.min(z, farthest) / ti.max(ti.max(z, farthest), NEAR)
                    weight *= ti.max(1.0 - (rel / DEPTH_SIGMA) ** 2, 0.0) ** 2
                    if rel < best:
                        best, best_held, best_depth = rel, sample, sample_depth
                total += weight
                held += sample * weight
                depth_sum += sample_depth * weight
            if ti.static(self.has_geometry):
                if total > 1e-3:
                    held, depth_sum = held / total, depth_sum / total
                else:  # no neighbour at this depth: the nearest in depth (nearest-depth upsampling)
                    held, depth_sum = best_held, best_depth
                # As much of the layer as full resolution would give an antialiased edge pixel.
                covered = 1.0 - held.w
                if covered > 0.0:
                    mean = depth_sum / covered
                    seen = 0.0
                    for k in ti.static(range(len(samples))):
                        seen += 1.0 if samples[k] > mean else 0.0
                    seen /= len(samples)
                    held = vec4(held.xyz * seen, 1.0 - covered * seen)
                    depth_sum *= seen
        return held, depth_sum

    @ti.func
    def _merge(self, a: vec4, a_depth: float, b: vec4, b_depth: float):
        """Two layers composited by their mean depths, the orders blended where those are close."""
        za = a_depth / ti.max(1.0 - a.w, 1e-6)
        zb = b_depth / ti.max(1.0 - b.w, 1e-6)
        front = ti.math.clamp(0.5 + 0.5 * (zb - za) / (ORDER_BLEND * ti.max(ti.max(za, zb), NEAR)), 0.0, 1.0)
        a_over_b = a.xyz + a.w * b.xyz
        b_over_a = b.xyz + b.w * a.xyz
        color = a_over_b * front + b_over_a * (1.0 - front)
        depth = (a_depth + a.w * b_depth) * front + (b_depth + b.w * a_depth) * (1.0 - front)
        return vec4(color, a.w * b.w), depth

    @ti.func
    def join(self, y: ti.i32, x: ti.i32, over_depth: ti.template(), keeps_depth: ti.template()):
        """Upsample both layers into ``framebuffer.over`` at image pixel (y, x), merged with it in
        the order of their mean depths; ``over_depth``, the full layer's Σ T α z, is the merged sum
        after where ``keeps_depth``, else cleared."""
        fb = self.framebuffer
        if self._near(1, y, x) or self._near(2, y, x):  # else both layers are clear here
            s = ti.static(self.samples_per_side)
            samples = ti.Vector([3.0e38] * (s * s))
            if ti.static(self.has_geometry):
                g = self.geometry
                samples = ti.Vector([g.sample_depth[y * s + k // s, x * s + k % s]
                                     for k in ti.static(range(s * s))])
            farthest = samples.max()
            half, half_depth = self._upsample(1, y, x, farthest, samples)
            quarter, quarter_depth = self._upsample(2, y, x, farthest, samples)
            if half.w < 1.0 or quarter.w < 1.0:
                reduced, reduced_depth = self._merge(half, half_depth, quarter, quarter_depth)
                fb.over[y, x], merged = self._merge(fb.over[y, x], over_depth[y, x], reduced, reduced_depth)
                if ti.static(keeps_depth):
                    over_depth[y, x] = merged
        if ti.static(not keeps_depth):
            over_depth[y, x] = 0.0

    @ti.func
    def reaches(self, tx: ti.i32, ty: ti.i32, tile_count: ti.template()) -> ti.i32:
        """Whether a sprite was binned (``tile_count``: the pass's count per tile) to a reduced tile
        that full tile (tx, ty) upsamples from: its pixels read the reduced pixels from one before
        its first to one past its last, and a reduced tile no sprite was binned to holds none but
        clear pixels."""
        reaches = 0
        for lv in ti.static(range(1, len(self.levels))):
            factor, _row, width, height, across, _down, first = ti.static(self.levels[lv])
            per = ti.static(self.tile // factor)  # reduced pixels a full tile spans
            x0, x1 = ti.max(tx * per - 1, 0) // self.tile, ti.min(tx * per + per, width - 1) // self.tile
            y0, y1 = ti.max(ty * per - 1, 0) // self.tile, ti.min(ty * per + per, height - 1) // self.tile
            for j in range(y0, y1 + 1):
                for i in range(x0, x1 + 1):
                    if tile_count[first + j * across + i] > 0:
                        reaches = 1
        return reaches

    @ti.func
    def _corners(self, level: ti.template(), y: ti.i32, x: ti.i32):
        """The four pixels of layer ``level`` that image pixel (y, x) upsamples from, (x0, x1, y0, y1)
        clamped to the layer, and its bilinear weights' fractions (fx, fy)."""
        factor, _row, width, height, _tx, _ty, _base = ti.static(self.levels[level])
        u = (float(x) + 0.5) * (1.0 / factor) - 0.5
        v = (float(y) + 0.5) * (1.0 / factor) - 0.5
        i0, j0 = ti.i32(ti.floor(u)), ti.i32(ti.floor(v))
        x0, x1 = ti.min(ti.max(i0, 0), width - 1), ti.min(ti.max(i0 + 1, 0), width - 1)
        y0, y1 = ti.min(ti.max(j0, 0), height - 1), ti.min(ti.max(j0 + 1, 0), height - 1)
        return x0, x1, y0, y1, u - i0, v - j0

    @ti.func
    def _near(self, level: ti.template(), y: ti.i32, x: ti.i32) -> ti.i32:
        """Whether any of the four pixels of layer ``level`` that image pixel (y, x) upsamples from
        holds light (:meth:`_upsample` reads those four alone)."""
        row = ti.static(self.levels[level][1])
        x0, x1, y0, y1, _fx, _fy = self._corners(level, y, x)
        near = 0
        for dy, dx in ti.static(ti.ndrange(2, 2)):
            if self.over[row + (y1 if dy else y0), x1 if dx else x0].w < 1.0:
                near = 1
        return near
