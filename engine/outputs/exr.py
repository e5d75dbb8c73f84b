"""EXR sequences: scene-linear, half-float frames a compositor reads, through the ``openexr`` package.

``frame_NNNN.exr`` files in a folder, as a PNG sequence, each written whole
through a ``.tmp`` name on a background thread. What a frame holds
(:class:`engine.render.display.LinearFrame`):

- ``R``, ``G``, ``B``, ``A`` in half float: the light as the renderer
  accumulates it, exposure applied, before tone mapping, dither and sRGB,
  premultiplied by alpha. With ``--transparent`` the background is left out
  and alpha is each pixel's coverage, to be composited over a plate; without
  it the background is in and alpha is 1.
- ``Z`` (``--exr-layers Z``), float32: view depth [m] along the camera's
  axis, ``inf`` over the background (:mod:`engine.render.depth`). Float32,
  not half: a half float resolves only 6 cm at 100 m.
- ``bloom.R``, ``bloom.G``, ``bloom.B`` (``--exr-layers bloom``), half
  float: the glow, then left out of ``RGBA`` so it can be graded apart; add
  it back for the frame as rendered.

The header carries the scene's name (``ember:scene``), the frame number,
time [s] and fps, the camera (``ember:cameraPosition``, ``ember:cameraLookAt``,
``ember:cameraUp`` [m], ``ember:fovY`` [deg]) and the standard
``worldToCamera`` and ``worldToNDC`` matrices (Imath's row-vector layout, a
point times the matrix; camera space right-handed with x right, y up and the
camera looking down -z, as in Nuke, USD and OpenGL; NDC from -1 to 1 across
the image, depth mapped with near 0.05 m and far 10 km).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from engine.outputs.pipeline import require
from engine.outputs.png import frame_path
from engine.outputs.sequence import PngSequence
from engine.render.view import NEAR

#: ``--exr-compression`` choices, by the name OpenEXR's tools give them.
COMPRESSIONS = ("zip", "zips", "piz", "pxr24", "dwaa", "dwab", "rle", "none")
#: Lossless, and what compositors write by default: deflate over 16 scanlines.
DEFAULT_COMPRESSION = "zip"
#: ``--exr-layers`` choices.
LAYERS = ("Z", "bloom")
#: Far plane of the ``worldToNDC`` matrix [m] (the frame itself has no far plane).
FAR = 1.0e4


def parse_layers(text: str | None) -> tuple[tuple[str, ...], list[str]]:
    """``"Z,bloom"`` -> (("Z", "bloom"), problems)."""
    if not text:
        return (), []
    names = tuple(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    unknown = [n for n in names if n not in LAYERS]
    if unknown or not names:
        return (), [f"--exr-layers takes a comma-separated list of {', '.join(LAYERS)}; got {text!r}"]
    return names, []


def camera_matrices(camera, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(worldToCamera, worldToNDC): (4, 4) float32 in Imath's row-vector layout, for ``camera``
    (a :class:`engine.render.camera.Camera`) drawing ``width`` × ``height`` pixels."""
    basis = camera.basis(width, height)
    right, up, forward, eye = (np.asarray(basis[k], np.float64) for k in ("right", "up", "forward", "eye"))
    rotation = np.stack([right, up, -forward])  # rows: camera axes in world space
    to_camera = np.eye(4)
    to_camera[:3, :3] = rotation
    to_camera[:3, 3] = -rotation @ eye
    tan_half = math.tan(math.radians(camera.fov) / 2.0)
    aspect = width / height
    projection = np.zeros((4, 4))
    projection[0, 0] = 1.0 / (tan_half * aspect)
    projection[1, 1] = 1.0 / tan_half
    projection[2, 2] = -(FAR + NEAR) / (FAR - NEAR)
    projection[2, 3] = -2.0 * FAR * NEAR / (FAR - NEAR)
    projection[3, 2] = -1.0
    # Column-vector matrices, transposed into Imath's p · M (and made C-contiguous: the binding reads
    # the array's memory in C order, so a transposed view would be written untransposed).
    return (np.ascontiguousarray(to_camera.T, dtype=np.float32),
            np.ascontiguousarray((projection @ to_camera).T, dtype=np.float32))


def exr_header(frame, index: int, fps: float, compression: str) -> dict:
    """The header of frame ``index`` (a :class:`engine.render.display.LinearFrame`)."""
    exr = require("exr", "--format exr")
    camera = frame.camera
    to_camera, to_ndc = camera_matrices(camera, frame.width, frame.height)
    return {
        "compression": getattr(exr, f"{compression.upper()}_COMPRESSION"),
        "type": exr.scanlineimage,
        "ember:scene": frame.scene,
        "ember:frame": int(index),
        "ember:time": float(frame.time),
        "ember:fps": float(fps),
        "ember:cameraPosition": np.asarray(camera.position, np.float32),
        "ember:cameraLookAt": np.asarray(camera.look_at, np.float32),
        "ember:cameraUp": np.asarray(camera.up, np.float32),
        "ember:fovY": float(camera.fov),
        "worldToCamera": to_camera,
        "worldToNDC": to_ndc,
    }


def exr_channels(frame) -> dict:
    """The channels of ``frame``: ``RGBA`` half, ``Z`` float32 and ``bloom.R/G/B`` half where kept."""
    channels = {"RGBA": np.ascontiguousarray(frame.rgba.astype(np.float16))}
    if frame.depth is not None:
        channels["Z"] = np.ascontiguousarray(frame.depth, dtype=np.float32)
    if frame.glow is not None:
        glow = frame.glow.astype(np.float16)
        for k, name in enumerate("RGB"):
            channels[f"bloom.{name}"] = np.ascontiguousarray(glow[..., k])
    return channels


def write_exr(path: Path, frame, index: int, fps: float, compression: str = DEFAULT_COMPRESSION) -> None:
    """Write ``frame`` to ``path`` atomically."""
    exr = require("exr", "--format exr")
    temporary = path.with_name(path.name + ".tmp")
    try:
        with exr.File(exr_header(frame, index, fps, compression), exr_channels(frame)) as file:
            file.write(str(temporary))
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


class ExrSequence(PngSequence):
    """``directory/frame_NNNN.exr``: each frame a :class:`engine.render.display.LinearFrame`."""

    name = "exr"
    suffix = ".exr"

    def __init__(self, directory: Path, fps: float, compression: str = DEFAULT_COMPRESSION, depth: int = 4):
        require("exr", "--format exr")
        super().__init__(directory, depth)
        self.fps = fps
        self.compression = compression

    def _handle(self, index: int, frame) -> None:
        write_exr(frame_path(self.directory, index, self.suffix), frame, index, self.fps, self.compression)

