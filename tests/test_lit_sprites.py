"""Lit translucent sprites: a puff shaded by the scene's light as the ball of medium it stands for."""

import dataclasses

import numpy as np
import pytest

import engine
from engine import Burst, Camera, Emitter, Light, ParticleKind, Point, Scene, Sprite
from engine.errors import EmberError

SIZE = 64


def puff(lit: bool, light: Light) -> np.ndarray:
    """One white soft sprite, 0.8 m across, filling the middle of the frame; its linear light."""
    kind = ParticleKind("puff", color=(0.8, 0.8, 0.8), size=0.4,
                        look=Sprite(shape="soft", blend="over", fade=0.0, lit=lit))
    scene = Scene(name="puff", description="", kinds=(kind,), capacity=4, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("puff", shape=Point(), bursts=(Burst(0.0, 1),)),),
                  camera=Camera(position=(0.0, 0.0, 2.0), look_at=(0.0, 0.0, 0.0), fov=40.0), light=light)
    world = engine.build(scene, SIZE, SIZE)
    world.step()
    return world.render_linear().rgba[..., :3].mean(axis=2)


@pytest.fixture(scope="module")
def images():
    side = Light(direction=(1.0, 0.0, 0.0), intensity=1.0, ambient=0.2)
    return {"unlit": puff(False, side), "side": puff(True, side),
            "no light": puff(True, dataclasses.replace(side, ambient=1.0)),
            "front": puff(True, Light(direction=(0.0, 0.0, 1.0), intensity=1.0, ambient=0.2))}


def test_an_ambient_only_light_leaves_the_sprite_as_unlit(images):
    # ambient 1: the shade is exactly 1, so the premultiplied colour is the same number.
    np.testing.assert_array_equal(images["no light"], images["unlit"])


def test_the_side_toward_the_light_is_brighter_and_the_far_side_keeps_the_ambient_share(images):
    unlit, side = images["unlit"], images["side"]
    half = SIZE // 2
    assert np.allclose(unlit[:, :half], unlit[:, half:][:, ::-1], atol=1e-6), "the unlit puff is symmetric"
    lit_right, lit_left = side[:, half:].sum(), side[:, :half].sum()
    assert lit_right > 1.5 * lit_left
    # Nowhere brighter than fully lit, nowhere darker than the ambient share of the unlit light.
    assert (side <= unlit + 1e-6).all() and (side >= 0.2 * unlit - 1e-6).all()
    # The light wraps: at the middle the normal faces the camera, square to the light, where a solid
    # would get the ambient share alone; wrapped, 0.2 + 0.8 · (0 + 0.5) / 1.5 = 0.467 of the unlit light.
    # The two pixels either side of the middle are half a pixel off it each way, and the shade is linear
    # in the normal's x there: their mean is the middle's, to float32 rounding.
    middle = SIZE // 2
    ratio = side[middle, middle - 1:middle + 1] / unlit[middle, middle - 1:middle + 1]
    assert ratio.mean() == pytest.approx(0.2 + 0.8 * 0.5 / 1.5, abs=1e-4)


def test_a_light_behind_the_camera_lights_the_middle_most(images):
    front, unlit = images["front"], images["unlit"]
    ratio = front / np.maximum(unlit, 1e-9)
    middle, rim = SIZE // 2, SIZE // 2 + SIZE // 6
    # Facing the light: 1, less the tilt of the normal where the pixel samples the sphere (the puff, 16 px
    # in radius, goes to the half-resolution layer, whose pixel centres lie a pixel off the middle:
    # n · l = 0.998, a shade of 0.998).
    assert ratio[middle, middle] == pytest.approx(1.0, abs=0.005)
    assert ratio[middle, rim] < ratio[middle, middle] - 0.05


def test_lit_is_for_translucent_sprites():
    with pytest.raises(EmberError, match="Sprite.lit shades translucent sprites"):
        Sprite(lit=True)


def shadowing(self_shadow: float = 1.5):
    """A big lit puff (radius 0.6 m) 1.5 m above a small one, with the light straight above, and a
    second small one aside; the transmittance of each, by its kind and x [m]."""
    big = ParticleKind("big", color=(1.0, 1.0, 1.0), size=0.6,
                       look=Sprite(shape="soft", blend="over", fade=0.0, lit=True, self_shadow=self_shadow))
    small = ParticleKind("small", color=(1.0, 1.0, 1.0), size=0.05,
                         look=Sprite(shape="soft", blend="over", fade=0.0, lit=True, self_shadow=self_shadow))
    scene = Scene(name="shadow", description="", kinds=(big, small), capacity=8, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("big", shape=Point((0.0, 1.5, 0.0)), bursts=(Burst(0.0, 1),)),
                            Emitter("small", shape=Point((0.0, 0.0, 0.0)), bursts=(Burst(0.0, 1),)),
                            Emitter("small", shape=Point((2.0, 0.0, 0.0)), bursts=(Burst(0.0, 1),))),
                  light=Light(direction=(0.0, 1.0, 0.0), ambient=0.2),
                  camera=Camera(position=(0.0, 0.5, 6.0), look_at=(0.0, 0.5, 0.0)))
    world = engine.build(scene, SIZE, SIZE)
    world.step()
    world.render()
    live = world.pool.live_mask()
    transmitted = world.translucent.shadow.transmittance.to_numpy()[live]
    return dict(zip(zip(world.pool.kind.to_numpy()[live], np.round(world.pool.position.to_numpy()[live, 0], 3)),
                    transmitted))


def test_a_puff_in_the_way_of_the_light_shadows_the_one_behind_it_by_beer_lambert():
    """The small puff under the big one gets exp(−τ₀) of the light: the chord through the big puff's
    middle is its diameter, σ = τ₀ / 2r times 2r. The grid's cells are under a sixth of the big puff's
    width, and its own cells are left out of each puff's march; 3 % covers the chord's discretisation.
    Nothing is in the way of the big puff or of the small one aside: all their light reaches them."""
    shares = shadowing(1.5)
    assert shares[1, 0.0] == pytest.approx(np.exp(-1.5), rel=0.03)
    assert shares[0, 0.0] == 1.0 and shares[1, 2.0] == 1.0
    assert shadowing(3.0)[1, 0.0] == pytest.approx(np.exp(-3.0), rel=0.06)


def test_self_shadow_needs_lit():
    with pytest.raises(EmberError, match="self_shadow dims the scene's light on a lit sprite: give it lit=True"):
        Sprite(blend="over", self_shadow=1.0)
