"""Particle light: particles of some kinds light the floor and the props around them."""

import math

import numpy as np
import pytest

import engine
from engine import (
    Box,
    Burst,
    Camera,
    EmberError,
    Emitter,
    Floor,
    Hidden,
    Light,
    ParticleKind,
    ParticleLight,
    Point,
    Scene,
    Solid,
)
from engine.build.memory import estimate_bytes

SIZE = 96
HEIGHT_ABOVE = 0.3  # m: the glowing particle over the floor
ALBEDO = (0.5, 0.4, 0.3)


def glow_scene(particle_light, props=()):
    """One still, glowing particle (drawn hidden) 0.3 m over a plain floor, seen from straight above."""
    glow = ParticleKind("glow", color=(2.0, 1.0, 0.5), look=engine.Sprite(fade=0.0, intensity=1.0, shrink=0.0),
                        size=1e-4)
    return Scene(name="glow", description="", kinds=(glow, ParticleKind("unused", look=Hidden())), capacity=4,
                 gravity=(0.0, 0.0, 0.0),
                 emitters=(Emitter("glow", shape=Point((0.1, HEIGHT_ABOVE, -0.05)), bursts=(Burst(0.0, 1),)),),
                 floor=Floor(pattern=Solid(ALBEDO), extent=1e4), props=tuple(props),
                 light=Light(direction=(0.0, 1.0, 0.0), intensity=0.0, ambient=0.2),
                 camera=Camera(position=(0.0, 4.0, 0.0), look_at=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=40.0),
                 particle_light=particle_light)


def linear(scene, frames=2):
    world = engine.build(scene, SIZE, SIZE)
    for _ in range(frames):
        world.step()
    return world.render_linear().rgba[..., :3]


def test_a_particle_lights_the_floor_by_the_inverse_square_law_within_its_reach():
    """Seen from straight above, pixel (r, c)'s centre looks at the floor point 4 m · (offsets / focal); the
    particle's light there is I · cos / (d² + ε²) · (1 − d²/reach²)², I its colour times the intensity,
    cos = n · l through the softened distance. The difference from the same frame without the light is
    that times the albedo."""
    spec = ParticleLight(kinds=("glow",), intensity=0.05, reach=0.5, low=(-1.0, -0.2, -1.0), high=(1.0, 1.0, 1.0))
    lit, unlit = linear(glow_scene(spec)), linear(glow_scene(None))
    focal = (SIZE / 2) / math.tan(math.radians(20.0))
    offsets = (np.arange(SIZE) + 0.5 - SIZE / 2) / focal * 4.0
    gz, gx = np.meshgrid(offsets, offsets, indexing="ij")  # image rows run along +z (up is -z)
    d = np.stack([0.1 - gx, np.full_like(gx, HEIGHT_ABOVE), -0.05 - gz], axis=-1)
    distance2 = (d ** 2).sum(axis=-1)
    soft2 = distance2 + (0.1 * spec.reach) ** 2
    window = np.where(distance2 < spec.reach ** 2, (1.0 - distance2 / spec.reach ** 2) ** 2, 0.0)
    strength = window * d[..., 1] / np.sqrt(soft2) / soft2
    expected = strength[..., None] * np.array(ALBEDO) * np.array((2.0, 1.0, 0.5)) * spec.intensity
    # Tolerances: the light is summed in fixed point (1/4096) and the light's position in 1/1024 of a
    # 0.5 m cell (0.5 mm: 0.3 % of the irradiance at 0.3 m); the float32 shading adds 1e-6.
    np.testing.assert_allclose(lit - unlit, expected, rtol=1e-2, atol=1e-5)
    assert (expected > 0).sum() > 200 and (window == 0).sum() > 200  # both inside and past the reach


def test_a_prop_is_lit_from_the_side_that_faces_the_particle():
    """A box beside the particle: its top, which the particle is above, gains light; the floor under the
    box gains none where the box hides it (the top face is what the pixel shows)."""
    spec = ParticleLight(kinds=("glow",), intensity=0.05, reach=0.6, low=(-1.0, -0.2, -1.0), high=(1.0, 1.0, 1.0))
    block = Box((0.15, 0.0, -0.3), (0.6, 0.2, 0.2), Solid(ALBEDO))
    lit, unlit = linear(glow_scene(spec, [block])), linear(glow_scene(None, [block]))
    focal = (SIZE / 2) / math.tan(math.radians(20.0))
    column = int(SIZE / 2 + 0.3 / 3.8 * focal)  # x = 0.3 m on the box's top (y = 0.2: 3.8 m from the eye)
    row = int(SIZE / 2 + (-0.05) / 3.8 * focal)
    assert (lit - unlit)[row, column].min() > 1e-3


def test_the_grid_is_in_the_memory_estimate_and_refusals_are_one_line():
    spec = ParticleLight(kinds=("glow",), reach=0.25)
    assert estimate_bytes(glow_scene(spec), 64, 64) - estimate_bytes(glow_scene(None), 64, 64) == \
        sum(s.element_bytes * math.prod(shape if isinstance(shape, tuple) else (shape,)) for s, shape in spec.layout())
    for make, message in (
        (lambda: glow_scene(ParticleLight(kinds=("glows",))), "particle_light refers to unknown particle kind 'glows'"),
        (lambda: ParticleLight(kinds=("glow",), reach=0.01), "at most 96 a side"),
        (lambda: ParticleLight(kinds=()), "must name at least one particle kind"),
    ):
        with pytest.raises(EmberError, match=message) as error:
            make()
        assert "\n" not in str(error.value)
    kind = ParticleKind("glow")
    with pytest.raises(EmberError, match="lights the floor and the props, and the scene has neither"):
        Scene(name="s", description="", kinds=(kind,), emitters=(), particle_light=ParticleLight(kinds=("glow",)))
