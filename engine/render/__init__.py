"""The offscreen rasterizer: camera, looks, sprite splatting, tone mapping, image files."""

from .camera import Camera
from .looks import Dot, Hidden, Sprite

__all__ = ["Camera", "Dot", "Hidden", "Sprite"]
