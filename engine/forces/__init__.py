"""Forces on particles, one module each."""

from .attractor import Attractor
from .drag import Air, Drag
from .gravity import Gravity

#: Position-dependent force fields a scene may list in ``Scene.forces``.
FORCE_FIELDS = (Attractor,)

__all__ = ["Air", "Attractor", "Drag", "FORCE_FIELDS", "Gravity"]
