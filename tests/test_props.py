"""Props: boxes, heightfields and meshes drawn in the scene, and the same shapes as colliders.

The distance grid is checked against closed forms, the contacts against the
surfaces they must hold particles on, and the drawing against the lit
colour of a face seen square on.
"""

import numpy as np
import pytest
from PIL import Image

import engine
from engine import (
    Box,
    Burst,
    Camera,
    Constant,
    Contact,
    Disk,
    EmberError,
    Emitter,
    Heightfield,
    Hidden,
    Light,
    MeshProp,
    ParticleKind,
    Plane,
    Point,
    Scene,
    Solid,
    Spawn,
    SpringLayer,
    Sprite,
    cloth_grid,
)
from engine.build.memory import estimate_bytes
from engine.render.props import box_triangles
from engine.scene.params import apply_overrides
from engine.sim.collide.distance_grid import bake, check_closed

TORUS = "effects/assets/torus.obj"


def box_distance(points, low, high):
    """The signed distance [m] to the box from ``low`` to ``high`` (Quilez's closed form)."""
    centre, half = (np.asarray(low) + high) / 2.0, (np.asarray(high) - low) / 2.0
    q = np.abs(points - centre) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def write_box_obj(path, low, high):
    corners, triangles = box_triangles(low, high)
    lines = [f"v {x} {y} {z}" for x, y, z in corners] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


# --- the distance grid -------------------------------------------------------


def test_the_distance_grid_of_a_box_is_its_closed_form():
    low, high = np.array([-1.0, 0.0, -0.5]), np.array([1.0, 0.4, 0.5])
    grid = bake(*box_triangles(low, high), resolution=48, pad=0.05, name="box")
    points = grid.origin + grid.cell * np.indices(grid.shape).reshape(3, -1).T
    # Every grid point lies within the band of some face (a box's faces span the grid), so each value is the
    # exact distance, stored in float32: 1e-6 m is ~20 float32 ulps at the grid's largest value (1.1 m).
    assert np.abs(grid.values.ravel() - box_distance(points, low, high)).max() < 1e-6
    # Between grid points: the distance is 1-Lipschitz, so each corner's value is within |p - corner| <= √3 h
    # of the value at p, and so is their weighted mean.
    rng = np.random.default_rng(3)
    samples = rng.uniform(low - 0.05, high + 0.05, (4000, 3))
    assert np.abs(grid.sample(samples) - box_distance(samples, low, high)).max() <= np.sqrt(3.0) * grid.cell
    # Where the nearest feature is one face (a cell or more from every edge), the distance is linear, and
    # trilinear interpolation reproduces a linear function exactly.
    top = np.column_stack([rng.uniform(-0.85, 0.85, 500), rng.uniform(0.33, 0.45, 500), rng.uniform(-0.35, 0.35, 500)])
    assert np.abs(grid.sample(top) - (top[:, 1] - 0.4)).max() < 1e-5


def test_the_sign_of_a_torus_grid_is_the_analytic_torus_s():
    prop = MeshProp(TORUS, collide=True)
    grid = prop.collider().distance_grid
    points = grid.origin + grid.cell * np.indices(grid.shape).reshape(3, -1).T
    lo, hi = prop.vertices.min(axis=0), prop.vertices.max(axis=0)
    tube = (hi[1] - lo[1]) / 2.0
    ring = (hi[0] - lo[0]) / 2.0 - tube
    analytic = np.hypot(np.hypot(points[:, 0], points[:, 2]) - ring, points[:, 1]) - tube
    # The OBJ is faceted: its surface lies within the sagitta of its coarsest facet of the smooth torus.
    # Away from that shell, inside the mesh is inside the torus.
    sag = (ring + tube) * (1.0 - np.cos(np.pi / 20)) + tube * (1.0 - np.cos(np.pi / 12))
    clear = np.abs(analytic) > sag + 1e-3
    assert clear.sum() > 0.9 * len(points)
    assert np.array_equal(grid.values.ravel()[clear] < 0.0, analytic[clear] < 0.0)


