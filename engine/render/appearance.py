"""What a particle looks like at its age: colour, opacity, radius, angle and image.

The additive splatter (:mod:`engine.render.sprites`) and the sorted
translucent pass (:mod:`engine.render.translucent`) both read particles
through this one place, so a look means the same thing in either blend mode.

Per kind, brightness over life is ``intensity · (1 − a)^fade · opacity(a)``
and the colour ``colour · gradient(a)`` (cooling from white over ``flash``),
with ``a`` the normalised age; the radius is ``size · (1 − shrink · a) ·
size_curve(a)``. Curves are baked into one table field and sprite images
into one atlas of premultiplied RGBA layers; neither is allocated when no
kind uses it.
"""


from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine.render.curves import TABLE_SIZE
from engine.render.looks import Dot, Hidden, Ribbon, Sprite, Streak
from engine.render.textures import TEXTURE_SIZE, Flipbook, shape_layers, support_radius
from engine.sim import fields
from engine.sim.pool import ParticlePool
from engine.sim.rng import uniform01

vec2 = ti.math.vec2
vec3 = ti.math.vec3
vec4 = ti.math.vec4


def _baked(curve, rows: list) -> int:
    """Append ``curve``'s table to ``rows`` as three columns (a scalar curve's repeated); its row."""
    table = curve.table()
    rows.append(table if table.ndim == 2 else np.repeat(table[:, None], 3, axis=1))
    return len(rows) - 1


def _noise(noise) -> tuple | None:
    """A :class:`~engine.render.curves.Noise` as compile-time numbers, or None."""
    return None if noise is None else (float(noise.amplitude), float(noise.frequency), int(noise.seed))


@dataclass
class KindLook:
    """What the renderer needs of one particle kind, as compile-time values."""

    look: object
    color: tuple | None  # constant colour, or None to read the attribute
    size: float | None  # constant radius [m], or None to read the attribute

    def __post_init__(self):
        look = self.look
        self.visible = not isinstance(look, Hidden) and isinstance(look, (Sprite, Dot, Streak, Ribbon))
        self.is_sprite = isinstance(look, Sprite)
        self.is_dot = isinstance(look, Dot)
        self.is_streak = isinstance(look, Streak)
        self.is_ribbon = isinstance(look, Ribbon)
        self.over = self.is_sprite and look.blend == "over"
        self.additive = self.visible and not self.over
        self.has_constant_color = self.color is not None
        self.has_constant_size = self.size is not None
        self.textured = self.is_sprite and look.shape != "soft"
        # Smooth images with no sharp detail, which the translucent pass may
        # draw at reduced resolution when they are big on screen.
        self.reducible = self.is_sprite and isinstance(look.shape, str) and look.shape in ("soft", "smoke")
        # Procedural images vanish outside their inscribed circle (smoke's well
        # inside it), so a turned one reaches only its support; a user's image
        # may fill its corners, reaching the rotated square's half-diagonal.
        self.round = self.is_sprite and isinstance(look.shape, str)
        self.reach = support_radius(look.shape) if self.round else 1.4143  # in radii
        self.soft = float(look.soft) if self.is_sprite else 0.0
        self.lit = self.is_sprite and look.lit
        self.self_shadows = self.lit and look.self_shadow > 0.0
        self.has_soft = self.soft > 0.0
        # Rows in the curve table and layers in the atlas, set by Appearance; each curve's input,
        # (what it is keyed on, its first key, 1 / its keys' span) (engine.render.curves.INPUTS).
        self.color_row = self.opacity_row = self.size_row = -1
        self.color_input = self.opacity_input = self.size_input = ("life", 0.0, 1.0)
        self.has_color_curve = self.has_opacity_curve = self.has_size_curve = False
        # Wobbles of brightness or opacity, and of the radius: (amplitude, frequency, seed) or None.
        self.opacity_noise = _noise(getattr(look, "opacity_noise", None))
        self.size_noise = _noise(getattr(look, "size_noise", None))
        self.has_opacity_noise, self.has_size_noise = self.opacity_noise is not None, self.size_noise is not None
        # A ribbon's curves along its length, head 0 to tail 1 (rows in the table, -1 for none).
        self.color_length_row = self.opacity_length_row = self.width_length_row = -1
        self.layer_base, self.layer_count = 0, 1
        flipbook = look.shape if self.is_sprite and isinstance(look.shape, Flipbook) else None
        self.flipbook_over_life = flipbook is not None and flipbook.fps is None
        self.flipbook_fps = float(flipbook.fps) if flipbook is not None and flipbook.fps else 0.0
        self.flipbook_blend = bool(flipbook.blend) if flipbook is not None else False


