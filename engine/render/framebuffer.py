"""A fixed-point HDR framebuffer and its resolve to 8-bit sRGB.

Light is accumulated as integers (``FIXED_ONE`` units per unit of linear
radiance) with integer atomics: addition of integers is associative, so the
frame is bit-identical whatever order threads add in (float atomics are not;
``shared/NOTES.md``). The resolve adds the background, applies exposure and a
filmic tone curve, encodes sRGB with a tiny deterministic dither against
banding, and clears the accumulator, in one launch (plus bloom's, where a
scene glows).

Most pixels of most frames show only the background, whose dithered 8-bit
image depends on nothing but the background, the exposure and the mode: it
is made once (the backdrop), each frame starts as a copy of it on the host
(one memcpy), and the resolve writes only the pixels something covers,
straight into that NumPy array, so no copy of the image follows. ``add``
and the translucent pass mark the row spans they light (:meth:`Framebuffer.mark`),
so spans nothing lit are passed over without reading the accumulator or the
translucent layer; all of them are read where the opaque layer covers the
frame, since its pass writes every pixel, except where the still floor lies
in the backdrop with the props (``attach_still_layer``).
"""


import numpy as np
import taichi as ti

from engine.render.view import View
from engine.sim import fields
from engine.sim.rng import mix32
from engine.sim.schedule import dealt_range, dealt_row
from engine.sim.timing import NO_CLOCK, StageClock

vec3 = ti.math.vec3

#: Fixed-point units per unit of linear radiance: resolves 6e-5 (below the
#: darkest 8-bit sRGB step, 3e-4) and holds up to 131071 before an i32 wraps.
FIXED_ONE = 16384.0
#: Largest single contribution, so no pixel can wrap (8000 sprites at the cap).
MAX_CONTRIBUTION = 16.0
#: Pixels of a row that share one "lit" mark: a sprite's few pixels mark one or
#: two spans; the resolve and the bloom pass over spans nothing lit.
SPAN = 32


@ti.func
def aces_filmic(x: vec3) -> vec3:
    """Narkowicz's fit of the ACES filmic curve (2015), input pre-scaled by 0.6."""
    x *= 0.6
    return ti.math.clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


#: Entries of the sRGB encoding table over linear [0, 1]; with linear
#: interpolation the table is exact on the curve's linear toe and within 0.02
#: of an 8-bit level elsewhere, and costs a fifth of three ``pow`` calls.
SRGB_TABLE_SIZE = 4096


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 transfer function, linear [0, 1] to encoded [0, 1]."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1.0 / 2.4) - 0.055)


def aces_filmic_numpy(x: np.ndarray) -> np.ndarray:
    """:func:`aces_filmic` on the host."""
    x = 0.6 * np.asarray(x, dtype=np.float64)
    return np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


# The whole display transform of one channel, exposed light -> 8-bit level
# (ACES, then sRGB, times 255), is one smooth 1-D function, so the resolve
# reads it from a table instead of computing it: two divisions and three
# table reads a pixel become one read. The table is indexed by the bits of
# the float32 input, TONE_SHIFT bits dropped: 2^(23 - TONE_SHIFT) entries per
# octave from 2^-14 to 2^6, log-spaced like the eye's sensitivity and found
# with integer operations only (the mantissa is linear in x within an octave,
# so interpolating on the dropped bits interpolates linearly in x).
TONE_SHIFT = 13
TONE_LOW = 113 << 23  # float32 bits of 2^-14 (6.1e-5: below a hundredth of a level)
TONE_HIGH = 133 << 23  # 2^6: ACES is within 0.1 level of white beyond
TONE_SIZE = (TONE_HIGH - TONE_LOW) >> TONE_SHIFT
TONE_LOWEST = 2.0 ** -14


def tone_table() -> np.ndarray:
    """(TONE_SIZE + 1,) float32 output levels at the table's inputs."""
    bits = (TONE_LOW + (np.arange(TONE_SIZE + 1, dtype=np.int64) << TONE_SHIFT)).astype(np.uint32)
    return (255.0 * srgb_encode(aces_filmic_numpy(bits.view(np.float32)))).astype(np.float32)


