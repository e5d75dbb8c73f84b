"""Mesh particles: placement, size and orientation on screen, depth order, the built-in meshes, determinism,
and what a scene allocates for them."""

import hashlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import engine
from engine import Burst, Camera, EmberError, Emitter, ParticleKind, Point, Scene, Sprite
from engine.app.discovery import load_scene, preset_names
from engine.build.world import plan_attributes
from engine.render import meshes
from engine.render.looks import Light, Mesh, Solid
from engine.render.props import Ball

SIZE = 96
RED, BLUE = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
CAMERA = Camera(position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=60.0)
#: Ambient 1: every lit surface shows its albedo, whichever way it faces.
FLAT = Light(direction=(0.0, 0.0, 1.0), ambient=1.0)
TORUS = Path(__file__).resolve().parents[1] / "effects" / "assets" / "torus.obj"


def piece(name, look, color=RED, size=0.25, **kwargs):
    return ParticleKind(name, look=look, color=color, size=size, **kwargs)


def at(name, position, count=1):
    return Emitter(name, shape=Point(position), bursts=(Burst(0.0, count),))


def build(kinds, emitters, props=(), size=SIZE):
    scene = Scene(name="meshes", description="", kinds=tuple(kinds), emitters=tuple(emitters), props=tuple(props),
                  capacity=16, gravity=(0.0, 0.0, 0.0), camera=CAMERA, light=FLAT)
    return engine.build(scene, size, size)


def render(world, frames=1):
    for _ in range(frames):
        world.step()
    return world.render().astype(int)


def covered(image):
    return image.max(axis=2) > 20


def convex_hull(points):
    """Counter-clockwise hull (x, y) of 2-D points, Andrew's monotone chain."""
    pts = sorted(map(tuple, points))

    def half(sequence):
        out = []
        for p in sequence:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out
    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def inside_distance(polygon):
    """(SIZE, SIZE) signed distance [px] of each pixel centre into a counter-clockwise convex polygon."""
    yy, xx = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    distance = np.full((SIZE, SIZE), np.inf)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        edge = b - a
        distance = np.minimum(distance, (edge[0] * (yy - a[1]) - edge[1] * (xx - a[0])) / np.linalg.norm(edge))
    return distance


def assert_silhouette(image, corners):
    """The drawn piece covers the projection of ``corners`` [m] (world) and nothing else.

    Pixels whose centre lies more than 1 px inside the projected outline are
    covered, those more than 1 px outside are not: the 2x2 supersampled edge
    may only shade the pixels the outline crosses.
    """
    pixels, _depth = CAMERA.project(corners, SIZE, SIZE)
    distance = inside_distance(convex_hull(pixels))
    drawn = covered(image)
    assert drawn[distance > 1.0].all()
    assert not drawn[distance < -1.0].any()
    assert (distance > 1.0).sum() > 30  # the check is not vacuous


def rotation_from_quaternion(axis, angle):
    """The rotation matrix of the unit quaternion (cos θ/2, sin θ/2 · axis) (Shoemake, "Animating
    rotation with quaternion curves", SIGGRAPH 1985): derived independently of the renderer's
    Rodrigues formula."""
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis) * math.sin(angle / 2)
    w = math.cos(angle / 2)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# --- where and how large ------------------------------------------------------


def test_a_cube_lands_at_its_projected_pixels_with_its_projected_size():
    """An unrotated cube of half edge 0.25 m at (0.3, -0.2, 0) covers exactly the
    convex hull of its eight projected corners (front face 0.25 · focal / 4.75 px
    in half-width, plus the side faces the offset shows)."""
    centre, half = np.array([0.3, -0.2, 0.0]), 0.25
    world = build([piece("cube", Mesh("cube"), size=half)], [at("cube", tuple(centre))])
    image = render(world)
    corners = centre + half * np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    assert_silhouette(image, corners)
    assert image[covered(image)][:, 0].min() > 20 and image[..., 1:].max() < 30  # red, lit flat


