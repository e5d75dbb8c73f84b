"""The sprite rasterizer: projection, size, energy, and determinism of the additive buffer."""

import numpy as np
import pytest

import engine
from engine import Burst, Camera, Dot, Emitter, ParticleKind, Point, Scene, Sprite
from engine.render.framebuffer import FIXED_ONE
from engine.render.textures import PROCEDURAL_SHAPES, TEXTURE_SIZE, procedural_alpha, support_radius

SIZE = 96


def one_particle(position, look, size=0.2, color=(1.0, 1.0, 1.0), exposure=1.0):
    kind = ParticleKind("p", color=color, size=size, look=look)
    scene = Scene(name="single", description="", kinds=(kind,),
                  emitters=(Emitter("p", shape=Point(position), bursts=(Burst(0.0, 1),)),),
                  capacity=4, gravity=(0.0, 0.0, 0.0), exposure=exposure,
                  camera=Camera(position=(0.0, 0.0, 10.0), look_at=(0.0, 0.0, 0.0), fov=40.0))
    world = engine.build(scene, SIZE, SIZE)
    world.step()
    return world, world.render().astype(float)


@pytest.mark.parametrize("position", [(0.0, 0.0, 0.0), (1.3, -0.7, 0.0), (-0.5, 0.9, 2.5)])
def test_a_sprite_lands_at_its_projected_pixel_with_its_projected_radius(position):
    radius = 0.3
    world, image = one_particle(position, Sprite(fade=0.0), size=radius)
    pixels, depth = world.scene.camera.project(np.array([position]), SIZE, SIZE)
    (px, py), depth = pixels[0], depth[0]
    luma = image.mean(axis=2)
    lit = luma > 0
    ys, xs = np.nonzero(lit)
    weights = luma[lit]
    # The footprint is symmetric about the projected centre (to a tenth of a pixel)...
    assert np.average(xs + 0.5, weights=weights) == pytest.approx(px, abs=0.1)
    assert np.average(ys + 0.5, weights=weights) == pytest.approx(py, abs=0.1)
    # ...and reaches out to the projected radius r focal / z (pixel centres strictly inside).
    focal = world.scene.camera.basis(SIZE, SIZE)["focal"]
    expected = radius * focal / depth
    reach = np.sqrt(((xs + 0.5 - px) ** 2 + (ys + 0.5 - py) ** 2).max())
    assert expected - 1.0 <= reach <= expected


def accumulated_light(world) -> np.ndarray:
    """The linear light the sprites add, before tone mapping: (H, W, 3)."""
    world.framebuffer.clear()
    world.sprites.draw(world.scene.camera.view(SIZE, SIZE))
    return world.framebuffer.accum.to_numpy() / FIXED_ONE


def test_tiny_sprites_and_dots_keep_their_light():
    """Below a pixel a sprite is widened and dimmed by (r / 1 px)^2, and a dot is
    split bilinearly, so moving either by a fraction of a pixel keeps its total
    light, to the fixed-point rounding of the footprint's pixels: at most 16
    pixels x 3 channels x half a unit of 1 / 16384, 1.5e-3 absolute, under
    1e-3 of the light these particles carry (2.7 and 30 units; a dot stays
    under the per-pixel cap of 16)."""
    for look, size in ((Sprite(fade=0.0, intensity=50.0), 0.01), (Dot(fade=0.0, intensity=10.0), 0.01)):
        totals = []
        for shift in np.linspace(0.0, 0.05, 6):
            world, _image = one_particle((shift, 0.0, 0.0), look, size=size)
            totals.append(accumulated_light(world).sum())
        assert np.ptp(totals) / np.mean(totals) < 1e-3, type(look).__name__


def test_particles_behind_the_camera_are_not_drawn():
    _w, image = one_particle((0.0, 0.0, 11.0), Sprite(fade=0.0))
    assert image.max() <= 1.0


def test_a_streak_runs_from_the_last_position_to_the_current_one():
    """A particle at 30 m/s sideways: after one frame (1/30 s) its streak covers
    the projected segment between its start and end, and nothing far off it."""
    from engine import Streak

    kind = ParticleKind("p", color=(1.0, 1.0, 1.0), size=0.02, look=Streak(fade=0.0, intensity=2.0))
    scene = Scene(name="streak", description="", kinds=(kind,), capacity=4, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("p", shape=Point((-0.5, 0.0, 0.0)), velocity=(30.0, 0.0, 0.0),
                                    bursts=(Burst(0.0, 1),)),),
                  camera=Camera(position=(0.0, 0.0, 10.0), look_at=(0.0, 0.0, 0.0), fov=40.0))
    world = engine.build(scene, SIZE, SIZE)
    world.step()
    world.step()  # the second frame's streak spans the whole frame's motion
    light = accumulated_light(world).sum(axis=2)
    start = world.pool.previous_position.to_numpy()[0]
    end = world.pool.position.to_numpy()[0]
    assert end[0] - start[0] == pytest.approx(1.0, rel=1e-4)
    (a, b), _depth = world.scene.camera.project(np.array([start, end]), SIZE, SIZE)
    ys, xs = np.nonzero(light > 0)
    assert xs.min() <= a[0] and xs.max() + 1 >= b[0], "covers the segment end to end"
    assert np.abs(ys + 0.5 - a[1]).max() <= 1.5, "and stays on it: width 1 px plus the anti-aliased edge"


@pytest.mark.parametrize("shape", PROCEDURAL_SHAPES)
def test_a_round_shape_is_zero_past_its_support_at_any_angle(shape):
    # The passes leave out the pixels past support_radius, so a bilinear sample there (as
    # Appearance._texel reads the layer: texel centres at (i + 0.5) / S · 2 − 1) must be exactly 0;
    # from 1 radius on, coverage's disc test zeroes every round shape.
    support = support_radius(shape)
    assert 0.5 < support <= 1.0
    if shape == "soft":  # drawn analytically, (1 − d²)², which vanishes at d = 1
        assert support == 1.0
        return
    alpha = procedural_alpha(shape).astype(np.float64)
    angle = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)
    distances = [d for d in (support * (1.0 + 1e-6), 0.5 * (support + 1.0), 1.0 - 1e-6) if support < d < 1.0]
    assert distances or support == 1.0
    for d in distances:
        u, v = d * np.cos(angle), d * np.sin(angle)
        tx, ty = (u + 1.0) * 0.5 * TEXTURE_SIZE - 0.5, (1.0 - v) * 0.5 * TEXTURE_SIZE - 0.5
        x0, y0 = np.floor(tx).astype(int), np.floor(ty).astype(int)
        total = np.zeros_like(u)
        for dy in (0, 1):
            for dx in (0, 1):
                x, y = np.clip(x0 + dx, 0, TEXTURE_SIZE - 1), np.clip(y0 + dy, 0, TEXTURE_SIZE - 1)
                total += alpha[y, x]
        assert total.max() == 0.0, f"{shape} at {d:.4f} radii"