@ti.data_oriented
class Framebuffer:
    """``height`` × ``width`` pixels; row 0 is the top of the image.

    Layers, each allocated only when the scene draws into it: ``accum``
    (additive light, fixed point), ``geometry_color``/``geometry_coverage``
    (opaque geometry, premultiplied by coverage), ``over`` (translucent
    sprites: premultiplied colour and the transmittance left, RGBA float).
    Drawn back to front they make ``over + T · (accum + geometry + background
    · (1 − coverage))``.
    """

    def __init__(self, width: int, height: int, geometry: bool = False, over: bool = False):
        self.width = width
        self.height = height
        self.has_geometry = geometry
        self.has_over = over
        self.bloom = None
        self.has_bloom = False
        self.still_layer = None
        fields.allocate(self, self.layout(width, height, geometry, over))
        if over:
            fields.fill(self.over, np.broadcast_to(np.float32([0, 0, 0, 1]), (height, width, 4)).copy())
        grid = np.linspace(0.0, 1.0, SRGB_TABLE_SIZE + 1)
        fields.fill(self.srgb_table, (255.0 * srgb_encode(grid)).astype(np.float32))
        fields.fill(self.tone, tone_table())
        self.spans = span_count(width)
        self.backdrop = None  # the image of the background alone (see _backdrop_for)
        self.backdrop_key = None
        self.frame = None  # the image of the last resolve

    @staticmethod
    def layout(width: int, height: int, geometry: bool = False, over: bool = False) -> list:
        """Every field of a framebuffer with these layers, as (FieldSpec, shape) pairs."""
        spec, pixels = fields.FieldSpec, (height, width)
        layout = [(spec("accum", ti.i32, (3,)), pixels)]
        if geometry:
            # The opaque layer (:mod:`engine.render.geometry`): colour premultiplied
            # by coverage, and the share of each pixel it covers.
            layout += [(spec("geometry_color", float, (3,)), pixels), (spec("geometry_coverage", float), pixels)]
        if over:
            layout.append((spec("over", float, (4,)), pixels))
        layout += [(spec("lit", ti.u8), (height, span_count(width))),
                   (spec("srgb_table", float), SRGB_TABLE_SIZE + 1),
                   (spec("background_levels", float, (3,)), height), (spec("tone", float), TONE_SIZE + 1)]
        return layout

    def attach_still_layer(self, layer) -> None:
        """Let ``layer`` (a :class:`engine.render.geometry.GeometryRenderer` with a floor or props) draw
        what does not move into the backdrop: while ``layer.cached``, the backdrop holds the still scene,
        seen from ``layer.view``, and the resolve draws only the spans ``layer`` marks in ``lit``."""
        self.still_layer = layer

    def attach_bloom(self, bloom) -> None:
        """Add ``bloom`` (a :class:`engine.render.bloom.BloomStage`) to the resolve."""
        self.bloom = bloom
        self.has_bloom = True

    @ti.kernel
    def clear(self):
        for y, x in self.accum:
            self.accum[y, x] = ti.Vector([0, 0, 0])
        for y, s in self.lit:
            self.lit[y, s] = ti.u8(0)

    @ti.func
    def add(self, y: ti.i32, x: ti.i32, light: vec3):
        """Add linear radiance at pixel (y, x); outside the image it is dropped."""
        if 0 <= x < self.width and 0 <= y < self.height:
            units = ti.cast(ti.min(light, MAX_CONTRIBUTION) * FIXED_ONE + 0.5, ti.i32)
            for c in ti.static(range(3)):
                if units[c] > 0:
                    ti.atomic_add(self.accum[y, x][c], units[c])
            self.mark(y, x)

    @ti.func
    def mark(self, y: ti.i32, x: ti.i32):
        """Mark the span holding pixel (y, x) as holding light, so the resolve and the bloom read it."""
        # Every thread that marks a span writes the same 1: no order can change the result.
        self.lit[y, self.span_of(x)] = ti.u8(1)

    @ti.func
    def span_of(self, x: ti.i32) -> ti.i32:
        """The span that holds column ``x``."""
        return x // SPAN

    @ti.func
    def span_lit(self, y: ti.i32, s: ti.i32) -> ti.i32:
        """Whether ``add`` reached span ``s`` (pixels ``s · SPAN`` on) of row ``y`` since the last resolve."""
        return ti.i32(self.lit[y, s])

    @ti.func
    def _layers(self, y: ti.i32, x: ti.i32, lit: ti.i32):
        """Light in front of the background (linear) and the share of the background still seen.

        ``lit`` 0: the span holding (y, x) is known unlit, so the accumulator is not read.
        """
        light = vec3(0.0)
        if lit:
            light = ti.cast(self.accum[y, x], float) / FIXED_ONE
        through = 1.0
        if ti.static(self.has_geometry):
            light += self.geometry_color[y, x]
            through = 1.0 - self.geometry_coverage[y, x]
        if ti.static(self.has_over):
            held = self.over[y, x]
            light = held.xyz + held.w * light
            through *= held.w
        return light, through

    @ti.func
    def radiance(self, y: ti.i32, x: ti.i32) -> vec3:
        """Linear light of pixel (y, x) without the background (what may glow)."""
        light, _through = self._layers(y, x, 1)
        return light

    @ti.func
    def _encode(self, c: vec3) -> vec3:
        """Linear [0, 1] to 8-bit sRGB levels [0, 255] through the table."""
        u = c * SRGB_TABLE_SIZE
        out = vec3(0.0)
        for k in ti.static(range(3)):
            i = ti.min(ti.i32(u[k]), SRGB_TABLE_SIZE - 1)
            f = u[k] - i
            out[k] = self.srgb_table[i] * (1.0 - f) + self.srgb_table[i + 1] * f
        return out

    @ti.func
    def _display(self, light: vec3) -> vec3:
        """Exposed linear light to 8-bit sRGB levels through the ACES + sRGB table."""
        out = vec3(0.0)
        for k in ti.static(range(3)):
            x = ti.max(light[k], 0.0)
            if x < TONE_LOWEST:
                out[k] = self.tone[0] * (x / TONE_LOWEST)  # the curve is linear down there
            else:
                bits = ti.min(ti.bit_cast(ti.cast(x, ti.f32), ti.i32), TONE_HIGH) - TONE_LOW
                i = bits >> TONE_SHIFT
                f = ti.cast(bits & ((1 << TONE_SHIFT) - 1), float) * (1.0 / (1 << TONE_SHIFT))
                out[k] = self.tone[i] * (1.0 - f) + self.tone[ti.min(i + 1, TONE_SIZE)] * f
        return out

    def resolve(self, bottom, top, exposure: float, transparent: bool = False, clock: StageClock = NO_CLOCK) -> None:
        """Tone-map every layer over a vertical background gradient (``bottom`` to ``top``), then clear.

        With ``transparent`` the background is left out and the image has a
        fourth channel, each pixel's opacity, over straight (unpremultiplied)
        colour. ``clock`` times the bloom and the resolve.
        """
        if self.has_bloom:
            with clock.stage("bloom"):
                self.bloom.run(exposure)
        with clock.stage("resolve"):
            still = self.still_layer is not None and self.still_layer.cached and not transparent
            frame = self._backdrop_for(bottom, top, exposure, transparent, still).copy()
            self._resolve(bottom, top, exposure, int(transparent), int(still), frame)
            self.frame = frame

    def _backdrop_for(self, bottom, top, exposure: float, transparent: bool, still: bool = False) -> np.ndarray:
        """The image of the background alone (and, ``still``, of the still layer's floor and props over it), made
        again only when what it depends on changes."""
        key = (tuple(float(c) for c in bottom), tuple(float(c) for c in top), float(exposure), bool(transparent),
               self.still_layer.still_version if still else None)
        if key != self.backdrop_key:
            self.backdrop = np.empty((self.height, self.width, 4 if transparent else 3), np.uint8)
            self._paint_backdrop(bottom, top, exposure, int(transparent), self.backdrop)
            if still:
                self._paint_still(self.still_layer, self.still_layer.view, bottom, top, exposure, self.backdrop)
            self.backdrop_key = key
        return self.backdrop

    @ti.func
    def _dithered(self, y: ti.i32, x: ti.i32, levels: vec3) -> vec3:
        """8-bit levels with a dither of ±0.5 LSB from a hash of the pixel: deterministic, kills banding."""
        noise = ti.cast(mix32(ti.u32(y * self.width + x)) >> ti.u32(8), float) / 16777216.0 - 0.5
        return ti.math.clamp(levels + 0.5 + noise, 0.0, 255.0)

    @ti.func
    def _store(self, image: ti.template(), y: ti.i32, x: ti.i32, levels: vec3, alpha: float,
               transparent: ti.i32):
        shown = self._dithered(y, x, levels)
        for k in ti.static(range(3)):
            image[y, x, k] = ti.cast(shown[k], ti.u8)
        if transparent:
            image[y, x, 3] = ti.cast(ti.math.clamp(alpha * 255.0 + 0.5, 0.0, 255.0), ti.u8)

    @ti.kernel
    def _paint_backdrop(self, bottom: vec3, top: vec3, exposure: float, transparent: ti.i32,
                        image: ti.types.ndarray(dtype=ti.u8, ndim=3)):
        for y in range(self.height):
            t = 1.0 - (float(y) + 0.5) / self.height
            self.background_levels[y] = self._display((bottom + (top - bottom) * t) * exposure)
        for y, x in ti.ndrange(self.height, self.width):
            # Over nothing a transparent pixel is black and clear (see _resolve_pixel).
            levels = vec3(0.0)
            if not transparent:
                levels = self.background_levels[y]
            self._store(image, y, x, levels, 0.0, transparent)

    @ti.kernel
    def _paint_still(self, layer: ti.template(), view: View, bottom: vec3, top: vec3, exposure: float,
                     image: ti.types.ndarray(dtype=ti.u8, ndim=3)):
        """Draw ``layer``'s still scene (floor, props) over the background of an opaque backdrop, each
        pixel as :meth:`_resolve_pixel` would with nothing else in it."""
        for y, x in ti.ndrange(self.height, self.width):
            color, coverage = layer.still_light(y, x, view)
            light = vec3(0.0)
            light += color
            through = 1.0 - coverage
            if ti.static(self.has_over):
                held = ti.math.vec4(0.0, 0.0, 0.0, 1.0)
                light = held.xyz + held.w * light
                through *= held.w
            glow = vec3(0.0)
            if not (light.max() == 0.0 and through == 1.0 and glow.max() == 0.0):
                t = 1.0 - (float(y) + 0.5) / self.height
                background = bottom + (top - bottom) * t
                self._store(image, y, x, self._display((light + background * through) * exposure + glow), 1.0, 0)

    @ti.kernel
    def _resolve(self, bottom: vec3, top: vec3, exposure: float, transparent: ti.i32, still: ti.i32,
                 image: ti.types.ndarray(dtype=ti.u8, ndim=3)):
        # Rows dealt to the threads (engine.sim.schedule), each row's spans in order: the busy
        # spans gather where the effect is.
        for k in range(ti.static(dealt_range(self.height, self.spans))):
            y, s = dealt_row(k, self.height, self.spans)
            if y < 0:
                continue
            begin, end = s * SPAN, ti.min(s * SPAN + SPAN, self.width)
            lit = self.span_lit(y, s)
            # A span that neither additive light nor a translucent sprite
            # marked, and no glow reaches, is the backdrop already, unless
            # the opaque layer covers it; so is one where only the still
            # floor lies (``still``: the backdrop holds it).
            busy = lit
            if ti.static(self.has_geometry):
                if not still:
                    busy = 1
            if ti.static(self.has_bloom):
                if self.bloom.glows_within(y, begin, end):
                    busy = 1
            if busy:
                self.lit[y, s] = ti.u8(0)
                for x in range(begin, end):
                    self._resolve_pixel(y, x, lit, bottom, top, exposure, transparent, image)

    @ti.func
    def _resolve_pixel(self, y: ti.i32, x: ti.i32, lit: ti.i32, bottom: ti.template(), top: ti.template(),
                       exposure: float, transparent: ti.i32, image: ti.template()):
        """Write pixel (y, x) unless it shows the background alone (the backdrop has it), and clear it."""
        light, through = self._layers(y, x, lit)
        glow = vec3(0.0)
        if ti.static(self.has_bloom):
            glow = self.bloom.glow(y, x)
        if transparent:
            # Over nothing: covered light is tone-mapped as the straight
            # colour it is (light / coverage) and premultiplied back;
            # uncovered light (additive glow) is its own opacity, its
            # brightest channel, so it composites as light.
            if not (light.max() == 0.0 and light.min() == 0.0 and through == 1.0 and glow.max() == 0.0
                    and glow.min() == 0.0):
                covered = 1.0 - through
                shown = aces_filmic(light * exposure + glow)
                if covered > 1.0 / 255.0:
                    shown = covered * aces_filmic((light * exposure + glow) * (1.0 / ti.max(covered, 1.0 / 255.0)))
                alpha = ti.min(ti.max(covered, shown.max()), 1.0)
                levels = vec3(0.0)
                if alpha >= 0.5 / 255.0:  # colour under an alpha that rounds to 0 stays black
                    levels = self._encode(ti.min(shown / alpha, 1.0))
                self._store(image, y, x, levels, alpha, transparent)
        elif not (light.max() == 0.0 and through == 1.0 and glow.max() == 0.0):
            # The gradient is evaluated here (bottom and top passed by reference,
            # not copied at the call) rather than once per span: fast math then
            # sums gradient and light in the order it always has, and frames
            # stay bit-identical to those the resolve made before the backdrop.
            t = 1.0 - (float(y) + 0.5) / self.height
            background = bottom + (top - bottom) * t
            self._store(image, y, x, self._display((light + background * through) * exposure + glow), 1.0,
                        transparent)
        if lit:
            held = self.accum[y, x]
            if held[0] != 0 or held[1] != 0 or held[2] != 0:
                self.accum[y, x] = ti.Vector([0, 0, 0])
        if ti.static(self.has_over):
            self.over[y, x] = ti.math.vec4(0.0, 0.0, 0.0, 1.0)

    def resolve_linear(self, bottom, top, exposure: float, transparent: bool, rgba: np.ndarray,
                       glow: np.ndarray | None = None, clock: StageClock = NO_CLOCK) -> None:
        """The frame as scene-linear light into ``rgba``, before the display transform; then clear.

        ``rgba``: (height, width, 4) float32, filled with exposed linear
        radiance premultiplied by alpha (Porter-Duff's convention, which
        compositors expect). Opaque (``transparent`` false): the background
        is in and alpha is 1. ``transparent``: the background is left out and
        alpha is the share of the pixel covered (geometry, then translucent
        sprites over it); additive light adds colour without coverage, so it
        composites as light (alpha 0 where only glow is). The bloom's glow is
        added to the colour, or with ``glow`` ((height, width, 3) float32)
        written there instead, for a compositor to grade on its own.
        :func:`engine.render.display.display_image` turns the result into
        the 8-bit frame :meth:`resolve` makes.
        """
        if self.has_bloom:
            with clock.stage("bloom"):
                self.bloom.run(exposure)
        with clock.stage("resolve"):
            split = glow is not None
            self._resolve_linear(bottom, top, exposure, int(transparent), int(split), rgba,
                                 glow if split else np.zeros((1, 1, 3), np.float32))

    @ti.kernel
    def _resolve_linear(self, bottom: vec3, top: vec3, exposure: float, transparent: ti.i32, split: ti.i32,
                        rgba: ti.types.ndarray(dtype=ti.f32, ndim=3), glow_out: ti.types.ndarray(dtype=ti.f32, ndim=3)):
        for y, x in ti.ndrange(self.height, self.width):
            light, through = self._layers(y, x, 1)
            glow = vec3(0.0)
            if ti.static(self.has_bloom):
                glow = self.bloom.glow(y, x)
            color = light * exposure
            alpha = 1.0 - through
            if not transparent:
                t = 1.0 - (float(y) + 0.5) / self.height
                color = (light + (bottom + (top - bottom) * t) * through) * exposure
                alpha = 1.0
            if split:
                for k in ti.static(range(3)):
                    glow_out[y, x, k] = ti.cast(glow[k], ti.f32)
            else:
                color += glow
            for k in ti.static(range(3)):
                rgba[y, x, k] = ti.cast(color[k], ti.f32)
            rgba[y, x, 3] = ti.cast(alpha, ti.f32)
            self.accum[y, x] = ti.Vector([0, 0, 0])
            if ti.static(self.has_over):
                self.over[y, x] = ti.math.vec4(0.0, 0.0, 0.0, 1.0)
        for y, s in self.lit:
            self.lit[y, s] = ti.u8(0)

    def to_numpy(self, transparent: bool = False) -> np.ndarray:
        """The last resolve's image: (height, width, 3) uint8 sRGB, or (height, width, 4) with straight alpha.

        The resolve wrote it into this array, which the framebuffer does not
        touch again: the next resolve starts a new one.
        """
        if self.frame is None or self.frame.shape[2] != (4 if transparent else 3):
            raise ValueError(f"no {'transparent' if transparent else 'opaque'} frame resolved yet")
        return self.frame


def span_count(width: int) -> int:
    """Spans of ``SPAN`` pixels across a row ``width`` pixels wide, the last one possibly shorter."""
    return -(-width // SPAN)
