"""Ember: a particle-effects engine on Taichi.

Effects are declared as a :class:`Scene` (plain data), built once into
Taichi fields and kernels with :func:`build`, and stepped frame by frame.
Call :func:`init` before :func:`build`; importing this package starts nothing
(and prints nothing: :mod:`engine.quiet_taichi`).
"""

from engine import quiet_taichi  # noqa: F401 - first, so that Taichi is imported without its banner
from engine.app.frames import frames
from engine.app.runtime import init
from engine.build.system import System
from engine.build.world import World, build
from engine.errors import EmberError
from engine.render import (
                           Bloom,
                           Camera,
                           CameraPath,
                           Curve,
                           Dot,
                           Flipbook,
                           Gradient,
                           Hidden,
                           Noise,
                           Orbit,
                           Sprite,
                           Texture,
)
from engine.render.looks import Checker, Floor, Light, Mesh, Ribbon, Solid, Streak, Stripes, Surface, Tube
from engine.render.particle_light import ParticleLight
from engine.render.picture import Picture
from engine.render.props import Ball, Box, Heightfield, MeshProp
from engine.scene.spec import Burst, Emitter, ParticleKind, Scene, Spawn, Trail
from engine.sim.collide import BoxCollider, Contact, HeightfieldCollider, KillBox, MeshCollider, Plane, SphereCollider
from engine.sim.distributions import AlongNormal, Choice, Constant, Directional, Gaussian, InCone, OnSphere, Uniform
from engine.sim.emit import Disk, MeshSurface, Point, Points, Segment, Sphere
from engine.sim.emit.obj import load_obj
from engine.sim.emit.orbit import OrbitingDisk
from engine.sim.forces import Air, Attractor, CurlNoise, Drag, Gravitation, Gravity, Repeller, Vortex
from engine.sim.springs import (
                           Keyframes,
                           Oscillation,
                           Pin,
                           SelfCollision,
                           SpringLayer,
                           SpringNetwork,
                           cloth_grid,
                           grid_index,
                           rope,
                           soft_lattice,
)

__all__ = [
    "Air", "AlongNormal", "Attractor", "Ball", "Bloom", "Box", "BoxCollider", "Burst", "Camera", "CameraPath",
    "Checker", "Choice", "Constant", "Contact", "CurlNoise", "Curve", "Directional", "Disk", "Dot", "Drag",
    "EmberError", "Emitter", "Flipbook", "Floor", "Gaussian", "Gradient", "Gravitation", "Gravity", "Heightfield",
    "HeightfieldCollider", "Hidden", "InCone", "Keyframes", "KillBox", "Light", "Mesh", "MeshCollider", "MeshProp",
    "MeshSurface", "Noise", "OnSphere", "Orbit", "OrbitingDisk", "Oscillation", "ParticleKind", "ParticleLight",
    "Picture", "Pin", "Plane", "Point", "Points", "Repeller", "Ribbon", "Scene", "Segment", "SelfCollision", "Solid",
    "Spawn", "Sphere", "SphereCollider", "SpringLayer", "SpringNetwork", "Sprite", "Streak", "Stripes", "Surface",
    "System", "Texture", "Trail", "Tube", "Uniform", "Vortex", "World", "build", "cloth_grid", "frames", "grid_index",
    "init", "load_obj", "rope", "soft_lattice",
]
