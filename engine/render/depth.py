"""The depth layer of a linear frame: view depth [m] where geometry or sorted sprites cover a pixel.

Compositors take depth as a ``Z`` channel: the distance along the camera's
viewing axis (not along the ray), in the scene's units, metres here, the
convention of Nuke, Blender and Houdini. A pixel's ``Z`` is

- the nearest of its geometry samples (the visibility buffer's depths,
  :attr:`engine.render.geometry.GeometryRenderer.sample_depth`, floor
  included), where geometry covers any of it;
- nearer than that, the opacity-weighted mean depth of its translucent
  sprites, Σ T α z / (1 − T) (:meth:`engine.render.translucent.TranslucentRenderer.take_depth`),
  where they make the pixel at least half opaque: a puff that only tints
  what lies behind does not stand in front of it in depth;
- infinity where neither covers it (the background). Additive light has no
  depth: it hides nothing.

Reading the layer costs one launch; it runs before the resolve, which clears
the layers it reads.
"""

import numpy as np
import taichi as ti

#: Opacity from which translucent sprites give a pixel their depth.
SPRITE_DEPTH_OPACITY = 0.5
#: Beyond this the geometry's samples hold nothing (their empty depth is 3e38).
FAR = 1.0e38


@ti.data_oriented
class DepthLayer:
    """Gathers the ``Z`` of every pixel of ``framebuffer``'s frame from the passes that know depth.

    Args:
        framebuffer: the frame's :class:`engine.render.framebuffer.Framebuffer`.
        geometry: the :class:`engine.render.geometry.GeometryRenderer`, built
            with ``depth_read`` so that its samples keep their depths, or None.
        translucent: the :class:`engine.render.translucent.TranslucentRenderer`,
            built with ``keeps_depth``, or None.
    """

    def __init__(self, framebuffer, geometry=None, translucent=None):
        self.framebuffer = framebuffer
        self.geometry = geometry
        self.translucent = translucent
        self.has_geometry = geometry is not None
        self.has_translucent = translucent is not None

    def gather(self) -> np.ndarray:
        """(height, width) float32 ``Z`` [m] of the frame drawn so far; ``inf`` where nothing covers."""
        out = np.empty((self.framebuffer.height, self.framebuffer.width), np.float32)
        self._gather(out)
        return out

    @ti.kernel
    def _gather(self, out: ti.types.ndarray(dtype=ti.f32, ndim=2)):
        for y, x in ti.ndrange(self.framebuffer.height, self.framebuffer.width):
            depth = ti.math.inf
            if ti.static(self.has_geometry):
                g = self.geometry
                s = ti.static(g.ss)
                for sy, sx in ti.static(ti.ndrange(s, s)):
                    sample = g.sample_depth[y * s + sy, x * s + sx]
                    if sample < FAR:
                        depth = ti.min(depth, sample)
            if ti.static(self.has_translucent):
                opacity, mean = self.translucent.take_depth(y, x)
                if opacity >= SPRITE_DEPTH_OPACITY:
                    depth = ti.min(depth, mean)
            out[y, x] = ti.cast(depth, ti.f32)