def test_scale_stretches_the_mesh_along_its_model_axes():
    centre = np.zeros(3)
    world = build([piece("slab", Mesh("cube", scale=(2.0, 0.5, 1.0)), size=0.4)], [at("slab", (0.0, 0.0, 0.0))])
    image = render(world)
    corners = centre + 0.4 * np.array([(2 * x, 0.5 * y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    assert_silhouette(image, corners)


# --- orientation ----------------------------------------------------------------


def test_a_quad_after_a_quarter_turn_faces_the_camera():
    """The quad lies in its model xz-plane, edge-on to a camera on the z axis. A
    spin of π/2 rad/s about x turns its normal from +y to +z in 1 s: it then
    covers the projected square of half edge size · focal / z."""
    half, fps = 0.4, 30.0
    look = Mesh("quad")
    kind = piece("card", look, size=half, rotation=0.0, spin=math.pi / 2, spin_axis=(1.0, 0.0, 0.0))
    world = build([kind], [at("card", (0.0, 0.0, 0.0))])
    image = render(world, frames=1)
    # After one frame (3 degrees) it is a sliver 2 · 0.4 · sin(3°) · focal / 5 = 0.7 px high,
    # 13 px wide: at most three rows once the anti-aliased edges are counted.
    rows, columns = np.nonzero(covered(image))
    assert np.ptp(rows) + 1 <= 3 and np.ptp(columns) + 1 >= 12
    for _ in range(int(fps) - 1):
        world.step()
    age = float(world.pool.age.to_numpy()[world.pool.live_mask()][0])
    assert age == pytest.approx(1.0, abs=1e-4)
    image = world.render().astype(int)
    square = half * np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], float)
    assert_silhouette(image, square)


def test_orientation_matches_the_analytic_rotation_about_its_own_axis():
    """A quad turned by rotation + spin · age about an oblique constant axis draws
    the projection of its corners rotated by the quaternion of that axis and angle."""
    axis, rotation, spin = np.array([1.0, 2.0, 0.5]), 0.7, 1.3
    kind = piece("card", Mesh("quad", scale=(1.0, 1.0, 0.6)), size=0.6, rotation=rotation, spin=spin,
                 spin_axis=tuple(axis))
    world = build([kind], [at("card", (0.1, 0.05, 0.0))])
    image = render(world, frames=20)
    age = float(world.pool.age.to_numpy()[world.pool.live_mask()][0])
    model = 0.6 * np.array([(-1, 0, 0.6), (1, 0, 0.6), (1, 0, -0.6), (-1, 0, -0.6)], float)
    corners = np.array([0.1, 0.05, 0.0]) + model @ rotation_from_quaternion(axis, rotation + spin * age).T
    assert_silhouette(image, corners)


def test_each_piece_draws_its_own_unit_axis():
    """Random axes are unit vectors, uniform on the sphere: the mean of N has a
    standard deviation of 1/sqrt(3N) per component; 5 of them bound it."""
    count = 3000
    kind = piece("chip", Mesh("tetrahedron"), size=0.01, spin=3.0)
    scene = Scene(name="axes", description="", kinds=(kind,), emitters=(at("chip", (0.0, 0.0, 0.0), count),),
                  capacity=count, gravity=(0.0, 0.0, 0.0), camera=CAMERA)
    world = engine.build(scene, 32, 32)
    world.step()
    axes = world.pool.spin_axis.to_numpy()[world.pool.live_mask()]
    assert len(axes) == count
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, atol=1e-5)
    assert np.abs(axes.mean(axis=0)).max() < 5.0 / math.sqrt(3 * count)


# --- depth --------------------------------------------------------------------


@pytest.mark.parametrize("cube_z, cube_wins", [(1.0, True), (-1.2, False)])
def test_mesh_particles_and_props_share_the_depth_buffer(cube_z, cube_wins):
    """A red cube in front of a blue ball (radius 0.6 at the origin) hides it where
    it covers it; behind the ball it is hidden entirely (its silhouette lies
    inside the ball's)."""
    world = build([piece("cube", Mesh("cube"), size=0.2)], [at("cube", (0.0, 0.0, cube_z))],
                  props=[Ball((0.0, 0.0, 0.0), 0.6, Solid(BLUE))])
    image = render(world)
    red = (image[..., 0] > 100) & (image[..., 2] < 60)
    blue = (image[..., 2] > 100) & (image[..., 0] < 60)
    centre = SIZE // 2
    assert red[centre, centre] == cube_wins and blue[centre, centre] != cube_wins
    if not cube_wins:
        assert not red.any()


