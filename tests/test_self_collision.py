"""Cloth self-collision: a sheet that folds onto itself keeps its layers a thickness apart."""

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import engine
from engine import Camera, ParticleKind, Plane, Scene
from engine.render.looks import Hidden
from engine.sim.springs import SelfCollision, SpringLayer, cloth_grid

NODES, SIZE = 20, 0.6  # per side, m
SPACING = SIZE / (NODES - 1)  # 3.16 cm
THICKNESS = SPACING


def fold_scene(self_collision=True) -> Scene:
    """A soft sheet stood on its edge, 2° off vertical: it buckles on the ground and folds onto itself."""
    tilt = math.radians(2.0)
    sheet = cloth_grid("fabric", origin=(-SIZE / 2, 0.05, 0.0), width_axis=(SIZE, 0.0, 0.0),
                       height_axis=(0.0, SIZE * math.cos(tilt), SIZE * math.sin(tilt)), nx=NODES, ny=NODES,
                       mass=0.2, structural=SpringLayer(200.0, 0.05), shear=SpringLayer(60.0, 0.02),
                       bending=SpringLayer(1.0, 0.001), drag_coefficient=0.5,
                       self_collision=SelfCollision(THICKNESS, friction=0.4) if self_collision else None)
    return Scene(name="fold", description="", kinds=(ParticleKind("fabric", look=Hidden()),), emitters=(),
                 networks=(sheet,), capacity=sheet.node_count, colliders=(Plane(elasticity=0.0, friction=0.8),),
                 fps=30.0, substeps=40, camera=Camera(position=(0.8, 0.6, 1.2), look_at=(0.0, 0.1, 0.0)))


def non_neighbour_distances(scene: Scene, x: np.ndarray) -> np.ndarray:
    """Distances of every node pair that self-collision must keep apart (not mesh neighbours)."""
    sheet = scene.networks[0]
    a, b = np.triu_indices(len(x), 1)
    rest = np.linalg.norm(sheet.positions[a] - sheet.positions[b], axis=1)
    joined = np.zeros((len(x), len(x)), bool)
    joined[sheet.springs[:, 0], sheet.springs[:, 1]] = joined[sheet.springs[:, 1], sheet.springs[:, 0]] = True
    keep = (rest >= THICKNESS) & ~joined[a, b]
    return np.linalg.norm(x[a[keep]] - x[b[keep]], axis=1)


def drop(self_collision=True, frames=60):
    world = engine.build(fold_scene(self_collision), 32, 18)
    for _ in range(frames):
        world.step()
    return world, world.network_stage.node_positions().astype(np.float64)


def test_folded_sheet_keeps_its_layers_apart():
    world, x = drop()
    assert world.stats()["nonfinite"] == 0
    distances = non_neighbour_distances(world.scene, x)
    # It did fold: non-neighbours lie within 1.5 thicknesses of each other (layer on layer), and the
    # sheet has come down from 0.6 m to a pile a few layers high.
    assert (distances < 1.5 * THICKNESS).sum() > 50 and x[:, 1].max() < 0.2
    # Each substep's projection is averaged over a node's contacts (Jacobi), so an overlap that gravity
    # renews every substep is removed over several substeps rather than at once: allow 10 % of the
    # thickness (the shortfall measured at the end of this drop is 2.6 %).
    assert distances.min() > 0.9 * THICKNESS, f"closest non-neighbours {distances.min():.4f} m"


def test_without_self_collision_the_layers_pass_through_each_other():
    # The same drop with self-collision off: nodes of different layers end up nearly on top of each
    # other, so the test above can fail.
    world, x = drop(self_collision=False)
    assert non_neighbour_distances(world.scene, x).min() < 0.2 * THICKNESS


def test_self_collision_is_not_compiled_unless_asked_for():
    world = engine.build(fold_scene(self_collision=False), 16, 9)
    assert not world.network_stage.has_self_collision and not hasattr(world.network_stage, "self_collision")
    assert not any("self-collision" in s for s in world.stages())
    world = engine.build(fold_scene(), 16, 9)
    assert any("self-collision of 400 nodes" in s for s in world.stages())


