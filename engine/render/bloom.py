"""Bloom: light brighter than a threshold spills into a soft glow around it.

A camera lens and the eye scatter a little of very bright light into its
surroundings; effects tools imitate it so that fire, sparks and flares read
as hot. The glow is the image's light above ``threshold`` (hue kept: the
pixel scaled by max(ℓ − threshold, 0) / ℓ, ℓ its largest channel), blurred
by two Gaussians, a tight one and one three times wider (Kawase 2003 and
Jimenez 2014, "Next generation post processing in Call of Duty", sum blurs
of several widths so the glow has a bright core and a long tail), and added
back before tone mapping with weight ``strength``.

Cost is kept small by working at reduced resolution: the tight blur at a
quarter of the image's size, the wide one at a sixteenth, each separable
(a horizontal and a vertical pass), the two summed at the tight level. One
launch a frame (Taichi runs a kernel's top-level loops in order), all
gathers: deterministic. Where the framebuffer holds nothing but additive
light, the bright pass reads only the blocks whose row spans that light
reached (:meth:`engine.render.framebuffer.Framebuffer.span_lit`).
"""


import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim import fields

vec3 = ti.math.vec3

#: Downsampling factor of the tight level (and again of the wide one); even.
STEP = 4
#: Share of the glow in the tight level; the wide level has the rest.
TIGHT_SHARE = 0.6
#: The wide Gaussian's width relative to the tight one.
WIDE_RATIO = 3.0
#: Taps of a blur reach this many standard deviations.
REACH = 3.0
#: Longest one-sided blur [taps], bounding a blur's cost.
MAX_TAPS = 48
#: Glow below this (linear) is left out: under a hundredth of the darkest 8-bit step.
GLOW_FLOOR = 1e-6


@checks.suggest_keywords
@dataclass(frozen=True)
class Bloom:
    """A glow around light brighter than ``threshold`` (linear, after exposure).

    Attributes:
        threshold: light below this does not glow (1 is white before tone mapping).
        strength: how much of the light above it is added back as glow.
        radius: standard deviation of the tight glow as a fraction of the
            image height (the wide glow is three times that).
    """

    threshold: float = 1.0
    strength: float = 0.6
    radius: float = 0.01

    def __post_init__(self):
        checks.non_negative("bloom.threshold", self.threshold)
        checks.non_negative("bloom.strength", self.strength)
        checks.positive("bloom.radius", self.radius)
        if self.radius > 0.2:
            raise EmberError(f"bloom.radius must be at most 0.2 of the image height, got {self.radius:g}")


def _weights(sigma: float) -> np.ndarray:
    """Normalised one-sided Gaussian weights w[0..taps] (w[0] the centre)."""
    taps = int(min(max(math.ceil(REACH * sigma), 1), MAX_TAPS))
    k = np.arange(taps + 1, dtype=np.float64)
    w = np.exp(-0.5 * (k / max(sigma, 1e-6)) ** 2)
    return (w / (w[0] + 2.0 * w[1:].sum())).astype(np.float32)