def test_an_open_mesh_is_refused_with_the_fix():
    _corners, triangles = box_triangles((0, 0, 0), (1, 1, 1))
    with pytest.raises(EmberError, match="closed mesh.*12|closed mesh.*edges"):
        check_closed(triangles[:-1], "lid")


# --- contacts ----------------------------------------------------------------


def drop_scene(props, disks, count=100, velocity=(0.0, 0.0, 0.0), substeps=4, gravity=(0.0, -9.81, 0.0)):
    """``count`` grains at rest (or at ``velocity``) from each of ``disks``, at time 0."""
    kind = ParticleKind("grain", size=0.01, look=Hidden())
    emitters = tuple(Emitter("grain", shape=disk, velocity=Constant(velocity), bursts=(Burst(0.0, count),))
                     for disk in disks)
    return Scene(name="props", description="", kinds=(kind,), capacity=count * len(disks), emitters=emitters,
                 props=tuple(props), substeps=substeps, gravity=gravity)


def run(scene, seconds):
    """The positions [m] of the living particles after ``seconds`` of ``scene``."""
    world = engine.build(scene, 32, 32)
    for _ in range(round(seconds * scene.fps)):
        world.step()
    return world.pool.position.to_numpy()[world.pool.live_mask()]


@pytest.mark.parametrize("shape", ["box", "mesh"])
def test_grains_dropped_on_a_block_come_to_rest_on_its_top(shape, tmp_path):
    low, high = (-0.5, 0.0, -0.5), (0.5, 0.3, 0.5)
    stop = Contact(elasticity=0.0, friction=1.0)
    prop = Box(low, high, collide=stop, name="block") if shape == "box" else \
        MeshProp(write_box_obj(tmp_path / "block.obj", low, high), collide=stop, name="block")
    # A disk of grains 1 m up, more than a grid cell (0.03 m) inside the top face's edges.
    rest = run(drop_scene([prop], [Disk((0.0, 1.0, 0.0), radius=0.4)]), 1.5)
    assert len(rest) == 100
    # With e = 0 a contact projects the grain onto the surface, and friction 1 stops the (vertical) fall:
    # each frame ends on the top face. The box is exact; the mesh's grid is linear across the face (see
    # the closed-form test), so only float32 rounding of its values is left.
    assert np.abs(rest[:, 1] - high[1]).max() < (1e-6 if shape == "box" else 1e-4)
    assert (np.hypot(rest[:, 0], rest[:, 2]) <= 0.4 + 1e-5).all()  # straight down: nothing slid


@pytest.mark.parametrize("speed", [8.0, 15.0])
def test_grains_thrown_at_a_mesh_slab_do_not_tunnel_through(speed, tmp_path):
    """A 0.2 m slab as a mesh; at 30 fps and 4 substeps a grain moves speed / 120 per substep: 6.7 cm at
    8 m/s (faster than any preset throws at a prop) and 12.5 cm at 15, above half the thickness: there the
    slab must be given substeps (8 here), as the collider's docs say."""
    low, high = (0.0, -1.0, -1.0), (0.2, 1.0, 1.0)
    slab = MeshProp(write_box_obj(tmp_path / "slab.obj", low, high), collide=Contact(0.3, 0.2), name="slab")
    source = Disk((-1.0, 0.0, 0.0), radius=0.8, normal=(1.0, 0.0, 0.0))
    scene = drop_scene([slab], [source], velocity=(speed, 0.0, 0.0), substeps=4 if speed < 10 else 8,
                       gravity=(0.0, 0.0, 0.0))
    after = run(scene, 0.5)
    assert len(after) == 100
    assert (after[:, 0] < low[0]).all(), "a grain went into or through the slab"


