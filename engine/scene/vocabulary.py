"""The spec classes a written value may call (``--set 'kinds.spark.lifespan=Uniform(1, 3)'``).

They are the frozen dataclasses of the public API; ``tests/test_params.py``
checks that this tuple and the dataclasses in ``engine.__all__`` stay the
same set, so a class made public is also writable in values.
"""

from engine.render.bloom import Bloom
from engine.render.camera import Camera, CameraPath, Orbit
from engine.render.curves import Curve, Gradient, Noise
from engine.render.looks import (
    Checker,
    Dot,
    Floor,
    Hidden,
    Light,
    Mesh,
    Ribbon,
    Solid,
    Sprite,
    Streak,
    Stripes,
    Surface,
    Tube,
)
from engine.render.particle_light import ParticleLight
from engine.render.picture import Picture
from engine.render.props import Ball, Box, Heightfield, MeshProp
from engine.render.textures import Flipbook, Texture
from engine.scene.spec import Burst, Emitter, ParticleKind, Scene, Spawn, Trail
from engine.sim.collide import BoxCollider, Contact, HeightfieldCollider, KillBox, MeshCollider, Plane, SphereCollider
from engine.sim.distributions import AlongNormal, Choice, Constant, Directional, Gaussian, InCone, OnSphere, Uniform
from engine.sim.emit.orbit import OrbitingDisk
from engine.sim.emit.shapes import Disk, MeshSurface, Point, Points, Segment, Sphere
from engine.sim.forces import Air, Attractor, CurlNoise, Drag, Gravitation, Gravity, Repeller, Vortex
from engine.sim.springs.network import Keyframes, Oscillation, Pin, SpringLayer, SpringNetwork
from engine.sim.springs.self_collision import SelfCollision

SPEC_CLASSES = (
    Air, AlongNormal, Attractor, Ball, Bloom, Box, BoxCollider, Burst, Camera, CameraPath, Checker, Choice, Constant,
    Contact, CurlNoise, Curve, Directional, Disk, Dot, Drag, Emitter, Flipbook, Floor, Gaussian, Gradient, Gravitation,
    Gravity, Heightfield, HeightfieldCollider, Hidden, InCone, Keyframes, KillBox, Light, Mesh, MeshCollider, MeshProp,
    MeshSurface, Noise, OnSphere, Orbit, OrbitingDisk, Oscillation, ParticleKind, ParticleLight, Picture, Pin, Plane,
    Point, Points, Repeller, Ribbon, Scene, Segment, SelfCollision, Solid, Spawn, Sphere, SphereCollider, SpringLayer,
    SpringNetwork, Sprite, Streak, Stripes, Surface, Texture, Trail, Tube, Uniform, Vortex,
)

#: Class name -> class, for the value reader.
CONSTRUCTORS = {cls.__name__: cls for cls in SPEC_CLASSES}
