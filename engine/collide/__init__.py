"""Colliders and kill volumes."""

from .bounds import KillBox
from .plane import Plane

__all__ = ["KillBox", "Plane"]
