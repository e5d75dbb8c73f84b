"""A vortex about an axis: the Lamb–Oseen profile, with optional inflow and updraft.

The tangential value at distance r from the axis is the Lamb–Oseen vortex
(Lamb, "Hydrodynamics", 1932, §334a; Oseen 1912), written with its peak
value V at radius R:

    u_θ(r) = V (1 + 1/(2α)) (R / r) (1 − exp(−α r² / R²)),   α = 1.25643

(α solves 1 + 2α = exp(α), which puts the maximum at r = R). Inside R it
turns like a solid body, outside it falls off as 1/r, like a free vortex.
For a tornado the field may also pull toward the axis (``inflow``: the same
profile, pointing inward) and lift along it (``updraft``: V_z exp(−r²/R²)),
and its core may widen with height h above ``center`` along the axis
(``flare``: R(h) = R + flare · max(h, 0)), so the funnel opens upward. A
tornado draws its air in near the ground (the surface inflow layer, the
"corner flow" of Davies-Jones, Trapp and Bluestein, "Tornadoes and tornadic
storms", 2001): ``inflow_depth`` D > 0 weights the inflow by exp(−max(h, 0)/D).

The field is a velocity [m/s] when given to :class:`engine.Air` as a flow
(particles with drag and cloth feel it as air), and an acceleration [m/s²]
when listed in ``Scene.forces``. Its position Jacobian is taken as zero
(fields are explicit in every integrator).
"""

import math
from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim.forces.terms import AccelerationTerm, flow_term

vec3 = ti.math.vec3

#: Lamb–Oseen constant: the root of 1 + 2α = e^α, for which u_θ peaks at r = R.
LAMB_OSEEN_ALPHA = 1.25643


def lamb_oseen(r: float, peak: float, radius: float) -> float:
    """u_θ(r) in Python (for tests and documentation), same units as ``peak``."""
    if r == 0.0:
        return 0.0
    a = LAMB_OSEEN_ALPHA
    return peak * (1.0 + 1.0 / (2.0 * a)) * (radius / r) * (1.0 - math.exp(-a * r * r / (radius * radius)))


@checks.suggest_keywords
@dataclass(frozen=True)
class Vortex:
    """Swirl about the line through ``center`` along ``axis`` (right-handed for ``strength`` > 0).

    Attributes:
        center: a point on the axis [m].
        axis: the axis direction (normalised).
        strength: peak tangential value V, reached at r = ``radius`` [m/s as air, m/s² as a force].
        radius: R [m], the core radius where the swirl peaks.
        inflow: peak value toward the axis, same profile (a tornado's inflow).
        updraft: value along the axis on it, falling off as exp(−r²/R²).
        flare: growth of the core radius per metre of height above ``center`` (0: a cylinder).
        inflow_depth: e-folding height of the inflow above ``center`` [m] (0: the same at every height).
        name: shown in the stage list.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    strength: float = 1.0
    radius: float = 1.0
    inflow: float = 0.0
    updraft: float = 0.0
    flare: float = 0.0
    inflow_depth: float = 0.0
    name: str = "vortex"

    def __post_init__(self):
        object.__setattr__(self, "center", checks.vec3("vortex.center", self.center))
        axis = checks.vec3("vortex.axis", self.axis)
        length = math.sqrt(sum(a * a for a in axis))
        if length == 0.0:
            raise EmberError("vortex.axis must not be zero")
        object.__setattr__(self, "axis", tuple(a / length for a in axis))
        checks.finite("vortex.strength", self.strength)
        checks.positive("vortex.radius", self.radius)
        checks.finite("vortex.inflow", self.inflow)
        checks.finite("vortex.updraft", self.updraft)
        checks.non_negative("vortex.flare", self.flare)
        checks.non_negative("vortex.inflow_depth", self.inflow_depth)

    def field_func(self):
        """``field(x, t) -> vec3``: the vortex's value at position x [m], time t [s]."""
        centre, axis, radius, flare = self.center, self.axis, self.radius, self.flare
        a = LAMB_OSEEN_ALPHA
        swirl = self.strength * (1.0 + 1.0 / (2.0 * a))
        inflow = self.inflow * (1.0 + 1.0 / (2.0 * a))
        updraft = self.updraft
        has_inflow, has_updraft, has_flare = self.inflow != 0.0, self.updraft != 0.0, self.flare != 0.0
        has_depth = self.inflow_depth > 0.0
        inv_depth = 1.0 / self.inflow_depth if has_depth else 0.0

        @ti.func
        def field(x: vec3, t: float) -> vec3:
            n = vec3(axis)
            d = x - vec3(centre)
            height = d.dot(n)
            radial = d - height * n  # from the axis to x
            r2 = radial.dot(radial)
            core = radius
            if ti.static(has_flare):
                core = radius + flare * ti.max(height, 0.0)
            inv_r2 = 1.0 / (core * core)
            u = vec3(0.0)
            if r2 > 0.0:
                # R (1 − e^{−α r²/R²}) / r²: u_θ / (V r), times n × radial (length r).
                shape = core * (1.0 - ti.exp(-a * r2 * inv_r2)) / r2
                u = swirl * shape * n.cross(radial)
                if ti.static(has_inflow):
                    weight = 1.0
                    if ti.static(has_depth):
                        weight = ti.exp(-ti.max(height, 0.0) * inv_depth)
                    u -= (inflow * weight) * shape * radial
            if ti.static(has_updraft):
                u += updraft * ti.exp(-r2 * inv_r2) * n
            return u
        return field

    def term(self) -> AccelerationTerm:
        """The vortex as a force field: acceleration = the field's value [m/s²]."""
        return flow_term(self.name, self.field_func())
