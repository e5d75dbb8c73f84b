"""The offscreen rasterizer: camera, looks, sprite splatting, tone mapping, image files."""

from .bloom import Bloom
from .camera import Camera, CameraPath, Orbit
from .curves import Curve, Gradient
from .looks import Dot, Hidden, Sprite
from .textures import Flipbook, Texture

__all__ = ["Bloom", "Camera", "CameraPath", "Curve", "Dot", "Flipbook", "Gradient", "Hidden", "Orbit", "Sprite",
           "Texture"]
