"""Colliders and kill volumes."""

from engine.sim.collide.bounds import KillBox
from engine.sim.collide.box import BoxCollider
from engine.sim.collide.heightfield import HeightfieldCollider
from engine.sim.collide.mesh import MeshCollider
from engine.sim.collide.plane import Plane
from engine.sim.collide.response import Contact
from engine.sim.collide.sphere import SphereCollider

#: Every collider type a scene may list.
COLLIDERS = (Plane, SphereCollider, BoxCollider, MeshCollider, HeightfieldCollider)

__all__ = ["BoxCollider", "COLLIDERS", "Contact", "HeightfieldCollider", "KillBox", "MeshCollider", "Plane",
           "SphereCollider"]
