"""How a particle kind is drawn: the look, kept apart from its physics.

A look reads a particle's position, colour, size and normalised age; it never
changes them. Brightness over life follows ``(1 − age/lifespan) ** fade``;
``flash`` is the leading fraction of life during which the colour cools from
white-hot to the particle's own colour (sparks, embers).
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import checks
from ..errors import EmberError


def _check_common(look) -> None:
    checks.non_negative(f"{type(look).__name__}.intensity", look.intensity)
    checks.non_negative(f"{type(look).__name__}.fade", look.fade)
    checks.unit_interval(f"{type(look).__name__}.flash", look.flash)


@dataclass(frozen=True)
class Sprite:
    """A camera-facing soft round sprite of the particle's size (radius, m).

    Attributes:
        intensity: multiplies the particle colour (HDR: > 1 glows).
        fade: exponent of the fade-out over life; 0 keeps full brightness.
        flash: fraction of life spent cooling from white to the colour.
        shrink: fraction of the radius lost by the end of life.
    """

    intensity: float = 1.0
    fade: float = 1.0
    flash: float = 0.0
    shrink: float = 0.0

    def __post_init__(self):
        _check_common(self)
        checks.unit_interval("Sprite.shrink", self.shrink)

    name = "sprite"


@dataclass(frozen=True)
class Dot:
    """A point: one pixel's worth of light, split bilinearly over four pixels."""

    intensity: float = 1.0
    fade: float = 1.0
    flash: float = 0.0

    def __post_init__(self):
        _check_common(self)

    name = "point"


@dataclass(frozen=True)
class Hidden:
    """Not drawn (carriers such as an invisible rocket body)."""

    name = "hidden"


LOOKS = (Sprite, Dot, Hidden)


def check_look(name: str, look) -> None:
    if not isinstance(look, LOOKS):
        raise EmberError(f"{name} must be one of {', '.join(c.__name__ for c in LOOKS)}, got {look!r}")
