"""Forces on particles, one module each."""

from .drag import Air, Drag
from .gravity import Gravity

__all__ = ["Air", "Drag", "Gravity"]
