"""Aerodynamic drag on a particle (seed, "Aerodynamic Drag"), and the air it moves through.

    f_aero = ½ ρ |v|² c_d a e,   e = −v / |v|

with v the velocity relative to the air. Written as an acceleration,
dv/dt = −k |v| v with k = ½ ρ c_d a / m [1/m].

Integrated explicitly, the step v −= k |v| v dt reverses the velocity once
k |v| dt > 1 and diverges past 2 (``shared/NOTES.md``). Along a fixed
direction the equation has the closed form v(t) = v₀ / (1 + k |v₀| t), so the
engine applies drag as that exact sub-step: it only ever shrinks the relative
speed, for any |v|·dt.
"""

import math
from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim.forces.terms import DragTerm

vec3 = ti.math.vec3
mat3 = ti.math.mat3


@checks.suggest_keywords
@dataclass(frozen=True)
class Air:
    """The medium particles and cloth move through (the seed's air-velocity field).

    Attributes:
        density: ρ [kg/m³] (air at sea level: 1.2; water: 1000).
        wind: mean air velocity [m/s].
        gust: relative strength of gusts, 0 for steady wind; gusts are two
            travelling sine waves along the wind, plus a smaller lift.
        gust_period: seconds between gust peaks.
        gust_length: metres between gust fronts.
        flows: air-velocity fields added to the wind, each with
            ``field_func() -> field(x, t) -> vec3`` [m/s] (:class:`Vortex`,
            :class:`CurlNoise`): particles with :class:`Drag` and cloth
            triangles feel the local air velocity.
    """

    density: float = 1.2
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust: float = 0.0
    gust_period: float = 2.0
    gust_length: float = 6.0
    flows: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "density", checks.non_negative("air.density", self.density))
        object.__setattr__(self, "wind", checks.vec3("air.wind", self.wind))
        object.__setattr__(self, "gust", checks.non_negative("air.gust", self.gust))
        object.__setattr__(self, "gust_period", checks.positive("air.gust_period", self.gust_period))
        object.__setattr__(self, "gust_length", checks.positive("air.gust_length", self.gust_length))
        object.__setattr__(self, "flows", tuple(self.flows))
        for flow in self.flows:
            if not callable(getattr(flow, "field_func", None)):
                raise EmberError(f"air.flows must hold flow fields such as Vortex or CurlNoise, got {flow!r}")

    @property
    def steady(self) -> bool:
        """Uniform and constant: no gusts and no flow fields."""
        return self.gust == 0.0 and not self.flows

    def wind_func(self):
        """``wind_at(x, t) -> vec3`` [m/s]: the air velocity at position x [m], time t [s]."""
        wind, gust = self.wind, self.gust
        speed = math.sqrt(sum(w * w for w in wind))
        along = tuple(w / speed for w in wind) if speed > 0 else (1.0, 0.0, 0.0)
        omega, wavenumber = 2.0 * math.pi / self.gust_period, 2.0 * math.pi / self.gust_length
        flows = [f.field_func() for f in self.flows]

        @ti.func
        def wind_at(x: vec3, t: float) -> vec3:
            w = vec3(wind)
            if ti.static(gust > 0.0):
                s = x.dot(vec3(along)) * wavenumber
                pulse = 0.6 * ti.sin(omega * t - s) + 0.4 * ti.sin(2.17 * omega * t - 1.61 * s + 1.3)
                lift = ti.sin(1.37 * omega * t - 0.7 * s + x.z * wavenumber + 0.4)
                w = w * (1.0 + gust * pulse) + vec3(0.0, 0.3 * gust * speed * lift, 0.0)
            for flow in ti.static(flows):
                w += flow(x, t)
            return w
        return wind_at


@checks.suggest_keywords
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
        """``relax(x, v, m, t, dt) -> v``: the exact quadratic-drag sub-step [m/s]."""
        return drag_term(self.factor(air), air).relax

    def acceleration_func(self, air: Air):
        """``accelerate(x, v, m, t) -> vec3`` [m/s²], the explicit form."""
        return drag_term(self.factor(air), air).accelerate

    def term(self, air: Air) -> DragTerm:
        """Every form of this drag, for the integrators."""
        return drag_term(self.factor(air), air)


@ti.func
def drag_acceleration(u: vec3, k: float) -> vec3:
    """−k |u| u: quadratic drag on relative velocity u [m/s] with k = ½ ρ c_d a / m [1/m]."""
    return -k * u.norm() * u


@ti.func
def drag_relax(u: vec3, k: float, dt: float) -> vec3:
    """The exact drag sub-step of relative velocity u over dt: u / (1 + k |u| dt)."""
    return u / (1.0 + k * u.norm() * dt)


@ti.func
def drag_jacobian(u: vec3, k: float) -> mat3:
    """∂(−k |u| u)/∂u = −k (|u| I + u uᵀ / |u|) [1/s]."""
    speed = u.norm()
    j = mat3(0.0)
    if speed > 0.0:
        j = -k * (speed * ti.Matrix.identity(float, 3) + u.outer_product(u) / speed)
    return j


def drag_term(factor: float, air: Air) -> DragTerm:
    """The :class:`DragTerm` of drag ½ ρ c_d a = ``factor`` [kg/m] in ``air``."""
    wind_at = air.wind_func()

    @ti.func
    def accelerate(x: vec3, v: vec3, m: float, t: float) -> vec3:
        return drag_acceleration(v - wind_at(x, t), factor / m)

    @ti.func
    def relax(x: vec3, v: vec3, m: float, t: float, dt: float) -> vec3:
        wind = wind_at(x, t)
        return wind + drag_relax(v - wind, factor / m, dt)

    @ti.func
    def rate(x: vec3, v: vec3, m: float, t: float) -> float:
        return (factor / m) * (v - wind_at(x, t)).norm()

    @ti.func
    def jacobian_v(x: vec3, v: vec3, m: float, t: float) -> mat3:
        return drag_jacobian(v - wind_at(x, t), factor / m)

    return DragTerm("drag", accelerate, relax, rate, jacobian_v)
