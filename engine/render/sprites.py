"""Splatting camera-facing sprites and points, additively, into the framebuffer.

A sprite of world radius r at view depth z covers r · focal / z pixels
(perspective-correct size). Its footprint is the smooth compact kernel
(1 − (d/r)²)², d the distance from the projected centre. Sprites smaller than
a pixel are widened to one pixel and dimmed by (r / 1 px)², which keeps their
total light and stops tiny sparks from flickering as they cross pixel
centres; below a few pixels the footprint is also normalised to its
integral π r² / 3. Points split one pixel's worth of light bilinearly over
four pixels.

The renderer reads particle fields and never writes them.
"""


import math

import taichi as ti

from engine.render.appearance import Appearance, KindLook
from engine.render.framebuffer import Framebuffer
from engine.render.view import NEAR, Raster, View, project_at, view_depth
from engine.sim.kinds import dispatch
from engine.sim.pool import ParticlePool
from engine.sim.schedule import each_slot

vec3 = ti.math.vec3
vec2 = ti.math.vec2

#: Largest projected sprite radius as a fraction of the image height (at
#: least 16 px); bounds the cost of a sprite at the lens while keeping sizes
#: the same at every resolution for sprites smaller than that.
MAX_RADIUS_FRACTION = 0.15


def max_radius(height: int) -> float:
    """Largest drawn sprite radius [px] in an image ``height`` pixels tall."""
    return max(16.0, MAX_RADIUS_FRACTION * height)


@ti.func
def disc_columns(cx: float, dy: float, reach: float, x0: ti.i32, x1: ti.i32, scale: float):
    """The columns (first, last) of ``x0`` .. ``x1`` whose pixel centres, (px + ½) · ``scale`` [image px]
    on a row ``dy`` [image px] from a disc's centre ``cx``, may lie inside the disc of radius ``reach``
    [image px]; first > last where none does.

    A round sprite's image is zero outside its disc, so the pixels of its square left out here are ones
    it would not change: a quarter of the square for a disc that fills it. The disc is widened by a
    part in 10⁴ and the columns rounded outwards, so rounding never leaves out a pixel it covers.
    """
    first, last = x1 + 1, x1
    room = (reach * 1.0001) ** 2 - dy * dy
    if room >= 0.0:
        half = ti.sqrt(room)
        # Clamped before the conversion: a float past the i32 range converts to any value.
        lo, hi = float(x0), float(x1)
        first = ti.i32(ti.math.clamp(ti.floor((cx - half) / scale - 0.5), lo, hi + 1.0))
        last = ti.i32(ti.math.clamp(ti.ceil((cx + half) / scale - 0.5), lo - 1.0, hi))
    return first, last
#: Largest bounding box [px²] a streak may cover; longer ones are skipped.
MAX_STREAK_PIXELS = 65536
#: Below this radius [px] a sprite's footprint is normalised to its integral.
NORMALISE_BELOW = 2.5


