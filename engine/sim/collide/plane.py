"""A static plane collider with elasticity and friction (response: :mod:`.response`)."""

from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.sim.collide.response import check_response, respond

vec3 = ti.math.vec3


@checks.suggest_keywords
@dataclass(frozen=True)
class Plane:
    """An infinite plane through ``point`` with unit ``normal`` pointing to the free side.

    Attributes:
        elasticity: e in [0, 1]; 0 stops the normal motion, 1 bounces fully.
        friction: Coulomb coefficient μ in [0, 1].
        name: shown by ``ember show``.
    """

    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 1.0, 0.0)
    elasticity: float = 0.5
    friction: float = 0.2
    name: str = "plane"

    def __post_init__(self):
        object.__setattr__(self, "point", checks.vec3("plane.point", self.point))
        object.__setattr__(self, "normal", checks.unit_vec3("plane.normal", self.normal))
        check_response(self, "plane", margin=False)  # a plane has no margin

    def layout(self) -> list:
        """No fields: the shape is a few constants in the kernel."""
        return []

    def collide_func(self):
        """``collide(x, v) -> (x, v, hit: i32)`` with x [m], v [m/s]."""
        point, normal, e, mu = self.point, self.normal, self.elasticity, self.friction

        @ti.func
        def collide(x: vec3, v: vec3):
            n = vec3(normal)
            depth = (x - vec3(point)).dot(n)
            hit = 0
            if depth < 0.0:
                hit = 1
                x, v = respond(x, v, n, depth, e, mu)
            return x, v, hit
        return collide
