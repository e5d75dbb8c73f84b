"""Opaque geometry: the depth buffer, supersampled coverage, and sprites hidden behind surfaces."""

import numpy as np
import pytest

import engine
from engine import Burst, Camera, Emitter, ParticleKind, Point, Scene, Sprite
from engine.render.geometry import EMPTY, GeometryRenderer
from engine.render.looks import Checker, Floor, Hidden, Light, Solid, Surface
from engine.render.props import Ball
from engine.sim.springs import Pin, SpringNetwork

SIZE = 64
RED, BLUE = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)


def triangle(z, color, name, shift=0.0):
    corners = [(-1.0 + shift, -1.0, z), (1.0 + shift, -1.0, z), (shift, 1.0, z)]
    return SpringNetwork(name, positions=corners, springs=np.zeros((0, 2), int), triangles=[(0, 1, 2)],
                         pins=(Pin((0, 1, 2)),), look=Surface(Solid(color)), name=name)


def render(networks, kinds=(), emitters=(), props=()):
    kinds = tuple(ParticleKind(n.kind, look=Hidden()) for n in networks) + tuple(kinds)
    scene = Scene(name="depth", description="", kinds=kinds, emitters=tuple(emitters), networks=tuple(networks),
                  props=tuple(props), capacity=64, gravity=(0.0, 0.0, 0.0),
                  camera=Camera(position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=60.0),
                  light=Light(direction=(0.0, 0.0, 1.0), ambient=1.0))
    world = engine.build(scene, SIZE, SIZE)
    world.step()
    return world, world.render().astype(int)


@pytest.mark.parametrize("near_first", [True, False])
def test_the_nearer_triangle_wins_each_pixel(near_first):
    """Two overlapping triangles at z = 0 (red, nearer the camera at z = 5) and
    z = -1 (blue), shifted so each shows alone somewhere. Declaration order must
    not matter: the test runs both orders."""
    near, far = triangle(0.0, RED, "near"), triangle(-1.0, BLUE, "far", shift=0.8)
    world, image = render([near, far] if near_first else [far, near])
    red = (image[..., 0] > 150) & (image[..., 2] < 60)
    blue = (image[..., 2] > 150) & (image[..., 0] < 60)
    assert red.sum() > 100 and blue.sum() > 50
    # Where the red triangle projects, no blue shows through it.
    pixels, _ = world.scene.camera.project(near.positions, SIZE, SIZE)
    centre = pixels.mean(axis=0).astype(int)
    assert red[centre[1], centre[0]]
    inside = np.zeros_like(red)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    a, b, c = pixels
    def edge(p, q):
        return (q[0] - p[0]) * (yy - p[1]) - (q[1] - p[1]) * (xx - p[0])
    w = np.stack([edge(b, c), edge(c, a), edge(a, b)])
    inside = (np.sign(w) == np.sign(w.sum(axis=0))).all(axis=0)
    # Away from the anti-aliased edges every pixel inside the near triangle is red.
    interior = inside & np.roll(inside, 2, 0) & np.roll(inside, -2, 0) & np.roll(inside, 2, 1) & np.roll(inside, -2, 1)
    assert red[interior].all() and not blue[inside].any()


def test_edges_are_antialiased():
    _world, image = render([triangle(0.0, RED, "only")])
    levels = np.unique(image[..., 0])
    # Supersampling gives edge pixels partial coverage: intermediate levels exist.
    assert len(levels) > 4


