"""The contact response shared by every collider (seed, "Collisions & Impulse").

A particle found ``depth`` < 0 inside a static collider with outward unit
normal ``n``: if it moves into the surface (v_close = v · n < 0) the normal
impulse j = −(1 + e) m v_close n turns the normal velocity into −e v_close.
Friction is Coulomb-limited: the tangential impulse opposes the slide and is
at most μ |j|, so a fast slide slows by μ (1 + e) |v_close| and a slow one
stops. The position is mirrored back out scaled by e: a full mirror at e = 1
(the seed's ``r.y = y0 − r.y``), a projection onto the surface at e = 0, so
the correction never adds energy.

:class:`Contact` holds the three numbers a drawn prop collides with
(elasticity, friction and margin), where a collider spec has them as fields.
"""

from dataclasses import dataclass

import taichi as ti

from engine import checks
from engine.errors import EmberError

vec3 = ti.math.vec3


@ti.func
def respond(x: vec3, v: vec3, n: vec3, depth: float, e: float, mu: float):
    """Resolve a contact of penetration ``depth`` [m] (negative inside) along ``n``.

    Returns ``(x, v)`` after the push-out and the impulse.
    """
    x -= (1.0 + e) * depth * n
    v_close = v.dot(n)
    if v_close < 0.0:
        v_normal = v_close * n
        v_tangent = v - v_normal
        slide = v_tangent.norm()
        keep = 0.0
        if slide > 0.0:
            keep = ti.max(0.0, 1.0 - mu * (1.0 + e) * (-v_close) / slide)
        v = v_tangent * keep - e * v_normal
    return x, v


def check_response(spec, owner: str, margin: bool = True) -> None:
    """Check and normalise ``spec``'s ``elasticity`` and ``friction`` (each in [0, 1]) and, with ``margin``,
    its ``margin`` (>= 0), naming them ``owner.field``: what every collider and a :class:`Contact` share."""
    object.__setattr__(spec, "elasticity", checks.unit_interval(f"{owner}.elasticity", spec.elasticity))
    object.__setattr__(spec, "friction", checks.unit_interval(f"{owner}.friction", spec.friction))
    if margin:
        object.__setattr__(spec, "margin", checks.non_negative(f"{owner}.margin", spec.margin))


@checks.suggest_keywords
@dataclass(frozen=True)
class Contact:
    """How a drawn prop collides: the parameters of :func:`respond`.

    Attributes:
        elasticity: e in [0, 1]; 0 stops the normal motion, 1 bounces fully.
        friction: Coulomb coefficient μ in [0, 1].
        margin: [m] the surface is padded by (cloth keeps a thickness away).
    """

    elasticity: float = 0.2
    friction: float = 0.5
    margin: float = 0.0

    def __post_init__(self):
        check_response(self, "collide")


def contact(name: str, value) -> "Contact | None":
    """A prop's ``collide`` value as a :class:`Contact`: ``True`` is the default one, ``False`` or ``None`` none."""
    if value is None or value is False:
        return None
    if value is True:
        return Contact()
    if not isinstance(value, Contact):
        raise EmberError(f"{name} must be True, False or a Contact(elasticity, friction, margin), got {value!r}")
    return value
