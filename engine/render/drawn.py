"""What the renderer draws of every particle, read back to the host: colour, opacity and radius.

The sprite passes compute a particle's look inside their kernels
(:class:`engine.render.appearance.Appearance`); a file that stores the look
(the USD cache, :mod:`engine.outputs.usd_cache`) needs the same numbers on
the host. :class:`DrawnLooks` runs the same functions in one kernel that
writes them into NumPy arrays, so the stored look is the drawn one by
construction:

* colour: linear RGB (HDR, may exceed 1), the particle's colour times its
  colour over life, cooled from white over ``flash``, times ``intensity``
  (:meth:`Appearance.light`);
* opacity: ``(1 − a)^fade · opacity_over_life(a)``, which multiplies the
  light of an additive kind and the coverage of an ``over`` kind;
* radius [m]: ``size · (1 − shrink · a) · size_over_life(a)``
  (:meth:`Appearance.radius`).

Mesh particles get their colour (the particle's, or white under a pattern),
opacity 1 and their size; hidden kinds get black, opacity 0 and their size
where the pool keeps one.
"""

import numpy as np
import taichi as ti

from engine.render.appearance import Appearance
from engine.render.looks import Mesh
from engine.sim.kinds import dispatch
from engine.sim.pool import SlotState

vec3 = ti.math.vec3
#: The colours handed to NumPy stay float32 whatever the precision (engine.sim.precision).
RGB32 = ti.types.vector(3, ti.f32)


@ti.data_oriented
class DrawnLooks:
    """One kernel over the pool's slots that writes each living particle's drawn look into host arrays."""

    def __init__(self, appearance: Appearance):
        self.appearance = appearance
        self.pool = appearance.pool
        self.cases = [(k, look) for k, look in enumerate(appearance.looks)]

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(capacity, 3) float32 linear RGB, (capacity,) float32 opacity, (capacity,) float32 radius [m].

        Slots that hold no living particle read 0.
        """
        capacity = self.pool.capacity
        color = np.zeros((capacity, 3), np.float32)
        opacity = np.zeros(capacity, np.float32)
        radius = np.zeros(capacity, np.float32)
        self._fill(color, opacity, radius)
        return color, opacity, radius

    @ti.func
    def _size(self, i: ti.i32, kind: ti.template()) -> float:
        size = 0.0
        if ti.static(kind.has_constant_size):
            size = kind.size
        elif ti.static(self.pool.has_size):
            size = self.pool.size[i]
        return size

    @ti.func
    def _look(self, kind: ti.template(), i: ti.i32, color: ti.template(), opacity: ti.template(),
              radius: ti.template()):
        if ti.static(kind.visible):
            a = self.appearance.life_fraction(i)
            light, alpha = self.appearance.light(i, kind, a)
            color[i] = ti.cast(light, ti.f32)
            opacity[i] = ti.cast(alpha, ti.f32)
            if ti.static(kind.is_dot):
                radius[i] = ti.cast(self._size(i, kind), ti.f32)  # a dot has no drawn size; its own, for the record
            else:
                radius[i] = ti.cast(self.appearance.radius(i, kind, a), ti.f32)
        elif ti.static(isinstance(kind.look, Mesh)):
            paint = vec3(1.0)
            if ti.static(kind.look.uses_particle_color):
                if ti.static(kind.has_constant_color):
                    paint = vec3(kind.color)
                elif ti.static(self.pool.has_color):
                    paint = self.pool.color[i]
            color[i] = ti.cast(paint, ti.f32)
            opacity[i] = 1.0
            radius[i] = ti.cast(self._size(i, kind), ti.f32)
        else:
            radius[i] = ti.cast(self._size(i, kind), ti.f32)

    @ti.kernel
    def _fill(self, color: ti.types.ndarray(dtype=RGB32, ndim=1), opacity: ti.types.ndarray(ndim=1),
              radius: ti.types.ndarray(ndim=1)):
        for i in range(self.pool.capacity):
            if self.pool.state[i] == SlotState.ALIVE:
                dispatch(self.pool.kind_of(i), self.cases, self._look, (i, color, opacity, radius))


__all__ = ["DrawnLooks"]