def test_sprites_behind_geometry_are_hidden():
    """A bright sprite at z = -1 behind the red triangle at z = 0 is hidden where
    the triangle covers it; the same sprite in front at z = 1 shows."""
    def glow(z):
        kind = ParticleKind("glow", color=(0.0, 4.0, 0.0), size=0.3, look=Sprite(fade=0.0))
        return kind, Emitter("glow", shape=Point((0.0, -0.3, z)), bursts=(Burst(0.0, 1),))
    kind, emitter = glow(-1.0)
    _w, behind = render([triangle(0.0, RED, "wall")], [kind], [emitter])
    kind, emitter = glow(1.0)
    _w, front = render([triangle(0.0, RED, "wall")], [kind], [emitter])
    centre = (SIZE // 2 + 4, SIZE // 2)
    assert behind[centre[0], centre[1], 1] < 30
    assert front[centre[0], centre[1], 1] > 150


def test_ball_prop_is_drawn_with_its_projected_radius():
    _w, image = render([], kinds=[ParticleKind("unused")], props=[Ball((0.0, 0.0, 0.0), 1.0, Solid((0.0, 1.0, 0.0)))])
    green = image[..., 1] > 100
    # A ball of radius 1 at distance 5 subtends asin(1/5); focal = 32 / tan(30 deg).
    focal = 32 / np.tan(np.radians(30))
    radius_px = focal * np.tan(np.arcsin(1 / 5))
    assert abs(np.sqrt(green.sum() / np.pi) - radius_px) < 1.0


def test_floor_is_not_rasterised_and_each_pixel_is_the_ray_plane_closed_form():
    """The floor costs no visibility samples: each pixel's ray meets its plane in the shade pass.

    A checkered floor alone, seen from above at a slant, in NumPy: the ray
    through each pixel's centre hits y = height at view depth t = (height −
    eye.y) / ray.y; the pixel is lit by the constant factor ambient + (1 −
    ambient) · max(light.y, 0) · intensity, faded by exp(−(|ground − eye| /
    extent)²), and its coverage is that fade. Where the pixel's footprint lies
    well inside one square the albedo is that square's colour; elsewhere it is
    a mix of the two.
    """
    width, height = 64, 48
    colors = ((0.8, 0.5, 0.2), (0.1, 0.2, 0.6))
    floor = Floor(height=-1.0, pattern=Checker(colors, (2, 2)), tile=6.0, extent=9.0)
    light = Light(direction=(0.3, 1.0, 0.2), intensity=0.9, ambient=0.3)
    scene = Scene(name="floor", description="", kinds=(ParticleKind("unused"),), emitters=(), capacity=8,
                  gravity=(0.0, 0.0, 0.0), floor=floor, light=light,
                  camera=Camera(position=(0.4, 1.5, 5.0), look_at=(0.0, -0.5, 0.0), fov=60.0))
    world = engine.build(scene, width, height)
    world.step()
    world.render()
    g = world.geometry
    assert (g.visibility.to_numpy() == np.uint64(EMPTY)).all(), "the floor is back in the visibility buffer"

    basis = scene.camera.basis(width, height)
    eye, right, up, forward = (np.asarray(basis[k], np.float64) for k in ("eye", "right", "up", "forward"))
    focal = basis["focal"]
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)

    def ground_at(x, y):
        ray = (forward + right * ((x - 0.5 * width) / focal)[..., None]
               - up * ((y - 0.5 * height) / focal)[..., None])
        t = (floor.height - eye[1]) / ray[..., 1]
        return eye + ray * t[..., None], t

    centre, t = ground_at(xx + 0.5, yy + 0.5)
    hit = t > 0.0
    fade = np.where(hit, np.exp(-(np.linalg.norm(centre - eye, axis=-1) / floor.extent) ** 2), 0.0)
    direction = np.asarray(light.direction)
    factor = light.ambient + (1.0 - light.ambient) * max(direction[1], 0.0) * light.intensity

    squares = []
    # The shader filters over the bounding box of its linearised footprint: a
    # square twice the pixel's side, all in one square, holds that box.
    for dy in (-0.5, 1.5):
        for dx in (-0.5, 1.5):
            corner, corner_t = ground_at(xx + dx, yy + dy)
            squares.append(np.where(corner_t[..., None] > 0.0, np.floor(corner[..., [0, 2]] / floor.tile * 2), np.nan))
    squares = np.stack(squares)
    inside_one = hit & (squares == squares[0]).all(axis=(0, 3))
    parity = np.floor(centre[..., [0, 2]] / floor.tile * 2).sum(axis=-1) % 2
    albedo = np.where((parity == 0)[..., None], colors[0], colors[1])
    expected = albedo * (factor * fade)[..., None]

    color = g.framebuffer.geometry_color.to_numpy()
    coverage = g.framebuffer.geometry_coverage.to_numpy()
    assert inside_one.sum() > 0.3 * width * height and (~inside_one & hit).sum() > 50
    # float32 against float64, with fast math, and a tabulated fade (interpolation
    # error under 7.7e-6): 2e-5 is about a 200th of an 8-bit level.
    np.testing.assert_allclose(coverage, fade, atol=2e-5)
    np.testing.assert_allclose(color[inside_one], expected[inside_one], atol=2e-5)
    # Across an edge the box filter mixes the two colours: each channel between them.
    lo = np.minimum(*colors) * (factor * fade)[..., None] - 2e-5
    hi = np.maximum(*colors) * (factor * fade)[..., None] + 2e-5
    assert ((color >= lo) & (color <= hi)).all()