@ti.data_oriented
class Appearance:
    """Curves and images of every kind of a pool, and the functions that read them."""

    def __init__(self, pool: ParticlePool, looks: list[KindLook]):
        self.pool = pool
        self.looks = looks
        rows = []
        layers = []
        for kind in looks:
            if not kind.visible:
                continue
            look = kind.look
            for label, attr in (("color_over_life", "color"), ("opacity_over_life", "opacity"),
                                ("size_over_life", "size")):
                curve = getattr(look, label, None)
                if curve is not None:
                    setattr(kind, f"{attr}_row", _baked(curve, rows))
                    low, high = curve.span
                    setattr(kind, f"{attr}_input", (curve.over, float(low), 1.0 / (high - low)))
            for label, attr in (("color_over_length", "color_length"), ("opacity_over_length", "opacity_length"),
                                ("width_over_length", "width_length")):
                curve = getattr(look, label, None)
                if curve is not None:
                    setattr(kind, f"{attr}_row", _baked(curve, rows))
            kind.has_color_curve = kind.color_row >= 0
            kind.has_opacity_curve = kind.opacity_row >= 0
            kind.has_size_curve = kind.size_row >= 0
            if kind.textured:
                images = shape_layers(look.shape)
                kind.layer_base, kind.layer_count = sum(len(x) for x in layers), len(images)
                layers.append(images)
        self.has_tables = bool(rows)
        self.has_atlas = bool(layers)
        if rows:
            self.tables = fields.vector(3, float, shape=(len(rows), TABLE_SIZE + 1))
            fields.fill(self.tables, np.stack(rows).astype(np.float32))
        if layers:
            atlas = np.concatenate(layers)
            self.atlas = fields.vector(4, float, shape=atlas.shape[:3])
            fields.fill(self.atlas, atlas.astype(np.float32))

    # -- per particle -------------------------------------------------------

    @ti.func
    def life_fraction(self, i: ti.i32) -> float:
        """Normalised age in [0, 1] (0 for kinds that do not age)."""
        a = 0.0
        if ti.static(self.pool.has_age):
            a = ti.math.clamp(self.pool.age[i] / ti.max(self.pool.lifespan[i], 1e-6), 0.0, 1.0)
        return a

    @ti.func
    def _curve(self, i: ti.i32, row: ti.template(), keyed: ti.template(), a: float) -> vec3:
        """Particle ``i``'s value of curve ``row``, keyed on ``keyed`` = (input, first key, 1 / span):
        the life fraction ``a``, or its age, speed or height."""
        over, low, inv_span = ti.static(keyed)
        u = a
        if ti.static(over == "age"):
            u = (self.pool.age[i] - low) * inv_span
        elif ti.static(over == "speed"):
            u = (self.pool.velocity[i].norm() - low) * inv_span
        elif ti.static(over == "height"):
            u = (self.pool.position[i].y - low) * inv_span
        return self._table(row, ti.math.clamp(u, 0.0, 1.0))

    @ti.func
    def along(self, row: ti.template(), t: float) -> vec3:
        """Curve ``row`` at ``t`` in [0, 1] (a ribbon's length); 1 where the look has no such curve (row -1)."""
        out = vec3(1.0)
        if ti.static(row >= 0):
            out = self._table(row, ti.math.clamp(t, 0.0, 1.0))
        return out

    @ti.func
    def _table(self, row: ti.template(), a: float) -> vec3:
        u = a * TABLE_SIZE
        k = ti.min(ti.i32(u), TABLE_SIZE - 1)
        f = u - k
        return self.tables[row, k] * (1.0 - f) + self.tables[row, k + 1] * f

    @ti.func
    def light(self, i: ti.i32, kind: ti.template(), a: float):
        """The particle's colour (linear RGB, HDR) and its opacity/brightness factor at age ``a``."""
        color = vec3(0.0)
        if ti.static(kind.has_constant_color):
            color = vec3(kind.color)
        else:
            color = self.pool.color[i]
        if ti.static(kind.has_color_curve):
            color *= self._curve(i, kind.color_row, kind.color_input, a)
        if ti.static(kind.look.flash > 0.0):
            hot = ti.max(0.0, 1.0 - a / kind.look.flash)
            color = color + (vec3(ti.max(color.max(), 1.0)) - color) * hot * hot
        opacity = 1.0
        if ti.static(kind.look.fade > 0.0):
            opacity = ti.pow(1.0 - a, kind.look.fade)
        if ti.static(kind.has_opacity_curve):
            opacity *= self._curve(i, kind.opacity_row, kind.opacity_input, a).x
        if ti.static(kind.has_opacity_noise):
            opacity *= self._wobble(i, kind.opacity_noise, 0)
        return color * kind.look.intensity, opacity

    @ti.func
    def radius(self, i: ti.i32, kind: ti.template(), a: float) -> float:
        """World radius [m] at age ``a``."""
        size = 0.0
        if ti.static(kind.has_constant_size):
            size = kind.size
        else:
            size = self.pool.size[i]
        if ti.static(kind.is_sprite):
            size *= 1.0 - kind.look.shrink * a
        if ti.static(kind.has_size_curve):
            size *= self._curve(i, kind.size_row, kind.size_input, a).x
        if ti.static(kind.has_size_noise):
            size *= self._wobble(i, kind.size_noise, 1)
        return size

    @ti.func
    def _wobble(self, i: ti.i32, noise: ti.template(), which: ti.template()) -> float:
        """1 + amplitude · n(frequency · age) for slot ``i``, at least 0 (:class:`~engine.render.curves.Noise`):
        value noise, a uniform draw in [−1, 1] at each whole u = frequency · age, smoothstepped between.
        ``which`` (0 opacity, 1 size) gives the two noises of a look draws of their own."""
        amplitude, frequency, seed = ti.static(noise)
        u = ti.max(self.pool.age[i], 0.0) * frequency
        knot = ti.floor(u)
        f = u - knot
        k = ti.cast(ti.cast(knot, ti.i32), ti.u32)
        stream = ti.static((seed * 2 + which) & 0xFFFFFFFF)
        before = 2.0 * uniform01(ti.u32(i), k, ti.u32(stream)) - 1.0
        after = 2.0 * uniform01(ti.u32(i), k + ti.u32(1), ti.u32(stream)) - 1.0
        n = before + (after - before) * (f * f * (3.0 - 2.0 * f))
        return ti.max(1.0 + amplitude * n, 0.0)

    @ti.func
    def angle(self, i: ti.i32) -> float:
        """Drawn orientation [rad]: rotation + spin · age."""
        theta = 0.0
        if ti.static(self.pool.has_rotation):
            theta = self.pool.rotation[i]
        if ti.static(self.pool.has_spin):
            theta += self.pool.spin[i] * ti.max(self.pool.age[i], 0.0)
        return theta

    @ti.func
    def frame(self, i: ti.i32, kind: ti.template(), a: float):
        """Atlas layers to show (first, second) and the weight of the second."""
        first, second, w = kind.layer_base, kind.layer_base, 0.0
        if ti.static(kind.layer_count > 1):
            n = ti.static(kind.layer_count)
            f = 0.0
            if ti.static(kind.flipbook_over_life):
                f = ti.min(a * n, n - 1.0)  # each frame an equal share of life; the last holds
            else:
                age = 0.0
                if ti.static(self.pool.has_age):
                    age = ti.max(self.pool.age[i], 0.0)
                f = age * kind.flipbook_fps
                f = f - ti.floor(f / n) * n  # loop
            k = ti.min(ti.i32(f), n - 1)
            first = kind.layer_base + k
            if ti.static(kind.flipbook_blend):
                w = f - k
                if ti.static(kind.flipbook_over_life):
                    second = kind.layer_base + ti.min(k + 1, n - 1)
                else:
                    second = kind.layer_base + (k + 1) % n
            else:
                second = first
        return first, second, w

    @ti.func
    def _texel(self, layer: ti.i32, u: float, v: float) -> vec4:
        """Bilinear sample of a layer at (u, v) in [-1, 1]² (v up); zero outside."""
        s = ti.static(TEXTURE_SIZE)
        tx = (u + 1.0) * 0.5 * s - 0.5
        ty = (1.0 - v) * 0.5 * s - 0.5
        x0 = ti.i32(ti.floor(tx))
        y0 = ti.i32(ti.floor(ty))
        fx, fy = tx - x0, ty - y0
        out = vec4(0.0)
        for dy, dx in ti.static(ti.ndrange(2, 2)):
            x, y = x0 + dx, y0 + dy
            if 0 <= x < s and 0 <= y < s:
                wx = fx if dx == 1 else 1.0 - fx
                wy = fy if dy == 1 else 1.0 - fy
                out += self.atlas[layer, y, x] * (wx * wy)
        return out

    @ti.func
    def coverage(self, kind: ti.template(), offset: vec2, cos_t: float, sin_t: float, frame_a: ti.i32,
                 frame_b: ti.i32, frame_w: float) -> vec4:
        """Premultiplied RGBA of the sprite's image at ``offset`` (in units of its radius, y up)."""
        out = vec4(0.0)
        if ti.static(kind.textured):
            # Rotate the sample into the sprite's frame (by −angle).
            u = cos_t * offset.x + sin_t * offset.y
            v = -sin_t * offset.x + cos_t * offset.y
            inside = ti.abs(u) < 1.0 and ti.abs(v) < 1.0
            if ti.static(kind.round):
                inside = offset.dot(offset) < 1.0
            if inside:
                out = self._texel(frame_a, u, v)
                if ti.static(kind.flipbook_blend):
                    out = out * (1.0 - frame_w) + self._texel(frame_b, u, v) * frame_w
        else:
            q = 1.0 - offset.dot(offset)
            if q > 0.0:
                out = vec4(q * q)  # the soft kernel (1 − d²)², white
        return out
