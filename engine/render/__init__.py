"""The offscreen rasterizer: camera, looks, sprite splatting, tone mapping, image files."""

from engine.render.bloom import Bloom
from engine.render.camera import Camera, CameraPath, Orbit
from engine.render.curves import Curve, Gradient, Noise
from engine.render.looks import Dot, Hidden, Sprite
from engine.render.textures import Flipbook, Texture

__all__ = ["Bloom", "Camera", "CameraPath", "Curve", "Dot", "Flipbook", "Gradient", "Hidden", "Noise", "Orbit",
           "Sprite", "Texture"]