def _sheet_scene(nodes, camera):
    """A pinned flat n × n sheet, 2 m wide, facing the camera at z = 5, with a fine checker."""
    sheet = engine.cloth_grid("sheet", origin=(-1.0, -1.0, 0.0), width_axis=(2.0, 0.0, 0.0),
                              height_axis=(0.0, 2.0, 0.0), nx=nodes, ny=nodes, mass=1.0,
                              structural=engine.SpringLayer(stiffness=10.0), pins=(Pin(tuple(range(nodes * nodes))),),
                              look=Surface(Checker((RED, BLUE), (8, 8))), name="sheet")
    return Scene(name="sheet", description="", kinds=(ParticleKind("sheet", look=Hidden()),), emitters=(),
                 networks=(sheet,), capacity=nodes * nodes, gravity=(0.0, 0.0, 0.0), camera=camera,
                 light=Light(direction=(0.0, 0.0, 1.0), ambient=1.0))


def test_interior_pixels_are_shaded_once_and_edges_per_sample():
    """A pixel that one smooth surface covers is shaded once; only the outline and the grid's corners supersample.

    The sheet projects to a square of side w ≈ 44 px (2 m at 5 m, focal 32 / tan 30°),
    whose w² ≈ 1900 pixels would each cost 4 shadings if shaded per sample. A pixel
    may be supersampled only where the outline crosses it (at most 4 (w + 2) pixels:
    two rows and columns of pixels touch each side) or where triangles meeting only
    at a grid node share it (up to the 4 pixels around each of the n² nodes, and
    those near the outline are already counted). Everything else must be shaded
    exactly once, and no pixel more often than it has samples.
    """
    nodes = 5
    camera = Camera(position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=60.0)
    scene = _sheet_scene(nodes, camera)
    world = engine.build(scene, SIZE, SIZE)
    world.step()
    world.render()
    layer = world.framebuffer.geometry_color.to_numpy()
    counting = GeometryRenderer(world.pool, scene.networks, world.network_stage.offsets, scene.light,
                                world.framebuffer, count_shading=True)
    counting.draw(camera.view(SIZE, SIZE))
    shadings = counting.pixel_shadings.to_numpy()
    assert (world.framebuffer.geometry_color.to_numpy() == layer).all(), "counting changed what is drawn"
    side = 2.0 * (SIZE / 2 / np.tan(np.radians(30))) / 5.0
    covered = (shadings > 0).sum()
    assert abs(covered - side ** 2) < 4 * (side + 2)  # the square, to within its outline
    supersampled = (shadings > 1).sum()
    assert supersampled <= 4 * (side + 2) + 4 * nodes ** 2, supersampled
    assert (shadings == 1).sum() >= covered - supersampled and shadings.max() <= 4


def test_a_moved_view_leaves_no_stale_samples():
    """The visibility buffer is never cleared by a pass of its own: shading resets what it reads.

    After a frame from one camera, a frame from another must equal that second
    camera's frame in a fresh world (a key left over would show the sheet where
    it no longer is), and the buffer is empty between frames.
    """
    near = Camera(position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=60.0)
    aside = Camera(position=(3.0, 1.0, 5.0), look_at=(0.5, 0.0, 0.0), fov=40.0)
    world = engine.build(_sheet_scene(5, near), SIZE, SIZE)
    world.step()
    world.render()
    moved = world.render(camera=aside)
    assert (world.geometry.visibility.to_numpy() == np.uint64(EMPTY)).all()
    fresh = engine.build(_sheet_scene(5, aside), SIZE, SIZE)
    fresh.step()
    assert (fresh.render() == moved).all()
