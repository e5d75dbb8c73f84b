"""The display transform on the host: scene-linear light to the 8-bit frame the resolve makes.

:meth:`engine.render.framebuffer.Framebuffer.resolve` tone-maps in a kernel,
through tables; :meth:`~engine.render.framebuffer.Framebuffer.resolve_linear`
stops before that, for EXR frames a compositor grades. This module is the
same transform written out in NumPy from the closed forms (Narkowicz's ACES
fit, IEC 61966-2-1 sRGB) with the same per-pixel dither, so an EXR frame run
through it gives the PNG frame of the same render within one 8-bit step
(the tables are within 0.02 of a level of the closed forms, half-float
rounding moves a level by under 0.06, and the dither turns either into at
most one step).
"""

from dataclasses import dataclass

import numpy as np

from engine.render.framebuffer import aces_filmic_numpy, srgb_encode


def mix32_numpy(x: np.ndarray) -> np.ndarray:
    """:func:`engine.sim.rng.mix32` (lowbias32) over a uint32 array."""
    x = np.asarray(x, dtype=np.uint32).copy()
    with np.errstate(over="ignore"):
        x ^= x >> np.uint32(16)
        x *= np.uint32(0x7FEB352D)
        x ^= x >> np.uint32(15)
        x *= np.uint32(0x846CA68B)
        x ^= x >> np.uint32(16)
    return x


def dither(height: int, width: int) -> np.ndarray:
    """(height, width, 1) float64 offsets in [-0.5, 0.5) LSB: the resolve's hash of each pixel's index."""
    index = np.arange(height * width, dtype=np.uint32).reshape(height, width, 1)
    return (mix32_numpy(index) >> np.uint32(8)).astype(np.float64) / 16777216.0 - 0.5


def _quantise(levels: np.ndarray) -> np.ndarray:
    """Levels [0, 255] to uint8 through the dither, as the resolve stores them."""
    height, width = levels.shape[:2]
    return np.clip(levels + 0.5 + dither(height, width), 0.0, 255.0).astype(np.uint8)


def display_image(rgba: np.ndarray, transparent: bool, glow: np.ndarray | None = None) -> np.ndarray:
    """The 8-bit frame of scene-linear ``rgba``.

    Args:
        rgba: (H, W, 4) premultiplied linear light and alpha, as
            ``resolve_linear`` writes it (any float dtype: half floats read
            back from an EXR file too).
        transparent: whether the background was left out; then the result is
            (H, W, 4) straight-alpha RGBA, else (H, W, 3) RGB.
        glow: (H, W, 3) bloom kept as its own layer, added back here.

    Returns:
        uint8 sRGB, (H, W, 3) or (H, W, 4).
    """
    rgba = np.asarray(rgba, dtype=np.float64)
    color = rgba[..., :3] + (0.0 if glow is None else np.asarray(glow, dtype=np.float64))
    if not transparent:
        return _quantise(255.0 * srgb_encode(aces_filmic_numpy(np.maximum(color, 0.0))))
    covered = rgba[..., 3:4]
    floor = 1.0 / 255.0
    # As the transparent resolve: covered light is tone-mapped as its straight
    # colour and premultiplied back; light without coverage is its own opacity.
    shown = np.where(covered > floor, covered * aces_filmic_numpy(color / np.maximum(covered, floor)),
                     aces_filmic_numpy(color))
    alpha = np.minimum(np.maximum(covered, shown.max(axis=2, keepdims=True)), 1.0)
    visible = alpha >= 0.5 / 255.0
    straight = np.where(visible, np.minimum(shown / np.where(visible, alpha, 1.0), 1.0), 0.0)
    out = np.empty(rgba.shape[:2] + (4,), np.uint8)
    out[..., :3] = _quantise(255.0 * srgb_encode(straight))
    out[..., 3:] = np.clip(alpha * 255.0 + 0.5, 0.0, 255.0).astype(np.uint8)
    empty = (color == 0.0).all(axis=2) & (covered[..., 0] == 0.0)
    out[empty] = 0
    return out


@dataclass
class LinearFrame:
    """One frame in scene-linear light, as :meth:`engine.build.world.World.render_linear` makes it.

    Attributes:
        rgba: (H, W, 4) float32, exposed linear light premultiplied by alpha.
        transparent: whether the background was left out (else alpha is 1).
        glow: (H, W, 3) float32, the bloom kept apart (else None: it is in ``rgba``).
        depth: (H, W) float32 view depth [m], ``inf`` where nothing covers (None: not kept).
        time: the simulation time shown [s].
        camera: the :class:`engine.render.camera.Camera` it was drawn from.
        scene: the scene's name.
        width, height: [px].
    """

    rgba: np.ndarray
    transparent: bool
    glow: np.ndarray | None
    depth: np.ndarray | None
    time: float
    camera: object
    scene: str
    width: int
    height: int

    def display(self) -> np.ndarray:
        """The 8-bit frame (:func:`display_image`)."""
        return display_image(self.rgba, self.transparent, self.glow)
