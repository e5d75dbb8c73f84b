"""Uniform gravity: f = m g (seed, "Uniform Gravity"), so a = g for every mass."""


from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.sim.forces.terms import AccelerationTerm

vec3 = ti.math.vec3


@checks.suggest_keywords
@dataclass(frozen=True)
class Gravity:
    """A uniform gravitational acceleration ``g`` [m/s²]."""

    acceleration: tuple[float, float, float] = (0.0, -9.81, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "acceleration", checks.vec3("gravity", self.acceleration))

    @property
    def active(self) -> bool:
        return any(self.acceleration)

    def acceleration_func(self):
        """``accelerate(x, v, m, t) -> vec3`` [m/s²]."""
        g = self.acceleration

        @ti.func
        def accelerate(x: vec3, v: vec3, m: float, t: float) -> vec3:
            return vec3(g)
        return accelerate

    def term(self) -> AccelerationTerm:
        """Gravity for the integrators: constant, so its Jacobian is zero."""
        return AccelerationTerm("gravity", self.acceleration_func())