def test_pinned_nodes_stay_on_their_pins_when_touched():
    # A sheet pinned along its top edge and folded back over itself: the pinned nodes do not move.
    sheet = cloth_grid("fabric", origin=(-0.3, 0.5, 0.0), width_axis=(0.6, 0.0, 0.0), height_axis=(0.0, 0.3, 0.0),
                       nx=12, ny=6, mass=0.1, structural=SpringLayer(100.0, 0.05), shear=SpringLayer(30.0, 0.01),
                       pins=(engine.Pin(tuple(range(60, 72))),), drag_coefficient=0.0,
                       self_collision=SelfCollision(0.05))
    scene = Scene(name="pinned", description="", kinds=(ParticleKind("fabric", look=Hidden()),), emitters=(),
                  networks=(sheet,), capacity=sheet.node_count, substeps=20)
    world = engine.build(scene, 16, 9)
    for _ in range(20):
        world.step()
    x = world.network_stage.node_positions()
    assert np.array_equal(x[60:72], sheet.positions[60:72].astype(np.float32))


@pytest.mark.parametrize("bad, message", [
    (lambda: SelfCollision(thickness=0.0), "self_collision.thickness must be > 0"),
    (lambda: SelfCollision(thickness=0.01, friction=2.0), "self_collision.friction"),
    (lambda: SelfCollision(thicknes=0.01), "thickness"),
    (lambda: cloth_grid("f", (0, 0, 0), (1, 0, 0), (0, 1, 0), 3, 3, 1.0, SpringLayer(1.0), self_collision=0.1),
     "must be a SelfCollision"),
])
def test_bad_self_collision_is_refused_in_one_line(bad, message):
    with pytest.raises(engine.EmberError, match=message) as error:
        bad()
    assert "\n" not in str(error.value)


STATE_SCRIPT = textwrap.dedent("""
    import hashlib, sys
    import engine
    import engine.sim.springs.stage as stage
    sys.path.insert(0, {tests!r})
    from test_self_collision import fold_scene
    engine.init("cpu", threads=int(sys.argv[1]))
    stage.SERIAL_WORK_LIMIT = stage.SERIAL_NODE_LIMIT = 0  # the parallel path: one launch per substep
    world = engine.build(fold_scene(), 16, 9)
    for _ in range(40):
        world.step()
    net = world.network_stage
    state = [world.pool.position.to_numpy()[:net.node_count], world.pool.velocity.to_numpy()[:net.node_count],
             net.self_collision.grid.entries.to_numpy(), net.self_collision.correction_x.to_numpy()]
    print(hashlib.sha256(b"".join(a.tobytes() for a in state)).hexdigest())
""")


def test_self_collision_state_is_identical_with_one_and_two_threads(tmp_path):
    from pathlib import Path

    script = tmp_path / "state.py"
    script.write_text(STATE_SCRIPT.format(tests=str(Path(__file__).parent)))
    hashes = [subprocess.run([sys.executable, str(script), str(threads)], check=True, capture_output=True,
                             text=True).stdout.split()[-1] for threads in (1, 2)]
    assert len(hashes[0]) == 64 and hashes[0] == hashes[1]


def test_two_sheets_dropped_on_each_other_stay_a_thickness_apart():
    # Nodes of different networks are never neighbours: a sheet falling onto another rests on it.
    h = 0.05

    def sheet(name, y):
        return cloth_grid("fabric", origin=(-0.25, y, -0.25), width_axis=(0.5, 0.0, 0.0), height_axis=(0.0, 0.0, 0.5),
                          nx=11, ny=11, mass=0.05, structural=SpringLayer(100.0, 0.05), shear=SpringLayer(30.0, 0.01),
                          drag_coefficient=0.0, name=name, self_collision=SelfCollision(h))

    lower, upper = sheet("lower", 0.1), sheet("upper", 0.3)
    scene = Scene(name="stack", description="", kinds=(ParticleKind("fabric", look=Hidden()),), emitters=(),
                  networks=(lower, upper), capacity=242, colliders=(Plane(elasticity=0.0, friction=0.8),),
                  substeps=20)
    world = engine.build(scene, 16, 9)
    for _ in range(30):  # 1 s: both have landed, one on the other
        world.step()
    x = world.network_stage.node_positions().astype(np.float64)
    gaps = np.linalg.norm(x[:121, None, :] - x[None, 121:, :], axis=2)
    assert x[121:, 1].min() > x[:121, 1].max() - 0.01, "the upper sheet lies on the lower one"
    assert gaps.min() > 0.9 * h  # the same Jacobi tolerance as the fold test
