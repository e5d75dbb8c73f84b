"""Sprite splatting: 1e4 … 1e6 soft sprites of about 2 px radius into a 1280 × 720 framebuffer.

The sprites hang still in a ball in front of the camera (no gravity, no
drag), so only the renderer's accumulation is timed: the draw kernel
(``SpriteRenderer.draw``) against the same footprints and fixed-point light
in NumPy with ``np.add.at``. The resolve (tone curve, sRGB, dither, clear)
and the copy of the 8-bit image to the host are timed apart.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

import engine
from engine import Burst, Camera, Emitter, ParticleKind, Scene, Sphere, Sprite

from . import splatting_numpy
from .measure import Agreement, Effort, median_seconds, side_by_side
from .splatting_taichi import SplattingTaichi

DISTANCE = 6.0  # m from the camera to the ball's centre
RADIUS_PX = 2.0  # sprite radius at the centre's depth
COLOR, INTENSITY = (1.0, 0.55, 0.25), 0.02
#: Relative L1 difference of the accumulated light. Fast math changes the
#: perspective divide by an ulp (NOTES.md: 1 point in 1e5 one pixel over,
#: where its weight is near zero) and each contribution may round to the
#: other fixed-point unit (1 in ~300 units here) on a few in 1e4 pixels.
TOLERANCE = 1e-4


def camera() -> Camera:
    return Camera(position=(0.0, 0.0, DISTANCE), look_at=(0.0, 0.0, 0.0), fov=50.0)


def sprite_size(width: int, height: int) -> float:
    """World radius [m] that projects to ``RADIUS_PX`` at the ball's centre."""
    return RADIUS_PX * DISTANCE / camera().basis(width, height)["focal"]


def scene(count: int, width: int, height: int) -> Scene:
    size = sprite_size(width, height)
    kind = ParticleKind("sprite", mass=1.0, color=COLOR, size=size, look=Sprite(intensity=INTENSITY, fade=0.0))
    source = Emitter("sprite", shape=Sphere((0.0, 0.0, 0.0), 2.0, surface=False), bursts=(Burst(0.0, count),),
                     name="ball")
    return Scene(name=f"splat_{count}", description="splatting benchmark", kinds=(kind,), emitters=(source,),
                 capacity=count, gravity=(0.0, 0.0, 0.0), fps=30.0, substeps=1, duration=1.0, camera=camera())


def view(world):
    """The camera basis (for the NumPy reference) and the View the renderer draws from."""
    camera = world.scene.camera
    return camera.basis(world.width, world.height), camera.view(world.width, world.height)


def reference(world, basis) -> np.ndarray:
    x = world.pool.position.to_numpy()
    cx, cy, _z, radius = splatting_numpy.project(x, basis, world.width, world.height,
                                                 sprite_size(world.width, world.height))
    light = np.asarray(COLOR, np.float32) * np.float32(INTENSITY)
    return splatting_numpy.splat(cx, cy, radius, light, world.width, world.height)


def peer_view(basis) -> list:
    """The plain Taichi splat's view arguments: eye, right, up, forward (vec3) and the focal scale [px]."""
    return [ti.math.vec3(*basis[k]) for k in ("eye", "right", "up", "forward")] + [float(basis["focal"])]


def counterpart(world) -> SplattingTaichi:
    """The plain Taichi splat of the world's sprites, with the look compiled in."""
    light = np.asarray(COLOR, np.float32) * np.float32(INTENSITY)
    return SplattingTaichi(world.pool.position.to_numpy(), sprite_size(world.width, world.height), light,
                           world.width, world.height)


def relative_l1(accum: np.ndarray, reference: np.ndarray) -> float:
    return float(np.abs(accum - reference).sum() / max(np.abs(reference).sum(), 1))


def check(world, taichi_peer: SplattingTaichi) -> dict:
    """The engine's accumulated light against NumPy's and the plain Taichi splat's:
    ``{"numpy": Agreement, "taichi": Agreement}``."""
    basis, engine_view = view(world)
    fb = world.framebuffer
    fb.clear()
    world.sprites.draw(engine_view)
    engine_accum = fb.accum.to_numpy().astype(np.int64)
    fb.clear()
    taichi_peer.clear()
    taichi_peer.draw(*peer_view(basis))
    why = "fast-math perspective divide (an ulp) and fixed-point rounding of single contributions"
    return {"numpy": Agreement("NumPy: accumulated fixed-point light, relative L1 over the image",
                               relative_l1(engine_accum, reference(world, basis)), TOLERANCE, why),
            "taichi": Agreement("plain Taichi: accumulated fixed-point light, relative L1 over the image",
                                relative_l1(engine_accum, taichi_peer.accumulated()), TOLERANCE, why)}


def run(count: int, effort: Effort, width: int, height: int) -> dict:
    world = engine.build(scene(count, width, height), width, height)
    world.step()  # the burst
    taichi_peer = counterpart(world)
    agreements = check(world, taichi_peer)
    basis, engine_view = view(world)
    peer_args = peer_view(basis)
    fb = world.framebuffer
    taichi_peer.clear()
    # The engine's draw kernel beside the counterparts, in turn.
    times = side_by_side({"engine": (lambda: world.sprites.draw(engine_view), True),
                          "numpy": (lambda: reference(world, basis), False),
                          "taichi": (lambda: taichi_peer.draw(*peer_args), True)},
                         Effort(1, max(3, effort.repeats // 2), effort.budget_s))
    taichi_peer.close()
    draw_s = times["engine"]
    fb.clear()
    bottom = ti.math.vec3(*world.scene.background)
    resolve_s = median_seconds(lambda: fb.resolve(bottom, bottom, world.scene.exposure), effort)
    copy_s = median_seconds(fb.to_numpy, effort)
    render_s = median_seconds(world.render, Effort(1, max(3, effort.repeats // 2)))
    return {
        "n": count,
        "simulate_ms": 0.0,
        "splat_ms": 1e3 * draw_s,
        "resolve_ms": 1e3 * resolve_s,
        "image_copy_ms": 1e3 * copy_s,
        "render_ms": 1e3 * render_s,
        "numpy_ms": 1e3 * times["numpy"],
        "taichi_ms": 1e3 * times["taichi"],
        "speedup_vs_numpy": times["numpy"] / draw_s,
        "speedup_vs_taichi": times["taichi"] / draw_s,
        "sprites_per_s": count / draw_s,
        "particle_steps_per_s": 0.0,
        "bytes_per_particle": world.pool.bytes_per_particle,
        "agreement": agreements["numpy"].as_dict(),
        "taichi_agreement": agreements["taichi"].as_dict(),
        "live": world.pool.alive_count(),
    }