def test_a_heightfield_holds_grains_on_its_bilinear_surface_and_none_falls_through():
    xs = np.linspace(-1.0, 1.0, 9)
    heights = 0.1 * np.outer(np.cos(xs * 1.2), np.cos(xs * 0.9))  # rows along z, columns along x
    ground = Heightfield(heights, (-1.0, -1.0), (1.0, 1.0), collide=Contact(0.0, 1.0), name="ground")
    # Grains from 0.6 m and from 3 m (7.7 m/s at the ground), inside the rectangle.
    rest = run(drop_scene([ground], [Disk((0.0, 0.6, 0.0), radius=0.9), Disk((0.0, 3.0, 0.0), radius=0.9)]), 1.5)
    assert len(rest) == 200

    def bilinear(x, z):
        c, r = (x + 1.0) / 0.25, (z + 1.0) / 0.25
        c0, r0 = np.minimum(c.astype(int), 7), np.minimum(r.astype(int), 7)
        fx, fz = c - c0, r - r0
        return ((heights[r0, c0] * (1 - fx) + heights[r0, c0 + 1] * fx) * (1 - fz)
                + (heights[r0 + 1, c0] * (1 - fx) + heights[r0 + 1, c0 + 1] * fx) * fz)

    # The push-out is along the normal onto the tangent plane: on these slopes (under 8°) friction holds
    # each grain, and the tangent plane departs from the surface by curvature times the step squared,
    # well under 1e-4 m over the few mm a grain slides before it stops.
    surface = bilinear(rest[:, 0], rest[:, 2])
    assert (rest[:, 1] > surface - 1e-4).all()
    assert np.abs(rest[:, 1] - surface).max() < 1e-3


@pytest.mark.parametrize("shape", ["box", "mesh"])
def test_cloth_dropped_on_a_block_stays_a_margin_above_it(shape, tmp_path):
    low, high, touch = (-0.4, 0.0, -0.4), (0.4, 0.5, 0.4), Contact(0.0, 0.8, margin=0.02)
    block = Box(low, high, collide=touch, name="block") if shape == "box" else \
        MeshProp(write_box_obj(tmp_path / "block.obj", low, high), collide=touch, name="block")
    cloth = cloth_grid("cloth", (-0.6, 0.8, -0.6), (1.2, 0.0, 0.0), (0.0, 0.0, 1.2), 7, 7, 0.5,
                       SpringLayer(100.0, 0.2))  # 10 g a node: ω dt = √(k/m) dt = 0.4, well inside stability
    scene = Scene(name="drape", description="", kinds=(ParticleKind("cloth", look=Hidden()),), emitters=(),
                  networks=(cloth,), props=(block,), capacity=64, substeps=8)
    nodes = run(scene, 1.0)
    inside = (np.abs(nodes[:, 0]) < 0.4) & (np.abs(nodes[:, 2]) < 0.4)
    assert inside.sum() >= 9  # the 3 x 3 nodes over the top (spacing 0.2 m)
    # Each node that ends a frame above the top is pushed to top + margin at least (e = 0 projects). The
    # mesh's grid is linear across the face, to its float32 values (1e-4, as for the grains), but rounds
    # the edges by up to a cell: nodes within two cells of an edge may rest up to a cell lower.
    if shape == "box":
        assert (nodes[inside, 1] >= 0.5 + 0.02 - 1e-5).all()
    else:
        cell = block.collider().distance_grid.cell
        assert (nodes[inside, 1] >= 0.5 + 0.02 - cell).all()
        clear = inside & (np.abs(nodes[:, 0]) < 0.4 - 2 * cell) & (np.abs(nodes[:, 2]) < 0.4 - 2 * cell)
        assert clear.sum() >= 9 and (nodes[clear, 1] >= 0.5 + 0.02 - 1e-4).all()


# --- the scene ---------------------------------------------------------------


def test_a_colliding_prop_is_a_collider_a_contact_rule_may_name():
    spark = ParticleKind("spark", lifespan=1.0, look=Hidden())
    drop = ParticleKind("drop", look=Hidden(), on_contact=(Spawn("spark", 2, colliders=("ledge",)),))
    scene = Scene(name="s", description="", kinds=(drop, spark), emitters=(),
                  colliders=(Plane(name="ground"),),
                  props=(Box(collide=True, name="ledge"), Box(name="backdrop")))
    assert [c.name for c in scene.all_colliders] == ["ground", "ledge"]
    assert scene.contact_mask(drop.on_contact[0]) == 0b10
    with pytest.raises(EmberError, match="'backdrop' is a prop that does not collide; give it collide=True"):
        Scene(name="s", description="", kinds=(ParticleKind("d", look=Hidden(), on_contact=(
            Spawn("d", 1, colliders=("backdrop",)),)),), emitters=(), props=(Box(name="backdrop"),))


