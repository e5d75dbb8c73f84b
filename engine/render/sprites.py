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
from dataclasses import dataclass

import taichi as ti

from ..pool import ParticlePool, SlotState
from .framebuffer import Framebuffer
from .looks import Dot, Hidden, Sprite, Streak

vec3 = ti.math.vec3
vec2 = ti.math.vec2

#: Nearest depth drawn [m]; particles closer to the eye are skipped.
NEAR = 0.05
#: Largest projected sprite radius [px]; bounds the cost of a sprite at the lens.
MAX_RADIUS = 64.0
#: Largest bounding box [px²] a streak may cover; longer ones are skipped.
MAX_STREAK_PIXELS = 65536
#: Below this radius [px] a sprite's footprint is normalised to its integral.
NORMALISE_BELOW = 4.0


@dataclass
class KindLook:
    """What the renderer needs of one particle kind."""

    look: object
    color: tuple | None  # constant colour, or None to read the attribute
    size: float | None  # constant radius [m], or None to read the attribute

    def __post_init__(self):
        # Compile-time flags for the draw kernel.
        self.visible = not isinstance(self.look, Hidden)
        self.is_sprite = isinstance(self.look, Sprite)
        self.is_dot = isinstance(self.look, Dot)
        self.is_streak = isinstance(self.look, Streak)
        self.has_constant_color = self.color is not None
        self.has_constant_size = self.size is not None


@ti.data_oriented
class SpriteRenderer:
    """Draws every visible kind of a pool into a :class:`Framebuffer`."""

    def __init__(self, pool: ParticlePool, looks: list[KindLook], framebuffer: Framebuffer, geometry=None):
        self.pool = pool
        self.looks = looks
        self.framebuffer = framebuffer
        # Opaque geometry to depth-test against (a GeometryRenderer), or None.
        self.geometry = geometry
        self.has_geometry = geometry is not None

    def stage_names(self) -> list[str]:
        names = sorted({k.look.name for k in self.looks if k.visible})
        return [f"render: {n}s (additive)" for n in names]

    @ti.func
    def _life_fraction(self, i: ti.i32) -> ti.f32:
        a = 0.0
        if ti.static(self.pool.has_age):
            a = ti.math.clamp(self.pool.age[i] / ti.max(self.pool.lifespan[i], 1e-6), 0.0, 1.0)
        return a

    @ti.func
    def _light(self, i: ti.i32, kind: ti.template(), a: ti.f32) -> vec3:
        """The particle's emitted colour after fade and flash."""
        color = vec3(0.0)
        if ti.static(kind.has_constant_color):
            color = vec3(kind.color)
        else:
            color = self.pool.color[i]
        brightness = kind.look.intensity
        if ti.static(kind.look.fade > 0.0):
            brightness *= ti.pow(1.0 - a, kind.look.fade)
        if ti.static(kind.look.flash > 0.0):
            hot = ti.max(0.0, 1.0 - a / kind.look.flash)
            color = color + (vec3(ti.max(color.max(), 1.0)) - color) * hot * hot
        return color * brightness

    @ti.func
    def _add(self, y: ti.i32, x: ti.i32, depth: ti.f32, light: vec3):
        """Add light at a pixel, hidden where opaque geometry is nearer than ``depth``."""
        fb = self.framebuffer
        if ti.static(self.has_geometry):
            if 0 <= x < fb.width and 0 <= y < fb.height:
                light *= self.geometry.visible_fraction(y, x, depth)
        fb.add(y, x, light)

    @ti.func
    def _splat_sprite(self, cx: ti.f32, cy: ti.f32, depth: ti.f32, radius: ti.f32, light: vec3):
        fb = self.framebuffer
        r = ti.max(radius, 1.0)
        light *= (radius / r) ** 2
        r = ti.min(r, MAX_RADIUS)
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
                for px in range(x0, x1 + 1):
                    dx, dy = ti.f32(px) + 0.5 - cx, ti.f32(py) + 0.5 - cy
                    total += ti.max(1.0 - (dx * dx + dy * dy) * inv_r2, 0.0) ** 2
            if total > 0.0:
                light *= (math.pi * r * r / 3.0) / total
        for py in range(y0, y1 + 1):
            for px in range(x0, x1 + 1):
                dx = ti.f32(px) + 0.5 - cx
                dy = ti.f32(py) + 0.5 - cy
                q = 1.0 - (dx * dx + dy * dy) * inv_r2
                if q > 0.0:
                    self._add(py, px, depth, light * (q * q))

    @ti.func
    def _splat_streak(self, a: vec2, b: vec2, depth: ti.f32, half_width: ti.f32, light: vec3):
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
                        self._add(py, px, depth, light * coverage)

    @ti.func
    def _splat_dot(self, cx: ti.f32, cy: ti.f32, depth: ti.f32, light: vec3):
        gx = cx - 0.5
        gy = cy - 0.5
        x0 = ti.i32(ti.floor(gx))
        y0 = ti.i32(ti.floor(gy))
        fx = gx - x0
        fy = gy - y0
        self._add(y0, x0, depth, light * ((1 - fx) * (1 - fy)))
        self._add(y0, x0 + 1, depth, light * (fx * (1 - fy)))
        self._add(y0 + 1, x0, depth, light * ((1 - fx) * fy))
        self._add(y0 + 1, x0 + 1, depth, light * (fx * fy))

    @ti.kernel
    def draw(self, eye: vec3, right: vec3, up: vec3, forward: vec3, focal: ti.f32):
        """Accumulate every living, born, visible particle; ``focal`` in pixels."""
        p = self.pool
        fb = self.framebuffer
        for i in range(p.capacity):
            if p.state[i] == SlotState.ALIVE:
                born = True
                if ti.static(p.has_age):
                    born = p.age[i] >= 0.0
                d = p.position[i] - eye
                z = d.dot(forward)
                if born and z > NEAR:
                    cx = 0.5 * fb.width + focal * d.dot(right) / z
                    cy = 0.5 * fb.height - focal * d.dot(up) / z
                    k = 0
                    if ti.static(p.has_kind):
                        k = ti.i32(p.kind[i])
                    for kk, kind in ti.static(enumerate(self.looks)):
                        if ti.static(kind.visible):
                            if k == kk:
                                a = self._life_fraction(i)
                                light = self._light(i, kind, a)
                                if ti.static(kind.is_sprite):
                                    size = 0.0
                                    if ti.static(kind.has_constant_size):
                                        size = kind.size
                                    else:
                                        size = p.size[i]
                                    size *= 1.0 - kind.look.shrink * a
                                    self._splat_sprite(cx, cy, z, size * focal / z, light)
                                elif ti.static(kind.is_dot):
                                    self._splat_dot(cx, cy, z, light)
                                elif ti.static(kind.is_streak):
                                    size = 0.0
                                    if ti.static(kind.has_constant_size):
                                        size = kind.size
                                    else:
                                        size = p.size[i]
                                    start = p.previous_position[i] - eye
                                    z0 = ti.max(start.dot(forward), NEAR)
                                    tail = vec2(0.5 * fb.width + focal * start.dot(right) / z0,
                                                0.5 * fb.height - focal * start.dot(up) / z0)
                                    self._splat_streak(tail, vec2(cx, cy), z, size * focal / z, light)
