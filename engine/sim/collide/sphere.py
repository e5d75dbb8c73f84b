"""A static solid sphere collider (response: :mod:`.response`)."""

from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.sim.collide.response import check_response, respond

vec3 = ti.math.vec3


@checks.suggest_keywords
@dataclass(frozen=True)
class SphereCollider:
    """A solid ball of ``radius`` [m]; ``margin`` [m] keeps cloth a thickness away."""

    center: tuple[float, float, float] = (0.0, 1.0, 0.0)
    radius: float = 1.0
    elasticity: float = 0.2
    friction: float = 0.5
    margin: float = 0.0
    name: str = "sphere"

    def __post_init__(self):
        object.__setattr__(self, "center", checks.vec3("sphere.center", self.center))
        object.__setattr__(self, "radius", checks.positive("sphere.radius", self.radius))
        check_response(self, "sphere")

    def layout(self) -> list:
        """No fields: the shape is a few constants in the kernel."""
        return []

    def collide_func(self):
        """``collide(x, v) -> (x, v, hit: i32)``."""
        center, reach, e, mu = self.center, self.radius + self.margin, self.elasticity, self.friction

        @ti.func
        def collide(x: vec3, v: vec3):
            offset = x - vec3(center)
            distance = offset.norm()
            hit = 0
            if distance < reach:
                hit = 1
                # At the exact centre any direction is outward; take +y.
                n = vec3(0.0, 1.0, 0.0)
                if distance > 1e-12:
                    n = offset / distance
                x, v = respond(x, v, n, distance - reach, e, mu)
            return x, v, hit
        return collide
