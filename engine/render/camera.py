"""A pinhole perspective camera."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import checks
from ..errors import EmberError


@checks.suggest_keywords
@dataclass(frozen=True)
class Camera:
    """Looks from ``position`` at ``look_at`` [m], vertical field of view ``fov`` [deg]."""

    position: tuple[float, float, float] = (0.0, 2.0, 10.0)
    look_at: tuple[float, float, float] = (0.0, 1.0, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov: float = 45.0

    def __post_init__(self):
        for name in ("position", "look_at"):
            object.__setattr__(self, name, checks.vec3(f"camera.{name}", getattr(self, name)))
        object.__setattr__(self, "up", checks.unit_vec3("camera.up", self.up))
        fov = checks.positive("camera.fov", self.fov)
        if fov >= 179.0:
            raise EmberError(f"camera.fov must be below 179 degrees, got {fov:g}")
        forward = np.subtract(self.look_at, self.position)
        if np.linalg.norm(forward) < 1e-9:
            raise EmberError("camera.look_at must differ from camera.position")
        if np.linalg.norm(np.cross(forward, self.up)) < 1e-9 * np.linalg.norm(forward):
            raise EmberError("camera.up must not be parallel to the viewing direction")

    def basis(self, width: int, height: int) -> dict[str, np.ndarray | float]:
        """The view frame for an image of ``width`` × ``height`` pixels.

        Returns ``eye``, ``right``, ``up``, ``forward`` (unit 3-vectors, world
        space) and ``focal`` (pixels per unit of tan(angle)): a point at view
        depth z and lateral offset s lands s · focal / z pixels from the centre.
        """
        eye = np.asarray(self.position, dtype=np.float64)
        forward = np.asarray(self.look_at, dtype=np.float64) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        focal = 0.5 * height / math.tan(math.radians(self.fov) / 2.0)
        return {"eye": eye, "right": right, "up": up, "forward": forward, "focal": focal}

    def project(self, points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) [x right, y down, pixel centres at +0.5] and depths (N,) [m]."""
        frame = self.basis(width, height)
        d = np.asarray(points, dtype=np.float64) - frame["eye"]
        z = d @ frame["forward"]
        x = 0.5 * width + frame["focal"] * (d @ frame["right"]) / z
        y = 0.5 * height - frame["focal"] * (d @ frame["up"]) / z
        return np.stack([x, y], axis=1), z
