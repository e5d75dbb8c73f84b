"""Aerodynamic drag on a particle (seed, "Aerodynamic Drag").

    f_aero = ½ ρ |v|² c_d a e,   e = −v / |v|

with v the velocity relative to the air (the wind). Written as an
acceleration, dv/dt = −k |v| v with k = ½ ρ c_d a / m [1/m].

Integrated explicitly, the step v −= k |v| v dt reverses the velocity once
k |v| dt > 1 and diverges past 2 (``shared/NOTES.md``). Along a fixed
direction the equation has the closed form v(t) = v₀ / (1 + k |v₀| t), so the
engine applies drag as that exact sub-step: it only ever shrinks the relative
speed, for any |v|·dt.
"""


from dataclasses import dataclass

import taichi as ti

from .. import checks

vec3 = ti.math.vec3


@dataclass(frozen=True)
class Air:
    """The medium particles move through.

    Attributes:
        density: ρ [kg/m³] (air at sea level: 1.2; water: 1000).
        wind: the air's velocity [m/s]; drag acts on the velocity relative to it.
    """

    density: float = 1.2
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "density", checks.non_negative("air.density", self.density))
        object.__setattr__(self, "wind", checks.vec3("air.wind", self.wind))


@dataclass(frozen=True)
class Drag:
    """A particle's drag: coefficient ``c_d`` and cross-section ``area`` [m²].

    A sphere has c_d ≈ 0.47; a spark of 2 mm radius has area π (0.002)².
    """

    coefficient: float = 0.47
    area: float = 1e-4

    def __post_init__(self):
        object.__setattr__(self, "coefficient", checks.non_negative("drag.coefficient", self.coefficient))
        object.__setattr__(self, "area", checks.non_negative("drag.area", self.area))

    def factor(self, air: Air) -> float:
        """½ ρ c_d a [kg/m]: force = factor · |v|² against the motion."""
        return 0.5 * air.density * self.coefficient * self.area

    def exact_update_func(self, air: Air):
        """``relax(v, m, dt) -> v``: the exact quadratic-drag sub-step [m/s]."""
        factor, wind = self.factor(air), air.wind

        @ti.func
        def relax(v: vec3, m: ti.f32, dt: ti.f32) -> vec3:
            relative = v - vec3(wind)
            speed = relative.norm()
            # v_rel / (1 + k |v_rel| dt): exact along the direction, never reverses.
            return vec3(wind) + relative / (1.0 + (factor / m) * speed * dt)
        return relax

    def acceleration_func(self, air: Air):
        """``accelerate(x, v, m, t) -> vec3`` [m/s²], the explicit form."""
        factor, wind = self.factor(air), air.wind

        @ti.func
        def accelerate(x: vec3, v: vec3, m: ti.f32, t: ti.f32) -> vec3:
            relative = v - vec3(wind)
            return -(factor / m) * relative.norm() * relative
        return accelerate