@pytest.mark.parametrize("near_first", [True, False])
def test_the_nearer_mesh_particle_wins_whatever_the_order(near_first):
    near = (piece("near", Mesh("octahedron"), color=RED, size=0.5), at("near", (0.0, 0.0, 1.0)))
    far = (piece("far", Mesh("cube"), color=BLUE, size=0.5), at("far", (0.3, 0.0, -1.0)))
    pairs = [near, far] if near_first else [far, near]
    world = build([k for k, _ in pairs], [e for _, e in pairs])
    image = render(world)
    red = (image[..., 0] > 100) & (image[..., 2] < 60)
    blue = (image[..., 2] > 100) & (image[..., 0] < 60)
    assert red[SIZE // 2, SIZE // 2] and blue.sum() > 20  # the far cube shows beside the near piece


def test_sprites_behind_a_mesh_particle_are_hidden():
    glow = ParticleKind("glow", color=(0.0, 4.0, 0.0), size=0.1, look=Sprite(fade=0.0))

    def green_at_centre(z):
        world = build([piece("cube", Mesh("cube"), size=0.4), glow],
                      [at("cube", (0.0, 0.0, 0.0)), at("glow", (0.0, 0.0, z))])
        return render(world)[SIZE // 2, SIZE // 2, 1]
    assert green_at_centre(-1.0) < 30
    assert green_at_centre(1.0) > 150


# --- the meshes -----------------------------------------------------------------

#: Surface area and volume in unit model coordinates: cube of half edge 1; tetrahedron
#: (edge a = 4/sqrt(6)) area sqrt(3) a², volume a³ / (6 sqrt(2)); octahedron (edge sqrt(2))
#: area 2 sqrt(3) a², volume sqrt(2) a³ / 3.
CLOSED = {"cube": (24.0, 8.0), "tetrahedron": (8.0 / math.sqrt(3.0), 8.0 / (9.0 * math.sqrt(3.0))),
          "octahedron": (4.0 * math.sqrt(3.0), 4.0 / 3.0)}


@pytest.mark.parametrize("shape", sorted(CLOSED))
def test_built_in_solids_are_closed_with_outward_normals(shape):
    mesh = meshes.builtin(shape)
    area, volume = CLOSED[shape]
    assert mesh.is_closed()
    # Convex and centred: every outward normal points away from the centre.
    assert (np.einsum("ij,ij->i", mesh.normals, mesh.corners.mean(axis=1)) > 0).all()
    assert mesh.areas.sum() == pytest.approx(area, rel=1e-6)  # float32 vertices: 1e-6 relative
    c = mesh.corners
    signed = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0  # divergence theorem
    assert signed == pytest.approx(volume, rel=1e-6)
    radius = np.linalg.norm(mesh.vertices, axis=1).max()
    assert radius == pytest.approx(math.sqrt(3.0) if shape == "cube" else 1.0, rel=1e-6)


def test_the_quad_is_a_flat_two_triangle_square_facing_up():
    mesh = meshes.builtin("quad")
    assert len(mesh.triangles) == 2 and not mesh.is_closed()
    np.testing.assert_allclose(mesh.normals, [(0.0, 1.0, 0.0)] * 2)
    assert mesh.areas.sum() == pytest.approx(4.0)
    assert np.ptp(mesh.uvs.reshape(-1, 2), axis=0).tolist() == [1.0, 1.0]


def test_an_obj_mesh_is_centred_scaled_to_unit_radius_and_drawn():
    look = Mesh("obj", obj=str(TORUS))
    mesh = look.data
    assert np.linalg.norm(mesh.vertices, axis=1).max() == pytest.approx(1.0, rel=1e-6)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    np.testing.assert_allclose(lo + hi, 0.0, atol=1e-6)
    world = build([piece("ring", look, size=0.8)], [at("ring", (0.0, 0.0, 0.0))])
    image = render(world)
    assert covered(image).sum() > 100


# --- determinism and cost of what is allocated -----------------------------------


def test_the_same_scene_draws_the_same_image():
    def image():
        kind = piece("chip", Mesh("cube"), size=0.05, rotation=0.3, spin=5.0)
        world = build([kind], [Emitter("chip", shape=Point((0.0, 0.0, 0.0)), velocity=engine.Directional(),
                                       bursts=(Burst(0.0, 12),))])
        return render(world, frames=10)
    first = image()
    assert covered(first).sum() > 50
    np.testing.assert_array_equal(first, image())


#: A small effect for the thread-count check: tumbling pieces of two meshes overlapping each other, a ball
#: and the floor, so that depth ties and the atomic minimum are exercised.
TUMBLE = """
from engine import (Ball, Burst, Camera, Directional, Emitter, Floor, Mesh, ParticleKind, Scene, Solid, Sphere,
                    Uniform)

def scene():
    kinds = tuple(ParticleKind(name, look=Mesh(shape), size=Uniform(0.05, 0.15), lifespan=5.0,
                               color=Uniform((0.1, 0.1, 0.1), (1.0, 1.0, 1.0)), rotation=Uniform(0.0, 6.3),
                               spin=Uniform(-8.0, 8.0)) for name, shape in (("cube", "cube"), ("card", "quad")))
    emitters = tuple(Emitter(k.name, shape=Sphere((0.0, 1.0, 0.0), 0.8), velocity=Directional(speed=Uniform(0.0, 2.0)),
                             bursts=(Burst(0.0, 150),)) for k in kinds)
    return Scene(name="tumble", description="tumbling pieces", kinds=kinds, emitters=emitters, capacity=400,
                 floor=Floor(), props=(Ball((0.0, 0.6, 0.0), 0.4, Solid((0.7, 0.7, 0.7))),),
                 camera=Camera(position=(0.0, 1.2, 4.0), look_at=(0.0, 0.8, 0.0)))
"""


def test_frames_identical_with_one_and_two_threads(tmp_path):
    effect = tmp_path / "tumble.py"
    effect.write_text(TUMBLE)

    def hashes(threads):
        out = tmp_path / str(threads)
        subprocess.run([sys.executable, "-m", "engine", "render", str(effect), "--frames", "12", "--size", "96x54",
                        "--threads", str(threads), "--arch", "cpu", "--quiet", "--out", str(out)],
                       check=True, capture_output=True)
        return [hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.glob("frame_*.png"))]
    one = hashes(1)
    assert len(one) == 12 and one == hashes(2)
    assert len(set(one)) == 12, "the pieces should move and turn from frame to frame"


def test_nothing_is_allocated_for_orientation_unless_a_mesh_tumbles():
    def plan(**kwargs):
        kind = ParticleKind("p", **kwargs)
        return set(plan_attributes(Scene(name="s", description="", kinds=(kind,), emitters=(at("p", (0, 0, 0)),))))
    assert not {"rotation", "spin", "spin_axis", "size", "color"} & plan(look=Mesh("cube"))
    assert "spin_axis" not in plan(look=Sprite(), rotation=0.5, spin=1.0)  # sprites turn in the image plane
    assert "spin_axis" not in plan(look=Mesh("quad"), spin=1.0, spin_axis=(0.0, 1.0, 0.0))  # compiled in
    assert {"rotation", "spin", "spin_axis", "age"} <= plan(look=Mesh("quad"), spin=1.0)
    assert "color" not in plan(look=Mesh("cube", pattern=Solid(RED)), color=engine.Uniform((0, 0, 0), (1, 1, 1)))
    assert "size" in plan(look=Mesh("cube"), size=engine.Uniform(0.1, 0.2))
    for name in preset_names():
        scene = load_scene(name)
        if not any(isinstance(k.look, Mesh) for k in scene.kinds):
            assert "spin_axis" not in plan_attributes(scene), name


def test_scenes_without_mesh_looks_compile_no_mesh_stage():
    world = build([ParticleKind("dot", look=Sprite())], [at("dot", (0.0, 0.0, 0.0))])
    assert world.geometry is None
    world = build([piece("cube", Mesh("cube"))], [at("cube", (0.0, 0.0, 0.0))])
    assert any("mesh particles (cube; 1 kind)" in s for s in world.stages())


# --- bad input -----------------------------------------------------------------


@pytest.mark.parametrize("make, message", [
    (lambda: Mesh("sphere"), "Mesh.shape must be one of cube, tetrahedron, octahedron, quad"),
    (lambda: Mesh("cube", obj="x.obj"), "Mesh.obj is read only when Mesh.shape is 'obj'"),
    (lambda: Mesh("obj"), "Mesh.obj must be the path of an OBJ file"),
    (lambda: Mesh("obj", obj="/nonexistent/piece.obj"), "no OBJ file at"),
    (lambda: Mesh("cube", scale=(1.0, 0.0, 1.0)), "Mesh.scale must be > 0"),
    (lambda: Mesh("cube", pattern=(1.0, 0.0, 0.0)), "Mesh.pattern must be None"),
    (lambda: ParticleKind("p", look=Sprite(), spin_axis=(0.0, 1.0, 0.0)), "p.spin_axis turns a Mesh look"),
    (lambda: ParticleKind("p", look=Mesh(), spin=1.0, spin_axis=(0.0, 0.0, 0.0)), "must not be (0, 0, 0)"),
])
def test_bad_mesh_input_is_refused_with_one_line(make, message):
    with pytest.raises(EmberError) as error:
        make()
    assert message in str(error.value) and "\n" not in str(error.value)


def test_too_many_mesh_triangles_for_the_primitive_ids_is_refused():
    kind = piece("ring", Mesh("obj", obj=str(TORUS)))
    scene = Scene(name="many", description="", kinds=(kind,), emitters=(at("ring", (0.0, 0.0, 0.0)),),
                  capacity=2_000_000, camera=CAMERA)
    with pytest.raises(EmberError, match="primitive ids"):
        engine.build(scene, 16, 16)
    # Refused before any field was declared: the process can still build and run a world.
    world = build([piece("cube", Mesh("cube"))], [at("cube", (0.0, 0.0, 0.0))])
    assert covered(render(world)).any()
