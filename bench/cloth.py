"""Cloth: n × n nodes with structural, shear and bending springs, two corners pinned.

Springs and gravity only: the sheet feels no air (``drag_coefficient=0``),
so the NumPy counterpart does exactly the engine's work.

Each node weighs 1 g and the springs keep their constants at every size, so
the stability bound dt < 0.76 √(m/k) (``shared/NOTES.md``) is the same for
32², 64² and 128², and 16 substeps a frame at 30 fps hold it with a margin:
the work per node-substep is constant and time should grow as N.
"""

from __future__ import annotations

import numpy as np

import engine
from engine import Camera, Hidden, ParticleKind, Pin, Scene
from engine.render.looks import Solid, Surface
from engine.sim.springs import SpringLayer, cloth_grid

from . import cloth_numpy
from .cloth_numpy import ClothNumpy
from .cloth_taichi import ClothTaichi
from .measure import Agreement, Effort, median_seconds, side_by_side

NODE_MASS = 1e-3  # kg
SPACING = 0.02  # m
FPS, SUBSTEPS = 30.0, 16
STRUCTURAL, SHEAR, BENDING = SpringLayer(100.0, 0.01), SpringLayer(30.0, 0.004), SpringLayer(3.0, 0.0005)
#: Position tolerance after one frame [m], relative to the sheet's size: 16
#: substeps of float32 state (6e-8 relative per rounding) through stiff
#: springs amplify rounding by the largest ω dt per substep; the two sides
#: also sum spring forces in different orders. Measured: about 1e-7.
TOLERANCE = 2e-5


def scene(side: int) -> Scene:
    size = SPACING * (side - 1)
    sheet = cloth_grid("cloth", origin=(-size / 2, 1.0, 0.0), width_axis=(size, 0.0, 0.0),
                       height_axis=(0.0, 0.0, size), nx=side, ny=side, mass=NODE_MASS * side * side,
                       structural=STRUCTURAL, shear=SHEAR, bending=BENDING,
                       drag_coefficient=0.0, pins=(Pin((0, side - 1)),), look=Surface(Solid((0.7, 0.3, 0.3))))
    return Scene(name=f"cloth_{side}", description="cloth benchmark", kinds=(ParticleKind("cloth", look=Hidden()),),
                 emitters=(), networks=(sheet,), capacity=sheet.node_count, fps=FPS, substeps=SUBSTEPS,
                 duration=1.0, camera=Camera(position=(0.0, 1.2, 3.0 + size), look_at=(0.0, 0.8, 0.0)))


def arrays(world) -> cloth_numpy.ClothArrays:
    network = world.scene.networks[0]
    f32 = lambda a: np.asarray(a, np.float32)  # noqa: E731
    pinned = np.zeros(network.node_count, bool)
    for pin in network.pins:
        pinned[list(pin.indices)] = True
    return cloth_numpy.ClothArrays(
        ends=np.asarray(network.springs, np.int64), rest=f32(network.rest_lengths), stiffness=f32(network.stiffness),
        damping=f32(network.damping), masses=f32(network.masses), pinned=pinned, home=f32(network.positions),
        gravity=f32(world.scene.gravity.acceleration))


def state(world):
    n = world.network_stage.node_count
    return world.pool.position.to_numpy()[:n], world.pool.velocity.to_numpy()[:n]


def agreement(x1: np.ndarray, reference: np.ndarray, counterpart: str) -> Agreement:
    """How closely a counterpart's node positions after one frame reproduced the engine's ``x1``."""
    size = SPACING * (int(round(np.sqrt(len(x1)))) - 1)
    error = float(np.abs(x1.astype(np.float64) - reference).max() / size)
    return Agreement(f"{counterpart}: node positions after one frame of 16 substeps, relative to the sheet's size",
                     error, TOLERANCE,
                     "float32 state through 16 stiff substeps, spring forces summed in another order: about 1e-7")


def check(world) -> tuple[dict, ClothNumpy, dict]:
    """One engine frame against one frame of each counterpart from the same state:
    ``({"numpy": Agreement, "taichi": Agreement}, numpy_peer, {"serial": peer, "parallel": peer})``,
    the peers left holding the state they computed. Both Taichi launch plans are checked."""
    x0, v0 = state(world)
    c = arrays(world)
    dt, substeps = world.scene.dt, world.scene.substeps
    numpy_peer = ClothNumpy(x0, v0, c, dt)
    taichi_peers = {plan: ClothTaichi(x0, v0, c, dt, serial=plan == "serial") for plan in ("serial", "parallel")}
    world.step()
    x1, _ = state(world)
    numpy_peer.frame(substeps)
    agreements = {"numpy": agreement(x1, numpy_peer.positions(), "NumPy")}
    for plan, peer in taichi_peers.items():
        peer.frame(substeps)
        agreements[plan] = agreement(x1, peer.positions(), f"plain Taichi ({plan})")
    worst = max(("serial", "parallel"), key=lambda plan: agreements[plan].max_error)
    agreements["taichi"] = agreements[worst]
    return agreements, numpy_peer, taichi_peers


def run(side: int, effort: Effort, width: int, height: int) -> dict:
    world = engine.build(scene(side), width, height)
    for _ in range(8):  # swinging and folding, not the flat start
        world.step()
    agreements, numpy_peer, taichi_peers = check(world)
    c = arrays(world)
    t0 = world.time
    substeps = world.scene.substeps
    update_s = median_seconds(lambda: world.network_stage.advance(t0), effort)
    # The engine's whole frame beside the counterparts, in turn; the plain Taichi
    # figure is the faster of its two launch plans, as a user would pick.
    runs = {"engine": (world.step, True), "numpy": (lambda: numpy_peer.frame(substeps), False)}
    for plan, peer in taichi_peers.items():
        runs[f"taichi_{plan}"] = ((lambda p: lambda: p.frame(substeps))(peer), True)
    times = side_by_side(runs, Effort(1, max(3, effort.repeats // 2), effort.budget_s))
    for peer in taichi_peers.values():
        peer.close()
    plan = min(("serial", "parallel"), key=lambda p: times[f"taichi_{p}"])
    step_s, numpy_s, taichi_s = times["engine"], times["numpy"], times[f"taichi_{plan}"]
    render_s = median_seconds(world.render, Effort(1, max(3, effort.repeats // 2)))
    nodes = side * side
    return {
        "n": nodes,
        "side": side,
        "springs": int(len(c.ends)),
        "substeps": SUBSTEPS,
        "simulate_ms": 1e3 * step_s,
        "update_ms": 1e3 * update_s,
        "render_ms": 1e3 * render_s,
        "numpy_ms": 1e3 * numpy_s,
        "taichi_ms": 1e3 * taichi_s,
        "taichi_plan": plan,
        "taichi_plans_ms": {p: 1e3 * times[f"taichi_{p}"] for p in ("serial", "parallel")},
        "speedup_vs_numpy": numpy_s / step_s,
        "speedup_vs_taichi": taichi_s / step_s,
        "particle_steps_per_s": nodes * SUBSTEPS / step_s,
        "bytes_per_particle": world.pool.bytes_per_particle,
        "agreement": agreements["numpy"].as_dict(),
        "taichi_agreement": agreements["taichi"].as_dict(),
        "live": world.pool.alive_count(),
    }
