"""Colliders and kill volumes."""

from .bounds import KillBox
from .box import BoxCollider
from .plane import Plane
from .sphere import SphereCollider

#: Every collider type a scene may list.
COLLIDERS = (Plane, SphereCollider, BoxCollider)

__all__ = ["BoxCollider", "COLLIDERS", "KillBox", "Plane", "SphereCollider"]
