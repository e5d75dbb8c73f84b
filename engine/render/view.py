"""The view a frame is drawn from, and the one projection every render pass uses.

A pinhole camera at ``eye`` looks along ``forward``, with ``right`` and
``up`` completing an orthonormal basis (world space). A world point p at
offset d = p − eye lies at view depth z = d · forward and lands at

    x = w/2 + s f (d · right) / z,    y = h/2 − s f (d · up) / z

on a grid of w × h cells (x right, y down, cell centres at +0.5), with f
the focal scale [px per unit of tan(angle) off the axis] and s the grid's
cells per image pixel along a side (1 for the image, 2 for a 2 × 2
supersampled depth buffer): the formula of
:meth:`engine.render.camera.Camera.project` in NumPy. Sprites, translucent
sprites and geometry all project through :func:`project_at`, so what each
draws lines up to the bit.

The camera changes from frame to frame and is the kernels' one view
argument, a Taichi argument pack (:data:`View`): its members are read as
scalar arguments are, where a struct argument is first copied into global
temporaries by a serial task (a launch more per kernel). The grid a pass
draws (:class:`Raster`) and the near plane are the same for every frame
and stay compile-time constants of the pass's kernels: as kernel arguments
they let fast-math vectorise and reassociate the projection differently,
which moved the depth of 7,435 ball samples of the cloth preset at
640 × 360 by up to a few hundred ulps.
"""

from dataclasses import dataclass

import taichi as ti

vec2 = ti.math.vec2
vec3 = ti.math.vec3

#: Nearest depth drawn [m]; particles and geometry closer to the eye are skipped.
NEAR = 0.05

#: The camera of one frame, every render kernel's one view argument: ``eye``
#: [m], ``right``, ``up``, ``forward`` (unit, world space) and ``focal`` [px of
#: the image per unit of tan(angle)].
#: Its members are float32 in either precision: the type is made once, at import, and an argument
#: pack declared with ``float`` kept the float32 layout while kernels built for float64 read it as
#: float64, so every float64 frame drew nothing (tests/test_precision.py). A camera needs no more.
_view_vec3 = ti.types.vector(3, ti.f32)
View = ti.types.argpack(eye=_view_vec3, right=_view_vec3, up=_view_vec3, forward=_view_vec3, focal=ti.f32)


def make_view(basis: dict, into=None) -> View:
    """The :data:`View` of a camera ``basis`` (:meth:`engine.render.camera.Camera.basis`).

    With ``into`` (a View) that View is refilled and returned: about 0.3 ms,
    against about 2 ms to make a new argument pack.
    """
    if into is None:
        return View(eye=vec3(*basis["eye"]), right=vec3(*basis["right"]), up=vec3(*basis["up"]),
                    forward=vec3(*basis["forward"]), focal=basis["focal"])
    for name in ("eye", "right", "up", "forward"):
        into[name] = tuple(basis[name])
    into["focal"] = basis["focal"]
    return into


@dataclass(frozen=True)
class Raster:
    """The grid a pass draws into: ``width`` × ``height`` cells, ``scale`` cells per image pixel along a side."""

    width: int
    height: int
    scale: int = 1


# Each function reads the members it needs into locals before any arithmetic,
# as the passes' by-value arguments once did: fast-math reassociates and
# vectorises the projection by where those reads sit, and reading members
# inside the expressions instead moved some ball samples' depth by ulps.


@ti.func
def _scaled(focal: float, raster: ti.template()) -> float:
    """``focal`` [px of the image] in cells of ``raster``."""
    out = focal
    if ti.static(raster.scale != 1):
        out = focal * raster.scale
    return out


@ti.func
def view_depth(view: ti.template(), world: vec3) -> float:
    """View depth [m] of a world point (negative behind the eye)."""
    eye, forward = view.eye, view.forward
    return (world - eye).dot(forward)


@ti.func
def project_at(view: ti.template(), raster: ti.template(), world: vec3, z: float) -> vec2:
    """Grid coordinates [cells] of a world point taken to lie at view depth ``z`` [m].

    ``z`` is the point's own depth, or that depth held off the eye (at least
    :data:`NEAR`) where a pass must not divide by a tiny one.
    """
    eye, right, up, focal = view.eye, view.right, view.up, view.focal
    d = world - eye
    return vec2(0.5 * raster.width + _scaled(focal, raster) * d.dot(right) / z,
                0.5 * raster.height - _scaled(focal, raster) * d.dot(up) / z)


@ti.func
def project(view: ti.template(), raster: ti.template(), world: vec3):
    """Grid coordinates (vec2, cells) and view depth [m] of a world point."""
    z = view_depth(view, world)
    return project_at(view, raster, world, z), z


@ti.func
def sample_ray(view: ti.template(), raster: ti.template(), y: ti.i32, x: ti.i32) -> vec3:
    """The ray from the eye through the centre of cell (y, x), scaled to unit depth along ``forward``."""
    right, up, forward, focal = view.right, view.up, view.forward, view.focal
    return (forward + right * ((x + 0.5 - 0.5 * raster.width) / _scaled(focal, raster))
            - up * ((y + 0.5 - 0.5 * raster.height) / _scaled(focal, raster)))
