"""A static plane collider with elasticity and friction (seed, "Collisions & Impulse").

For a particle below the plane moving into it (v_close = v · n < 0) the
normal impulse is j = −(1 + e) m v_close n, so the normal velocity becomes
−e v_close. Friction is Coulomb-limited: the tangential impulse opposes the
sliding velocity and is at most μ |j|, so a fast slide slows by
μ (1 + e) |v_close| and a slow one stops. The position is mirrored back
above the plane scaled by e: a full mirror at e = 1 (the seed's
``r.y = y0 − r.y``), a projection onto the plane at e = 0, so the correction
never adds energy.
"""


from dataclasses import dataclass

import taichi as ti

from .. import checks

vec3 = ti.math.vec3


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
        object.__setattr__(self, "elasticity", checks.unit_interval("plane.elasticity", self.elasticity))
        object.__setattr__(self, "friction", checks.unit_interval("plane.friction", self.friction))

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
                x -= (1.0 + e) * depth * n
                v_close = v.dot(n)
                if v_close < 0.0:
                    v_normal = v_close * n
                    v_tangent = v - v_normal
                    slide = v_tangent.norm()
                    # Coulomb: tangential impulse at most mu * |j| = mu (1 + e) m |v_close|.
                    keep = 0.0
                    if slide > 0.0:
                        keep = ti.max(0.0, 1.0 - mu * (1.0 + e) * (-v_close) / slide)
                    v = v_tangent * keep - e * v_normal
            return x, v, hit
        return collide
