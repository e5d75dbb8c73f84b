"""Sprite images: procedural shapes, a user's RGBA PNG, and flipbook atlases.

Every image becomes one or more square layers of :data:`TEXTURE_SIZE` texels,
RGBA float32 with colour premultiplied by alpha (Porter and Duff 1984,
"Compositing digital images"), so that bilinear filtering never bleeds the
colour of transparent texels into an edge. The renderer samples a layer
bilinearly over the sprite's square, rotated by the particle's angle.

Procedural shapes are white, their shape in alpha, so the particle's colour
tints them: ``"star"`` (a bright core with four long and four short rays),
``"flare"`` (core, halo, a faint ring and a horizontal anamorphic streak),
``"smoke"`` (a puff of fractal value noise under a soft round falloff).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass

import numpy as np
from PIL import Image, UnidentifiedImageError

from engine import checks
from engine.errors import EmberError
from engine.render.atlas_layout import ALPHA_MODES, read_atlas_json

#: Texels along each side of a layer: a sprite up to 64 px in radius is
#: never magnified beyond a texel per pixel (larger ones, bilinearly).
TEXTURE_SIZE = 128

PROCEDURAL_SHAPES = ("soft", "star", "flare", "smoke")


def open_rgba(owner: str, path: str) -> np.ndarray:
    """(h, w, 4) float32 straight RGBA in [0, 1]; sRGB colour decoded to linear."""
    if not os.path.isfile(path):
        raise EmberError(f"{owner}: no image file {path!r}")
    try:
        with Image.open(path) as image:
            rgba = np.asarray(image.convert("RGBA"), dtype=np.float32) / 255.0
    except (UnidentifiedImageError, OSError) as error:
        raise EmberError(f"{owner}: cannot read {path!r} as an image ({error})") from None
    rgb = rgba[..., :3]
    # IEC 61966-2-1 decoding: images are stored in sRGB, light adds in linear.
    rgba[..., :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return rgba


def _to_layer(rgba: np.ndarray) -> np.ndarray:
    """Resample straight RGBA (h, w, 4) to a premultiplied (S, S, 4) layer."""
    premultiplied = rgba.copy()
    premultiplied[..., :3] *= premultiplied[..., 3:4]
    channels = [np.asarray(Image.fromarray(premultiplied[..., c], mode="F")
                           .resize((TEXTURE_SIZE, TEXTURE_SIZE), Image.Resampling.BICUBIC))
                for c in range(4)]
    return np.clip(np.stack(channels, axis=-1), 0.0, None).astype(np.float32)


@checks.suggest_keywords
@dataclass(frozen=True)
class Texture:
    """A sprite image from a PNG (or any image Pillow reads) at ``path``.

    Straight alpha as PNGs store it; RGB images are opaque squares. Colours
    are decoded from sRGB to linear light and tinted by the particle colour.
    """

    path: str

    def __post_init__(self):
        object.__setattr__(self, "path", os.fspath(self.path))
        image = open_rgba("Texture", self.path)
        if min(image.shape[:2]) < 2:
            raise EmberError(f"Texture {self.path!r} is smaller than 2 x 2 pixels")

    @property
    def frame_count(self) -> int:
        return 1

    def layers(self) -> np.ndarray:
        """(1, S, S, 4) float32 premultiplied RGBA."""
        return _to_layer(open_rgba("Texture", self.path))[None]


@checks.suggest_keywords
@dataclass(frozen=True)
class Flipbook:
    """An animated sprite: an atlas of ``columns`` × ``rows`` frames read left to right, top to bottom.

    :meth:`from_atlas` reads one that ``ember render --format atlas`` baked,
    with its grid, frame count, frame rate, gutter and alpha mode from the
    JSON beside it.

    Attributes:
        path: the atlas image.
        frames: how many cells hold frames (default all).
        fps: frames per second of age, looping; ``None`` plays the frames
            once over the particle's life.
        blend: cross-fade between neighbouring frames (smoother motion).
        padding: clear gutter on each side of every cell [px], left out of
            the frame: only the cell's inside is read.
        alpha: ``"straight"`` (as PNGs store it) or ``"premultiplied"``
            (colour premultiplied in linear light, then sRGB-encoded, as
            :mod:`engine.render.atlas_layout` describes).
    """

    path: str
    columns: int
    rows: int
    frames: int | None = None
    fps: float | None = None
    blend: bool = True
    padding: int = 0
    alpha: str = "straight"

    def __post_init__(self):
        object.__setattr__(self, "path", os.fspath(self.path))
        checks.count("Flipbook.columns", self.columns, minimum=1)
        checks.count("Flipbook.rows", self.rows, minimum=1)
        if self.frames is not None:
            checks.count("Flipbook.frames", self.frames, minimum=1, maximum=self.columns * self.rows)
        if self.fps is not None:
            checks.positive("Flipbook.fps", self.fps)
        checks.boolean("Flipbook.blend", self.blend)
        checks.count("Flipbook.padding", self.padding, minimum=0)
        if self.alpha not in ALPHA_MODES:
            raise EmberError(f"Flipbook.alpha must be one of {', '.join(map(repr, ALPHA_MODES))}, got {self.alpha!r}")
        image = open_rgba("Flipbook", self.path)
        inner = 2 + 2 * self.padding  # a frame of at least 2 x 2 pixels inside each cell's gutter
        if image.shape[0] < inner * self.rows or image.shape[1] < inner * self.columns:
            gutter = f" with a {self.padding} px gutter" if self.padding else ""
            raise EmberError(f"Flipbook {self.path!r} ({image.shape[1]} x {image.shape[0]} px) is too small "
                             f"for {self.columns} x {self.rows} frames{gutter}")

    @classmethod
    def from_atlas(cls, path, over_life: bool = False, blend: bool = True) -> "Flipbook":
        """The flipbook ``ember render --format atlas`` baked, from the JSON at ``path`` beside its PNG.

        The grid, frame count, gutter and alpha mode are the JSON's. The
        frames play at the rate they were baked at (the JSON's ``fps``),
        looping: a sprite of age t shows cell floor(t fps), the bake about
        t after it began. With ``over_life`` they play once over the
        particle's life instead.
        """
        layout, image = read_atlas_json(os.fspath(path))
        return cls(str(image), columns=layout.columns, rows=layout.rows, frames=layout.frames,
                   fps=None if over_life else layout.fps, blend=blend, padding=layout.padding, alpha=layout.alpha)

    @property
    def frame_count(self) -> int:
        return self.frames or self.columns * self.rows

    def layers(self) -> np.ndarray:
        """(frames, S, S, 4) float32 premultiplied RGBA, in playing order."""
        image = open_rgba("Flipbook", self.path)
        if self.alpha == "premultiplied":
            image = _unpremultiplied(image)
        cell_h, cell_w = image.shape[0] // self.rows, image.shape[1] // self.columns
        p = self.padding
        cells = []
        for k in range(self.frame_count):
            r, c = divmod(k, self.columns)
            cells.append(_to_layer(image[r * cell_h + p:(r + 1) * cell_h - p, c * cell_w + p:(c + 1) * cell_w - p]))
        return np.stack(cells)


def _unpremultiplied(rgba: np.ndarray) -> np.ndarray:
    """Straight linear RGBA (h, w, 4) float32 of premultiplied linear RGBA; black where alpha is 0."""
    straight = rgba.copy()
    alpha = rgba[..., 3:4]
    straight[..., :3] = np.where(alpha > 0.0, rgba[..., :3] / np.maximum(alpha, 1e-12), 0.0)
    return straight


def _grid() -> tuple[np.ndarray, np.ndarray]:
    """Texel centres over [-1, 1]²: (S, S) u to the right, v up."""
    c = (np.arange(TEXTURE_SIZE) + 0.5) / TEXTURE_SIZE * 2.0 - 1.0
    u, v = np.meshgrid(c, -c)
    return u, v


def _value_noise(u: np.ndarray, v: np.ndarray, frequency: float, seed: int) -> np.ndarray:
    """Smoothly interpolated lattice noise in [0, 1] (Perlin 1985's value-noise variant)."""
    rng = np.random.default_rng(seed)
    n = int(frequency) + 2
    lattice = rng.random((n + 1, n + 1))
    x, y = (u + 1.0) * 0.5 * frequency, (v + 1.0) * 0.5 * frequency
    i, j = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - i, y - j
    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    a, b = lattice[j, i], lattice[j, i + 1]
    c, d = lattice[j + 1, i], lattice[j + 1, i + 1]
    return (a * (1 - sx) + b * sx) * (1 - sy) + (c * (1 - sx) + d * sx) * sy


def procedural_alpha(shape: str) -> np.ndarray:
    """(S, S) float32 coverage of a procedural shape, peak 1, zero at the square's inscribed circle."""
    u, v = _grid()
    d2 = u * u + v * v
    window = np.clip(1.0 - d2, 0.0, 1.0) ** 2  # the soft kernel: zero at radius 1
    if shape == "soft":
        alpha = window
    elif shape == "star":
        core = np.exp(-d2 / 0.01)
        long_rays = np.exp(-(v / 0.025) ** 2) * (1 - np.abs(u)) ** 3 + np.exp(-(u / 0.025) ** 2) * (1 - np.abs(v)) ** 3
        p, q = (u + v) / np.sqrt(2), (u - v) / np.sqrt(2)
        short_rays = (np.exp(-(q / 0.02) ** 2) * np.clip(1 - np.abs(p) / 0.55, 0, 1) ** 3
                      + np.exp(-(p / 0.02) ** 2) * np.clip(1 - np.abs(q) / 0.55, 0, 1) ** 3)
        alpha = np.clip(core + 0.9 * long_rays + 0.45 * short_rays + 0.15 * window ** 2, 0, 1) * np.sqrt(window)
    elif shape == "flare":
        d = np.sqrt(d2)
        core = np.exp(-d2 / 0.006)
        halo = 0.35 * np.clip(1 - d, 0, 1) ** 4
        ring = 0.12 * np.exp(-((d - 0.72) / 0.035) ** 2)
        streak = 0.7 * np.exp(-(v / 0.018) ** 2) * (1 - np.abs(u)) ** 2
        alpha = np.clip(core + halo + ring + streak, 0, 1) * np.clip(1 - d2, 0, 1) ** 0.5
    elif shape == "smoke":
        fbm = sum(0.5 ** o * _value_noise(u, v, 3 * 2 ** o, 11 + o) for o in range(5)) / (2 - 0.5 ** 4)
        # Dense, soft middle; the noise thins the puff unevenly and erodes its edge into wisps.
        contrast = np.clip((fbm - 0.3) / 0.4, 0.0, 1.0)
        alpha = np.clip(window * (0.25 + 1.0 * contrast) - 0.1 * (1.0 - window), 0.0, 1.0)
    else:
        raise EmberError(f"sprite shape must be one of {', '.join(PROCEDURAL_SHAPES)}, a Texture or a Flipbook, "
                         f"got {shape!r}")
    return alpha.astype(np.float32)


@functools.cache
def support_radius(shape: str) -> float:
    """Distance from the centre, in sprite radii, beyond which a procedural shape is exactly zero.

    A bilinear sample (:meth:`engine.render.appearance.Appearance.coverage`)
    reads the four texels around it, each within a texel's diagonal
    (2√2 / S radii), so past the farthest texel holding alpha by that much
    every sample is 0 and a pass may leave those pixels out unchanged.
    ``"soft"`` is drawn analytically, (1 − d²)², which vanishes at 1.
    """
    if shape == "soft":
        return 1.0
    u, v = _grid()
    alpha = procedural_alpha(shape)
    farthest = float(np.sqrt(u * u + v * v)[alpha > 0.0].max())
    return min(farthest + 2.0 * math.sqrt(2.0) / TEXTURE_SIZE, 1.0)


def procedural_layers(shape: str) -> np.ndarray:
    """(1, S, S, 4) premultiplied white layer of a procedural shape."""
    alpha = procedural_alpha(shape)
    return np.repeat(alpha[None, :, :, None], 4, axis=-1)


def check_shape(owner: str, shape) -> None:
    if isinstance(shape, (Texture, Flipbook)):
        return
    if shape not in PROCEDURAL_SHAPES:
        raise EmberError(f"{owner} must be one of {', '.join(map(repr, PROCEDURAL_SHAPES))}, a Texture or a "
                         f"Flipbook, got {shape!r}")


def shape_layers(shape) -> np.ndarray:
    """(frames, S, S, 4) float32 layers of any sprite shape."""
    if isinstance(shape, (Texture, Flipbook)):
        return shape.layers()
    return procedural_layers(shape)
