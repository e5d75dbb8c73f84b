"""A point attractor: Newtonian gravitation toward a fixed mass (seed, "Gravity").

    f = G M m / d² e  toward the centre, i.e.  a = −G M r / (|r|² + ε²)^{3/2}

with r = x − centre and Plummer softening ε [m] so that a particle passing
through the centre sees a finite force. With ``strength`` negative it repels.
Its position Jacobian, for implicit integrators, is
∂a/∂x = −G M (I / s³ − 3 r rᵀ / s⁵) with s² = |r|² + ε².
"""

from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.sim.forces.terms import AccelerationTerm

vec3 = ti.math.vec3
mat3 = ti.math.mat3


@checks.suggest_keywords
@dataclass(frozen=True)
class Attractor:
    """Pulls every particle toward ``center`` [m] with G·M = ``strength`` [m³/s²]."""

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    strength: float = 1.0
    softening: float = 0.0
    name: str = "attractor"

    def __post_init__(self):
        object.__setattr__(self, "center", checks.vec3("attractor.center", self.center))
        checks.finite("attractor.strength", self.strength)
        checks.non_negative("attractor.softening", self.softening)

    def term(self) -> AccelerationTerm:
        centre, gm, eps2 = self.center, self.strength, self.softening ** 2

        @ti.func
        def accelerate(x: vec3, v: vec3, m: float, t: float) -> vec3:
            r = x - vec3(centre)
            s2 = r.dot(r) + eps2
            a = vec3(0.0)
            if s2 > 0.0:
                a = -gm * r / (s2 * ti.sqrt(s2))
            return a

        @ti.func
        def jacobian_x(x: vec3, v: vec3, m: float, t: float) -> mat3:
            r = x - vec3(centre)
            s2 = r.dot(r) + eps2
            j = mat3(0.0)
            if s2 > 0.0:
                s3 = s2 * ti.sqrt(s2)
                j = -gm * (ti.Matrix.identity(float, 3) / s3 - 3.0 * r.outer_product(r) / (s3 * s2))
            return j

        return AccelerationTerm(self.name, accelerate, jacobian_x)


@checks.suggest_keywords
@dataclass(frozen=True)
class Repeller(Attractor):
    """Pushes every particle away from ``center`` [m]: an :class:`Attractor` with the sign
    turned, so ``strength`` = G·M [m³/s²] is positive here too.

    ``Repeller(center, strength=s)`` is ``Attractor(center, strength=-s)``; give it a
    ``softening`` [m] so particles that start at the centre get a finite push.
    """

    name: str = "repeller"

    def term(self) -> AccelerationTerm:
        mirrored = Attractor(self.center, -self.strength, self.softening, self.name)
        return mirrored.term()
