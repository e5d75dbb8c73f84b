"""Forces on particles, one module each."""

from .attractor import Attractor, Repeller
from .curl_noise import CurlNoise
from .drag import Air, Drag
from .gravitation import Gravitation
from .gravity import Gravity
from .vortex import Vortex

#: Position-dependent force fields a scene may list in ``Scene.forces``.
FORCE_FIELDS = (Attractor, Vortex, CurlNoise)

__all__ = ["Air", "Attractor", "CurlNoise", "Drag", "FORCE_FIELDS", "Gravitation", "Gravity", "Repeller", "Vortex"]
