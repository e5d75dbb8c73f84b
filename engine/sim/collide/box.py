"""A static solid axis-aligned box collider (response: :mod:`.response`).

Inside the box, the particle is pushed out through the nearest face, whose
outward normal is the contact normal.
"""

from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim.collide.response import check_response, respond

vec3 = ti.math.vec3


@checks.suggest_keywords
@dataclass(frozen=True)
class BoxCollider:
    """A solid box from ``low`` to ``high`` [m]; ``margin`` [m] pads every face."""

    low: tuple[float, float, float] = (-0.5, 0.0, -0.5)
    high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    elasticity: float = 0.2
    friction: float = 0.5
    margin: float = 0.0
    name: str = "box"

    def __post_init__(self):
        low, high = checks.vec3("box.low", self.low), checks.vec3("box.high", self.high)
        if any(a >= b for a, b in zip(low, high)):
            raise EmberError(f"box.low must be below box.high in every axis, got {low} and {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        check_response(self, "box")

    def layout(self) -> list:
        """No fields: the shape is a few constants in the kernel."""
        return []

    def collide_func(self):
        """``collide(x, v) -> (x, v, hit: i32)``."""
        pad = self.margin
        low = tuple(a - pad for a in self.low)
        high = tuple(b + pad for b in self.high)
        e, mu = self.elasticity, self.friction

        @ti.func
        def collide(x: vec3, v: vec3):
            below = x - vec3(low)  # distances to the low faces (positive inside)
            above = vec3(high) - x  # distances to the high faces
            hit = 0
            if below.min() > 0.0 and above.min() > 0.0:
                hit = 1
                depth = below[0]
                n = vec3(-1.0, 0.0, 0.0)
                for axis in ti.static(range(3)):
                    if below[axis] < depth:
                        depth = below[axis]
                        n = vec3(0.0)
                        n[axis] = -1.0
                    if above[axis] < depth:
                        depth = above[axis]
                        n = vec3(0.0)
                        n[axis] = 1.0
                x, v = respond(x, v, n, -depth, e, mu)
            return x, v, hit
        return collide
