"""Ballistic particles: gravity, quadratic drag and a ground plane, N = 1e4 … 1e6.

One kind, no lifespan, one burst at t = 0: the pool holds position,
velocity and mass only (33 bytes a slot with the slot state and free
stack). One substep a frame, so a frame is one particle-step and the
solver's fused kernel reads and writes each particle once: 29 bytes read
(state, position, velocity, mass) and 25 written (position, velocity,
state), 54 bytes a particle-step, the figure set against the measured copy
bandwidth.
"""

from __future__ import annotations

import numpy as np

import engine
from engine import Burst, Directional, Dot, Drag, Emitter, OnSphere, ParticleKind, Plane, Scene, Sphere, Uniform
from engine.sim.pool import SlotState

from . import ballistic_numpy
from .ballistic_numpy import BallisticNumpy
from .ballistic_taichi import BallisticTaichi
from .measure import Agreement, Effort, median_seconds, side_by_side

#: Bytes the fused update moves per particle-step (see the module docstring).
BYTES_PER_STEP = (1 + 12 + 12 + 4) + (12 + 12 + 1)
FPS = 60.0
MASS, DRAG = 0.01, Drag(coefficient=0.47, area=1e-4)
GROUND = Plane(elasticity=0.5, friction=0.3, name="ground")
#: A particle this close to the plane after the drift [m] may take the other
#: contact branch in either implementation (the sign of a float32 near zero).
CONTACT_AMBIGUITY = 1e-4
#: Relative tolerance on position and velocity after one step: about twenty
#: float32 operations of 6e-8 relative rounding each, fast-math reciprocals
#: (1-2 ulp) and fused multiply-adds on the engine's side give a few 1e-7;
#: 1e-5 leaves a factor of ten.
TOLERANCE = 1e-5


def scene(count: int) -> Scene:
    """``count`` balls in a sphere straddling the ground, flying out at up to 6 m/s."""
    ball = ParticleKind("ball", mass=MASS, drag=DRAG, size=0.01, color=(1.0, 0.6, 0.3), look=Dot(intensity=0.2))
    source = Emitter("ball", shape=Sphere((0.0, 0.3, 0.0), 1.0, surface=False),
                     velocity=Directional(OnSphere(), Uniform(0.0, 6.0)), bursts=(Burst(0.0, count),),
                     name="burst")
    return Scene(name=f"ballistic_{count}", description="ballistic benchmark", kinds=(ball,), emitters=(source,),
                 capacity=count, colliders=(GROUND,), fps=FPS, substeps=1, duration=1.0,
                 camera=engine.Camera(position=(0.0, 1.0, 6.0), look_at=(0.0, 0.5, 0.0)))


def constants(world) -> ballistic_numpy.BallisticConstants:
    s = world.scene
    f32 = lambda a: np.asarray(a, np.float32)  # noqa: E731
    return ballistic_numpy.BallisticConstants(
        gravity=f32(s.gravity.acceleration), wind=f32(s.air.wind), drag_factor=DRAG.factor(s.air), dt=s.dt,
        plane_point=f32(GROUND.point), plane_normal=f32(GROUND.normal), elasticity=GROUND.elasticity,
        friction=GROUND.friction)


def state(world):
    p = world.pool
    return p.position.to_numpy(), p.velocity.to_numpy(), p.mass.to_numpy()


def agreement(c, x0, v0, x1, v1, xr, vr, contacts: int, counterpart: str) -> Agreement:
    """How closely a counterpart's step (xr, vr) reproduced the engine's (x1, v1) from (x0, v0)."""
    clear = np.abs((xr - c.plane_point) @ c.plane_normal) > CONTACT_AMBIGUITY
    clear &= np.abs(((x0 + v0 * np.float32(c.dt)) - c.plane_point) @ c.plane_normal) > CONTACT_AMBIGUITY
    ex = np.abs(x1 - xr).max(axis=1) / (1.0 + np.abs(xr).max(axis=1))
    ev = np.abs(v1 - vr).max(axis=1) / (1.0 + np.abs(vr).max(axis=1))
    error = float(max(ex[clear].max(initial=0.0), ev[clear].max(initial=0.0)))
    return Agreement(f"{counterpart}: position and velocity, relative to (1 m + |x|) and (1 m/s + |v|), after one "
                     f"step ({contacts} met the plane; {int((~clear).sum())} within {CONTACT_AMBIGUITY:g} m "
                     "of the plane left out)", error, TOLERANCE,
                     "about twenty float32 operations (6e-8 each), fast-math reciprocals and FMA: a few 1e-7")


def check(world) -> tuple[dict, BallisticNumpy, BallisticTaichi]:
    """One engine step against one step of each counterpart, all from the same state read
    from the engine: ``({"numpy": Agreement, "taichi": Agreement}, numpy_peer, taichi_peer)``,
    the peers left holding the state they computed, which is the engine's."""
    x0, v0, m = state(world)
    assert (world.pool.state.to_numpy() == SlotState.ALIVE).all()
    c = constants(world)
    numpy_peer = BallisticNumpy(x0, v0, m, c)
    taichi_peer = BallisticTaichi(x0, v0, m, c, world.scene.substeps)
    world.step()
    x1, v1, _ = state(world)
    contacts = numpy_peer.step()
    taichi_peer.advance()
    agreements = {
        "numpy": agreement(c, x0, v0, x1, v1, numpy_peer.positions(), numpy_peer.velocities(), contacts, "NumPy"),
        "taichi": agreement(c, x0, v0, x1, v1, taichi_peer.positions(), taichi_peer.velocities(), contacts,
                            "plain Taichi"),
    }
    return agreements, numpy_peer, taichi_peer


def run(count: int, effort: Effort, width: int, height: int) -> dict:
    """Every figure of one N; the world is built, checked, then timed beside its counterparts."""
    world = engine.build(scene(count), width, height)
    world.step()  # frame 0: the burst spawns every particle, and they take their first step
    world.step()
    agreements, numpy_peer, taichi_peer = check(world)
    start = world.time

    def engine_update():
        world.particles.move(start)

    update_s = median_seconds(engine_update, effort)
    # The engine's whole frame (lifecycle and motion) beside the counterparts, in turn.
    times = side_by_side({"engine": (world.step, True), "numpy": (numpy_peer.step, False),
                          "taichi": (taichi_peer.advance, True)}, effort)
    taichi_peer.close()
    step_s = times["engine"]
    render_s = median_seconds(world.render, Effort(1, max(3, effort.repeats // 2)))
    return {
        "n": count,
        "simulate_ms": 1e3 * step_s,
        "update_ms": 1e3 * update_s,
        "render_ms": 1e3 * render_s,
        "numpy_ms": 1e3 * times["numpy"],
        "taichi_ms": 1e3 * times["taichi"],
        "speedup_vs_numpy": times["numpy"] / step_s,
        "speedup_vs_taichi": times["taichi"] / step_s,
        "particle_steps_per_s": count * world.scene.substeps / step_s,
        "bytes_per_particle": world.pool.bytes_per_particle,
        "bytes_moved_per_particle_step": BYTES_PER_STEP,
        "agreement": agreements["numpy"].as_dict(),
        "taichi_agreement": agreements["taichi"].as_dict(),
        "live": world.pool.alive_count(),
    }
