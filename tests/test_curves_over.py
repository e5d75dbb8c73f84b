"""Curves keyed on a particle's speed, height or age in seconds, not only its normalised age."""

import numpy as np
import pytest

import engine
from engine import Burst, Curve, Emitter, Gradient, ParticleKind, Point, Scene, Sprite, Uniform
from engine.errors import EmberError
from engine.render.drawn import DrawnLooks


def drawn(look, velocity, lifespan=None):
    """The drawn colour, opacity and radius of 500 particles of ``look`` after one frame, with their
    speed, height and age."""
    kind = ParticleKind("p", size=0.1, color=(1.0, 1.0, 1.0), look=look, lifespan=lifespan)
    scene = Scene(name="keyed", description="", kinds=(kind,), capacity=600, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("p", shape=Point(), velocity=velocity, bursts=(Burst(0.0, 500),)),))
    world = engine.build(scene, 32, 18, seed=2)
    world.step()
    live = world.pool.live_mask()
    color, opacity, radius = (a[live] for a in DrawnLooks(world.appearance).read())
    x, v = world.pool.position.to_numpy()[live], world.pool.velocity.to_numpy()[live]
    age = world.pool.age.to_numpy()[live] if world.pool.age is not None else None
    return color, opacity, radius, np.linalg.norm(v, axis=1), x[:, 1], age


def test_size_over_speed_follows_its_keys_and_holds_beyond_them():
    look = Sprite(fade=0.0, size_over_life=Curve(((1.0, 1.0), (4.0, 3.0)), "linear", over="speed"))
    _, _, radius, speed, _, _ = drawn(look, Uniform((0.0, 0.0, 0.0), (4.0, 4.0, 0.0)))
    assert speed.min() < 1.0 and speed.max() > 4.0, "speeds on both sides of the keys"
    expected = 0.1 * np.interp(speed, [1.0, 4.0], [1.0, 3.0])
    # A linear curve's table is exact at its 257 samples and linear between them: float32 rounding only.
    np.testing.assert_allclose(radius, expected, rtol=1e-5)


def test_colour_over_height_and_opacity_over_age_in_seconds():
    colour = Gradient(((0.0, (1.0, 0.0, 0.0)), (0.05, (0.0, 0.0, 1.0))), "linear", over="height")
    fading = Curve(((0.0, 1.0), (0.05, 0.0)), "linear", over="age")
    look = Sprite(fade=0.0, color_over_life=colour, opacity_over_life=fading)
    # No lifespan: curves over the height and the age in seconds need none.
    color, opacity, _, _, height, age = drawn(look, Uniform((0.0, -3.0, 0.0), (0.0, 3.0, 0.0)))
    assert age is not None and height.min() < 0.0 < 0.05 < height.max()  # heights either side of the keys
    blue = np.clip(height / 0.05, 0.0, 1.0)
    np.testing.assert_allclose(color[:, 2], blue, atol=1e-5)
    np.testing.assert_allclose(color[:, 0], 1.0 - blue, atol=1e-5)
    np.testing.assert_allclose(opacity, np.clip(1.0 - age / 0.05, 0.0, 1.0), atol=1e-5)  # a frame old: 1/3


def test_a_curve_over_an_unknown_input_is_refused():
    with pytest.raises(EmberError, match="Curve.over must be one of life, age, speed, height, got 'sped'; "
                                         "did you mean 'speed'?"):
        Curve(((0.0, 1.0), (1.0, 2.0)), over="sped")
    with pytest.raises(EmberError, match="Curve key age must be in"):
        Curve(((0.0, 1.0), (3.0, 2.0)))  # over life, keys are normalised ages


def test_noise_wobbles_each_particle_its_own_way_within_its_amplitude_and_smoothly():
    """Opacity noise of amplitude 0.4 at 3 Hz on 500 particles born together: every factor lies in
    [0.6, 1.4]; they differ between particles; their mean is 1 (value noise of uniform knots in [-1, 1]
    has mean 0 and a standard deviation under 0.58: five standard errors of 500 draws, 0.4 · 0.13); a
    frame later (1/30 s) none has moved more than the noise's steepest slope allows, 3 · A · f · dt; and
    the same scene gives the same wobble."""
    noise = engine.Noise(amplitude=0.4, frequency=3.0, seed=7)
    look = Sprite(fade=0.0, opacity_noise=noise, size_noise=engine.Noise(amplitude=0.2, frequency=1.0))
    kind = ParticleKind("p", size=0.1, color=(1.0, 1.0, 1.0), look=look)
    scene = Scene(name="wobble", description="", kinds=(kind,), capacity=600, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("p", shape=Point(), bursts=(Burst(0.0, 500),)),))
    world = engine.build(scene, 32, 18, seed=2)
    for _ in range(10):
        world.step()
    live = world.pool.live_mask()
    _, before, radius = (a[live] for a in DrawnLooks(world.appearance).read())
    assert before.min() >= 0.6 - 1e-6 and before.max() <= 1.4 + 1e-6
    assert np.unique(np.round(before, 5)).size > 400
    assert abs(before.mean() - 1.0) < 5 * 0.4 * 0.58 / np.sqrt(500)
    assert radius.min() >= 0.1 * 0.8 - 1e-6 and radius.max() <= 0.1 * 1.2 + 1e-6
    world.step()
    _, after, _ = (a[live] for a in DrawnLooks(world.appearance).read())
    assert np.abs(after - before).max() <= 3.0 * 0.4 * 3.0 / 30.0 + 1e-6
    again = engine.build(scene, 32, 18, seed=2)
    for _ in range(11):
        again.step()
    np.testing.assert_array_equal(DrawnLooks(again.appearance).read()[1][live], after)