def _level_shapes(width: int, height: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """(rows, columns) of the tight level, 1/STEP of the image, and of the wide one, 1/STEP of that."""
    tight = (-(-height // STEP), -(-width // STEP))
    return tight, (-(-tight[0] // STEP), -(-tight[1] // STEP))


def _level_weights(bloom: Bloom, height: int) -> list[np.ndarray]:
    """The blur weights of the tight and the wide level of ``bloom`` over an image ``height`` px high."""
    sigma_tight = bloom.radius * height / STEP
    return [_weights(sigma_tight), _weights(WIDE_RATIO * sigma_tight / STEP)]


@ti.data_oriented
class BloomStage:
    """The two blurred levels of one framebuffer's bright light."""

    def __init__(self, bloom: Bloom, framebuffer):
        self.spec = bloom
        self.framebuffer = framebuffer
        self.tight_shape, self.wide_shape = _level_shapes(framebuffer.width, framebuffer.height)
        weights = _level_weights(bloom, framebuffer.height)
        self.tight_taps, self.wide_taps = len(weights[0]) - 1, len(weights[1]) - 1
        fields.allocate(self, self.layout(bloom, framebuffer.width, framebuffer.height))
        fields.fill(self.tight_weights, weights[0])
        fields.fill(self.wide_weights, weights[1])
        self.threshold, self.strength = float(bloom.threshold), float(bloom.strength)

    @staticmethod
    def layout(bloom: Bloom, width: int, height: int) -> list:
        """Every field of ``bloom`` over a ``width`` × ``height`` image, as (FieldSpec, shape) pairs."""
        tight, wide = _level_shapes(width, height)
        tight_weights, wide_weights = _level_weights(bloom, height)
        spec, rgb = fields.FieldSpec, (3,)
        return [(spec("tight", float, rgb), tight), (spec("tight_blur", float, rgb), tight),
                # Whether any of the 2 x 2 texels a fine pixel reads from glows: most of
                # a frame does not, and there the resolve skips the bilinear read.
                (spec("lit", ti.u8), tight),
                (spec("wide", float, rgb), wide), (spec("wide_blur", float, rgb), wide),
                (spec("tight_weights", float), len(tight_weights)), (spec("wide_weights", float), len(wide_weights))]

    def stage_names(self) -> list[str]:
        return [f"render: bloom above {self.threshold:g}, two blurs at 1/{STEP} and 1/{STEP * STEP} size"]

    def run(self, exposure: float) -> None:
        """Both blurred levels of the framebuffer's light this frame (the framebuffer is left as it is)."""
        self._run(exposure)

    @ti.kernel
    def _run(self, exposure: float):
        # Taichi orders the top-level loops of a kernel: each reads what the ones before completed.
        fb = self.framebuffer
        for y, x in self.tight:
            total = vec3(0.0)
            if self._reached(y, x):
                for dy, dx in ti.ndrange(STEP, STEP):
                    py, px = ti.min(y * STEP + dy, fb.height - 1), ti.min(x * STEP + dx, fb.width - 1)
                    light = fb.radiance(py, px) * exposure
                    peak = light.max()
                    if peak > self.threshold:
                        total += light * ((peak - self.threshold) / peak)
            self.tight[y, x] = total / (STEP * STEP)
        for y, x in self.wide:
            total = vec3(0.0)
            for dy, dx in ti.ndrange(STEP, STEP):
                total += self.tight[ti.min(y * STEP + dy, self.tight_shape[0] - 1),
                                    ti.min(x * STEP + dx, self.tight_shape[1] - 1)]
            self.wide[y, x] = total / (STEP * STEP)
        # Blurring only rows with light in reach would save a third of this
        # launch, but any branch around the blur lets fast math reassociate its
        # sum differently: glow a bit off, and now and then a pixel a level off.
        for y, x in self.tight:
            self.tight_blur[y, x] = self._blur(self.tight, self.tight_weights, self.tight_taps, y, x, 0, 1)
        for y, x in self.wide:
            self.wide_blur[y, x] = self._blur(self.wide, self.wide_weights, self.wide_taps, y, x, 0, 1)
        for y, x in self.tight:
            self.tight[y, x] = self._blur(self.tight_blur, self.tight_weights, self.tight_taps, y, x, 1, 0)
        for y, x in self.wide:
            self.wide[y, x] = self._blur(self.wide_blur, self.wide_weights, self.wide_taps, y, x, 1, 0)
        for y, x in self.tight:  # both levels into one, so the resolve reads a single one
            wide = self._bilinear(self.wide, y, x)
            self.tight_blur[y, x] = self.strength * (TIGHT_SHARE * self.tight[y, x] + (1.0 - TIGHT_SHARE) * wide)
        for y, x in self.lit:
            h, w = ti.static(self.tight_shape)
            peak = 0.0
            for dy, dx in ti.static(ti.ndrange(2, 2)):
                peak = ti.max(peak, self.tight_blur[ti.min(y + dy, h - 1), ti.min(x + dx, w - 1)].max())
            self.lit[y, x] = ti.u8(peak > GLOW_FLOOR)

    @ti.func
    def _reached(self, y: ti.i32, x: ti.i32) -> ti.i32:
        """Whether block (y, x) may hold light: always where the opaque layer exists."""
        fb = self.framebuffer
        reached = 1
        if ti.static(not fb.has_geometry):
            # Dark unless light reached a span holding its first or last column in one of its rows.
            first = fb.span_of(ti.min(x * STEP, fb.width - 1))
            last = fb.span_of(ti.min(x * STEP + STEP - 1, fb.width - 1))
            reached = 0
            for dy in ti.static(range(STEP)):
                row = ti.min(y * STEP + dy, fb.height - 1)
                reached |= fb.span_lit(row, first) | fb.span_lit(row, last)
        return reached

    @ti.func
    def _blur(self, source: ti.template(), weights: ti.template(), taps: ti.template(), y: ti.i32, x: ti.i32,
              dy: ti.template(), dx: ti.template()) -> vec3:
        h, w = source.shape
        total = source[y, x] * weights[0]
        for k in range(1, taps + 1):
            ya, xa = ti.min(y + k * dy, h - 1), ti.min(x + k * dx, w - 1)
            yb, xb = ti.max(y - k * dy, 0), ti.max(x - k * dx, 0)
            total += (source[ya, xa] + source[yb, xb]) * weights[k]
        return total

    @ti.func
    def _bilinear(self, level: ti.template(), y: ti.i32, x: ti.i32) -> vec3:
        """``level`` (STEP times coarser) read bilinearly at the centre of fine pixel (y, x).

        The fine centre (x + ½) lies at (x + ½ − STEP/2) / STEP coarse pixels
        from the first coarse centre: integer arithmetic (STEP is even) and
        four reads, about half the cost of the float form.
        """
        h, w = level.shape
        half = ti.static(STEP // 2)
        xs, ys = ti.max(x - half, 0), ti.max(y - half, 0)
        x0, y0 = ti.min(xs // STEP, w - 1), ti.min(ys // STEP, h - 1)
        x1, y1 = ti.min(x0 + 1, w - 1), ti.min(y0 + 1, h - 1)
        fx = (float(xs % STEP) + 0.5) / STEP
        fy = (float(ys % STEP) + 0.5) / STEP
        top = level[y0, x0] * (1.0 - fx) + level[y0, x1] * fx
        bottom = level[y1, x0] * (1.0 - fx) + level[y1, x1] * fx
        return top * (1.0 - fy) + bottom * fy

    @ti.func
    def glows_within(self, y: ti.i32, begin: ti.i32, end: ti.i32) -> ti.i32:
        """Whether :meth:`glow` may be non-zero at any of the pixels ``begin`` to ``end`` - 1 of row ``y``."""
        half = ti.static(STEP // 2)
        h, w = ti.static(self.tight_shape)
        y0 = ti.min(ti.max(y - half, 0) // STEP, h - 1)
        first = ti.min(ti.max(begin - half, 0) // STEP, w - 1)
        last = ti.min(ti.max(end - 1 - half, 0) // STEP, w - 1)
        glows = 0
        for x0 in range(first, last + 1):
            glows |= ti.i32(self.lit[y0, x0])
        return glows

    @ti.func
    def glow(self, y: ti.i32, x: ti.i32) -> vec3:
        """Glow to add at full-size pixel (y, x), already exposed (linear)."""
        half = ti.static(STEP // 2)
        h, w = ti.static(self.tight_shape)
        y0 = ti.min(ti.max(y - half, 0) // STEP, h - 1)
        x0 = ti.min(ti.max(x - half, 0) // STEP, w - 1)
        out = vec3(0.0)
        if self.lit[y0, x0]:
            out = self._bilinear(self.tight_blur, y, x)
        return out