def test_a_prop_s_contact_is_set_like_any_value_and_its_grid_is_in_the_memory_estimate():
    scene = drop_scene([MeshProp(TORUS, collide=True, name="torus")], [Disk()])
    changed = apply_overrides(scene, {"props.torus.collide.elasticity": 0.9})
    assert changed.all_colliders[0].elasticity == 0.9
    drawn_only = drop_scene([MeshProp(TORUS, name="torus")], [Disk()])
    grid = scene.all_colliders[0].distance_grid
    assert estimate_bytes(scene, 64, 64) - estimate_bytes(drawn_only, 64, 64) == grid.values.size * 4


@pytest.mark.parametrize("make, message", [
    (lambda: Box((0, 0, 0), (1, 0, 1)), "box.low must be below box.high"),
    (lambda: Box(collide="yes"), "box.collide must be True, False or a Contact"),
    (lambda: Box(pattern=(1, 0, 0)), "box.pattern must be one of Solid, Checker, Stripes"),
    (lambda: Heightfield([[0.0, 1.0]]), "heightfield.heights must be a 2-d grid of at least 2 x 2"),
    (lambda: Heightfield("no/such.png"), "no image at no/such.png"),
    (lambda: MeshProp("no/such.obj"), "no/such.obj"),
    (lambda: Contact(elasticity=2.0), r"collide.elasticity must be in \[0, 1\]"),
])
def test_bad_props_are_refused_in_one_line(make, message):
    with pytest.raises(EmberError, match=message) as error:
        make()
    assert "\n" not in str(error.value)


def test_a_heightfield_image_reads_black_to_white_as_zero_to_height(tmp_path):
    grey = np.array([[0, 255], [51, 102]], np.uint8)  # top row of the image first
    Image.fromarray(grey).save(tmp_path / "h.png")
    field = Heightfield(str(tmp_path / "h.png"), height=2.0, base=0.5)
    # The image's bottom row is the grid's first (at low z).
    assert np.allclose(field.grid, [[0.5 + 0.4, 0.5 + 0.8], [0.5, 2.5]])


# --- drawing -----------------------------------------------------------------


def test_a_box_face_seen_square_on_has_the_lit_colour_and_hides_what_is_behind():
    """A grey box face toward the camera (normal +z), light at 0.6 y + 0.8 z: n · l = 0.8, so the face is
    albedo × (ambient + (1 − ambient) · 0.8). A bright sprite behind the box is hidden, one in front shows."""
    albedo, ambient = (0.5, 0.4, 0.3), 0.25
    glow = ParticleKind("glow", color=(0.0, 8.0, 0.0), size=0.15, look=Sprite(fade=0.0))
    scene = Scene(name="face", description="", kinds=(glow,), capacity=4, gravity=(0.0, 0.0, 0.0),
                  emitters=tuple(Emitter("glow", shape=Point(p), bursts=(Burst(0.0, 1),))
                                 for p in ((0.5, 0.0, -1.5), (-0.5, 0.0, 1.0))),
                  props=(Box((-1.0, -1.0, -1.0), (1.0, 1.0, 0.0), Solid(albedo)),),
                  camera=Camera(position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=60.0),
                  light=Light(direction=(0.0, 0.6, 0.8), ambient=ambient))
    world = engine.build(scene, 64, 64)
    world.step()
    frame = world.render_linear()
    rgb = frame.rgba[..., :3]
    expected = np.array(albedo) * (ambient + (1.0 - ambient) * 0.8) * scene.exposure
    pixels, _ = scene.camera.project(np.array([[0.5, 0.0, -1.5], [-0.5, 0.0, 1.0], [0.3, 0.5, 0.0]]), 64, 64)
    behind, front, face = (tuple(int(c) for c in p[::-1]) for p in pixels)
    assert np.allclose(rgb[face], expected, atol=1e-4)
    assert np.allclose(rgb[behind], expected, atol=1e-4)
    assert rgb[front][1] > 1.0