@ti.data_oriented
class SpriteRenderer:
    """Draws every visible additive kind of a pool into a :class:`Framebuffer`.

    Kinds whose sprites blend ``over`` are left to
    :class:`engine.render.translucent.TranslucentRenderer`.
    """

    def __init__(self, pool: ParticlePool, appearance: Appearance, framebuffer: Framebuffer, geometry=None):
        self.pool = pool
        self.appearance = appearance
        self.looks: list[KindLook] = appearance.looks
        self.framebuffer = framebuffer
        self.raster = Raster(framebuffer.width, framebuffer.height)
        # Opaque geometry to depth-test against (a GeometryRenderer), or None.
        self.geometry = geometry
        self.has_geometry = geometry is not None
        self.active = any(k.additive for k in self.looks)
        self.additive_looks = [(k, look) for k, look in enumerate(self.looks) if look.additive]
        self.max_radius = max_radius(framebuffer.height)

    def stage_names(self) -> list[str]:
        names = sorted({k.look.name for k in self.looks if k.additive})
        return [f"render: {n}s (additive)" for n in names]

    @ti.func
    def _visible(self, y: ti.i32, x: ti.i32, depth: float, soft: ti.template()) -> float:
        """Share of pixel (y, x) not hidden by nearer opaque geometry.

        With a soft distance ``soft`` [m] the sprite fades out linearly over
        that depth in front of the geometry (soft particles, Lorach 2007,
        NVIDIA "Soft Particles"), instead of cutting into it.
        """
        seen = 1.0
        if ti.static(self.has_geometry):
            if 0 <= x < self.framebuffer.width and 0 <= y < self.framebuffer.height:
                if ti.static(soft > 0.0):
                    g = self.geometry
                    s = ti.static(g.ss)
                    total = 0.0
                    for sy, sx in ti.static(ti.ndrange(s, s)):
                        behind = g.sample_depth[y * s + sy, x * s + sx] - depth
                        total += ti.math.clamp(behind / soft, 0.0, 1.0)
                    seen = total / (s * s)
                else:
                    seen = self.geometry.visible_fraction(y, x, depth)
        return seen

    @ti.func
    def _add(self, y: ti.i32, x: ti.i32, depth: float, light: vec3, soft: ti.template()):
        """Add light at a pixel, hidden where opaque geometry is nearer than ``depth``."""
        if ti.static(self.has_geometry):
            light *= self._visible(y, x, depth, soft)
        self.framebuffer.add(y, x, light)

    @ti.func
    def _splat_sprite(self, cx: float, cy: float, depth: float, radius: float, light: vec3,
                      kind: ti.template()):
        fb = self.framebuffer
        r = ti.max(radius, 1.0)
        light *= (radius / r) ** 2
        r = ti.min(r, self.max_radius)
        x0 = ti.max(ti.i32(ti.floor(cx - r)), 0)
        x1 = ti.min(ti.i32(ti.ceil(cx + r)), fb.width - 1)
        y0 = ti.max(ti.i32(ti.floor(cy - r)), 0)
        y1 = ti.min(ti.i32(ti.ceil(cy + r)), fb.height - 1)
        inv_r2 = 1.0 / (r * r)
        if r < NORMALISE_BELOW:
            # Few pixel centres sample a small footprint, and their sum swings
            # with the sub-pixel position; scale it to the kernel's integral,
            # pi r^2 / 3, so the sprite's total light does not flicker.
            total = 0.0
            for py in range(y0, y1 + 1):
                col0, col1 = disc_columns(cx, float(py) + 0.5 - cy, r, x0, x1, 1.0)
                for px in range(col0, col1 + 1):
                    dx, dy = float(px) + 0.5 - cx, float(py) + 0.5 - cy
                    total += ti.max(1.0 - (dx * dx + dy * dy) * inv_r2, 0.0) ** 2
            if total > 0.0:
                light *= (math.pi * r * r / 3.0) / total
        for py in range(y0, y1 + 1):
            col0, col1 = disc_columns(cx, float(py) + 0.5 - cy, r, x0, x1, 1.0)
            for px in range(col0, col1 + 1):
                dx = float(px) + 0.5 - cx
                dy = float(py) + 0.5 - cy
                q = 1.0 - (dx * dx + dy * dy) * inv_r2
                if q > 0.0:
                    self._add(py, px, depth, light * (q * q), kind.soft)

    @ti.func
    def _splat_image(self, i: ti.i32, kind: ti.template(), a: float, cx: float, cy: float, depth: float,
                     radius: float, light: vec3):
        """A textured, rotated sprite: light times the image's premultiplied colour."""
        fb = self.framebuffer
        look = self.appearance
        r = ti.max(radius, 1.0)
        light *= (radius / r) ** 2
        r = ti.min(r, self.max_radius)
        theta = look.angle(i)
        c, s = ti.cos(theta), ti.sin(theta)
        first, second, w = look.frame(i, kind, a)
        reach = r * kind.reach
        x0 = ti.max(ti.i32(ti.floor(cx - reach)), 0)
        x1 = ti.min(ti.i32(ti.ceil(cx + reach)), fb.width - 1)
        y0 = ti.max(ti.i32(ti.floor(cy - reach)), 0)
        y1 = ti.min(ti.i32(ti.ceil(cy + reach)), fb.height - 1)
        inv_r = 1.0 / r
        for py in range(y0, y1 + 1):
            col0, col1 = x0, x1
            if ti.static(kind.round):
                col0, col1 = disc_columns(cx, float(py) + 0.5 - cy, reach, x0, x1, 1.0)
            for px in range(col0, col1 + 1):
                offset = vec2(float(px) + 0.5 - cx, cy - float(py) - 0.5) * inv_r
                texel = look.coverage(kind, offset, c, s, first, second, w)
                if texel.w > 0.0 or texel.xyz.max() > 0.0:
                    self._add(py, px, depth, light * texel.xyz, kind.soft)

    @ti.func
    def _splat_streak(self, a: vec2, b: vec2, depth: float, half_width: float, light: vec3):
        """An anti-aliased line from ``a`` to ``b`` [px], ``half_width`` px either side."""
        fb = self.framebuffer
        w = ti.max(half_width, 0.5)
        light *= ti.min(half_width / w, 1.0)  # thinner than a pixel: dimmer, not wider
        lo = ti.max(ti.floor(ti.min(a, b) - w - 1.0), 0.0)
        hi = ti.min(ti.ceil(ti.max(a, b) + w + 1.0), vec2(fb.width - 1, fb.height - 1))
        # Bound the cost of a streak that crosses the screen.
        if (hi - lo).x * (hi - lo).y < MAX_STREAK_PIXELS:
            axis = b - a
            length2 = axis.dot(axis)
            for py in range(ti.i32(lo.y), ti.i32(hi.y) + 1):
                for px in range(ti.i32(lo.x), ti.i32(hi.x) + 1):
                    q = vec2(px + 0.5, py + 0.5)
                    t = 0.0
                    if length2 > 1e-12:
                        t = ti.math.clamp((q - a).dot(axis) / length2, 0.0, 1.0)
                    distance = (q - (a + axis * t)).norm()
                    coverage = ti.math.clamp(w + 0.5 - distance, 0.0, 1.0)  # 1 px anti-aliased edge
                    if coverage > 0.0:
                        self._add(py, px, depth, light * coverage, 0.0)

    @ti.func
    def _splat_dot(self, cx: float, cy: float, depth: float, light: vec3):
        gx = cx - 0.5
        gy = cy - 0.5
        x0 = ti.i32(ti.floor(gx))
        y0 = ti.i32(ti.floor(gy))
        fx = gx - x0
        fy = gy - y0
        self._add(y0, x0, depth, light * ((1 - fx) * (1 - fy)), 0.0)
        self._add(y0, x0 + 1, depth, light * (fx * (1 - fy)), 0.0)
        self._add(y0 + 1, x0, depth, light * ((1 - fx) * fy), 0.0)
        self._add(y0 + 1, x0 + 1, depth, light * (fx * fy), 0.0)

    def draw(self, view: View, newest: int = 0) -> None:
        """Add the light of every additive particle seen from ``view``; ``newest``: the column of the
        pool's ribbon history that the last frame wrote."""
        if self.active:
            self._draw(view, newest)

    @ti.kernel
    def _draw(self, view: View, newest: ti.i32):
        """Accumulate every living, born, visible particle."""
        each_slot(self.pool.capacity, self._draw_slot, (view, newest))  # dealt: the living gather low

    @ti.func
    def _draw_slot(self, i: ti.i32, view: ti.template(), newest: ti.i32):
        p = self.pool
        if p.shown(i):
            x = p.position[i]
            z = view_depth(view, x)
            if z > NEAR:
                cx, cy = project_at(view, self.raster, x, z)
                dispatch(p.kind_of(i), self.additive_looks, self._draw_kind, (i, view, cx, cy, z, newest))

    @ti.func
    def _draw_kind(self, kind: ti.template(), i: ti.i32, view: ti.template(), cx: float, cy: float, z: float,
                   newest: ti.i32):
        """Particle ``i``, of the additive look ``kind``, projected to (cx, cy) [px] at view depth ``z`` [m]."""
        p = self.pool
        look = self.appearance
        a = look.life_fraction(i)
        color, opacity = look.light(i, kind, a)
        light = color * opacity
        if ti.static(kind.is_sprite):
            radius = look.radius(i, kind, a) * view.focal / z
            if ti.static(kind.textured):
                self._splat_image(i, kind, a, cx, cy, z, radius, light)
            else:
                self._splat_sprite(cx, cy, z, radius, light, kind)
        elif ti.static(kind.is_dot):
            self._splat_dot(cx, cy, z, light)
        elif ti.static(kind.is_streak):
            start = p.previous_position[i]
            tail = project_at(view, self.raster, start, ti.max(view_depth(view, start), NEAR))
            width = look.radius(i, kind, a) * view.focal / z
            self._splat_streak(tail, vec2(cx, cy), z, width, light)
        elif ti.static(kind.is_ribbon):
            self._draw_ribbon(i, kind, view, vec2(cx, cy), z, look.radius(i, kind, a), light, newest)

    @ti.func
    def _ribbon_point(self, i: ti.i32, k: ti.i32, newest: ti.i32, view: ti.template()):
        """Point ``k`` of particle ``i``'s ribbon (0: where it is; k: where it was k − 1 frames before the
        start of this one) on screen [px], at view depth [m] (clamped to the near plane)."""
        p = self.pool
        x = p.position[i]
        if k > 0:
            n = ti.static(p.history_length)
            x = p.history[i, (newest - (k - 1) + n) % n]
        z = ti.max(view_depth(view, x), NEAR)
        return project_at(view, self.raster, x, z), z

    @ti.func
    def _draw_ribbon(self, i: ti.i32, kind: ti.template(), view: ti.template(), head: vec2, head_depth: float,
                     radius: float, light: vec3, newest: ti.i32):
        """Particle ``i``'s ribbon: ``length`` segments from its head, each a screen-space quad between
        mitred joints, anti-aliased across its width (1 px), its light and half-width (``radius`` [m] at
        the head) along the length from the look's curves.

        Each pixel belongs to the segment between the joint lines on either side of it (the line through
        a joint across the strip's direction there, the mean of its two segments'), so a bend lights no
        pixel twice and leaves none out; across, a pixel is lit by its distance to the segment's axis.
        """
        look = self.appearance
        fb = self.framebuffer
        n = ti.static(kind.look.length)
        before, _z_before = self._ribbon_point(i, 0, newest, view)
        here, z_here = head, head_depth
        after, z_after = self._ribbon_point(i, 1, newest, view)
        for k in range(n):
            beyond, z_beyond = after, z_after
            if k + 2 <= n:
                beyond, z_beyond = self._ribbon_point(i, k + 2, newest, view)
            # The joints' directions: at the head and the tail, their one segment's.
            t0, t1 = float(k) / n, float(k + 1) / n
            d0 = (after - before).normalized(1e-6) if k > 0 else (after - here).normalized(1e-6)
            d1 = (beyond - here).normalized(1e-6) if k + 1 < n else (after - here).normalized(1e-6)
            axis = after - here
            length2 = axis.dot(axis)
            if length2 > 1e-6:
                w0 = radius * look.along(kind.width_length_row, t0).x * view.focal / z_here
                w1 = radius * look.along(kind.width_length_row, t1).x * view.focal / z_after
                c0 = light * look.along(kind.color_length_row, t0) * look.along(kind.opacity_length_row, t0).x
                c1 = light * look.along(kind.color_length_row, t1) * look.along(kind.opacity_length_row, t1).x
                reach = ti.max(ti.max(w0, w1), 0.5) + 1.0
                lo = ti.max(ti.floor(ti.min(here, after) - reach), 0.0)
                hi = ti.min(ti.ceil(ti.max(here, after) + reach), vec2(fb.width - 1, fb.height - 1))
                if (hi - lo).x * (hi - lo).y < MAX_STREAK_PIXELS:
                    # Each row visits only the columns within reach of the segment's line (no pixel past
                    # it has any coverage): a long diagonal segment costs its area, not its box's.
                    across = vec2(-axis.y, axis.x) / ti.sqrt(length2)
                    slab = ti.max(ti.max(w0, w1), 0.5) + 0.5
                    for py in range(ti.i32(lo.y), ti.i32(hi.y) + 1):
                        first, last = ti.i32(lo.x), ti.i32(hi.x)
                        offset = across.y * (float(py) + 0.5 - here.y)
                        if ti.abs(across.x) > 1e-6:
                            a = here.x + (-slab - offset) / across.x
                            b = here.x + (slab - offset) / across.x
                            # Clamped before the casts: a line near the horizontal reaches far off the box.
                            left = ti.math.clamp(ti.min(a, b), lo.x - 1.0, hi.x + 1.0)
                            right = ti.math.clamp(ti.max(a, b), lo.x - 1.0, hi.x + 1.0)
                            first = ti.max(first, ti.i32(ti.floor(left - 0.5)))
                            last = ti.min(last, ti.i32(ti.ceil(right - 0.5)))
                        elif ti.abs(offset) > slab:
                            last = first - 1
                        for px in range(first, last + 1):
                            q = vec2(px + 0.5, py + 0.5)
                            if (q - here).dot(d0) >= 0.0 and (q - after).dot(d1) < 0.0:
                                u = ti.math.clamp((q - here).dot(axis) / length2, 0.0, 1.0)
                                distance = (q - (here + axis * u)).norm()
                                half = w0 + (w1 - w0) * u
                                w = ti.max(half, 0.5)
                                coverage = ti.math.clamp(w + 0.5 - distance, 0.0, 1.0) * ti.min(half / w, 1.0)
                                if coverage > 0.0:
                                    self._add(py, px, z_here + (z_after - z_here) * u,
                                              (c0 + (c1 - c0) * u) * coverage, 0.0)
            before, here, after = here, after, beyond
            z_here, z_after = z_after, z_beyond
