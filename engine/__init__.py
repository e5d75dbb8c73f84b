"""Ember: a particle-effects engine on Taichi.

Effects are declared as a :class:`Scene` (plain data), built once into
Taichi fields and kernels with :func:`build`, and stepped frame by frame.
Call :func:`init` before :func:`build`; importing this package starts nothing.
"""

from .build import World, build
from .collide import KillBox, Plane
from .distributions import AlongNormal, Choice, Constant, Directional, Gaussian, InCone, OnSphere, Uniform
from .emit import Disk, MeshSurface, Point, Points, Segment, Sphere
from .errors import EmberError
from .forces import Air, Drag, Gravity
from .render import Camera, Dot, Hidden, Sprite
from .runtime import init
from .spec import Burst, Emitter, ParticleKind, Scene, Spawn, Trail

__all__ = [
    "Air", "AlongNormal", "Burst", "Camera", "Choice", "Constant", "Directional", "Disk", "Dot", "Drag",
    "EmberError", "Emitter", "Gaussian", "Gravity", "Hidden", "InCone", "KillBox", "MeshSurface",
    "OnSphere", "ParticleKind", "Plane", "Point", "Points", "Scene", "Segment", "Spawn", "Sphere",
    "Sprite", "Trail", "Uniform", "World", "build", "init",
]
