"""Big soft translucent sprites drawn at reduced resolution agree with the full-resolution composite."""

import numpy as np
import pytest

import engine
from engine import Burst, Camera, Curve, Emitter, ParticleKind, Points, Scene, Sprite
from engine.render import translucent

WIDTH, HEIGHT = 256, 160
CAMERA = Camera(position=(0.0, 0.0, 10.0), look_at=(0.0, 0.0, 0.0), fov=40.0)


def layer_of(kinds_points, monkeypatch, reduced: bool, **extra) -> tuple[np.ndarray, object]:
    """(H, W, 4) translucent layer after one step, and the world, with the reduced layers on or off."""
    with monkeypatch.context() as patch:
        if not reduced:
            patch.setattr(translucent, "HALF_FROM", float("inf"))
            patch.setattr(translucent, "QUARTER_FROM", float("inf"))
        kinds = tuple(k for k, _ in kinds_points)
        emitters = tuple(Emitter(k.name, shape=Points(tuple(p)), bursts=(Burst(0.0, len(p)),)) for k, p in kinds_points)
        scene = Scene(name="reduced", description="", kinds=kinds, emitters=emitters, capacity=64,
                      gravity=(0.0, 0.0, 0.0), camera=CAMERA, **extra)
        world = engine.build(scene, WIDTH, HEIGHT)
    world.step()
    world.translucent.draw(world.scene.camera.view(WIDTH, HEIGHT))
    layer = world.framebuffer.over.to_numpy()
    world.render()
    return layer, world


def soft_kind(name, size, color, shape="soft"):
    return ParticleKind(name, size=size, color=color,
                        look=Sprite(fade=0.0, blend="over", shape=shape, opacity_over_life=Curve(0.5)))


def test_big_soft_sprites_at_reduced_resolution_match_the_full_resolution_composite(monkeypatch):
    # focal = 80 / tan 20° = 220 px: radius 1.0 m at 10 m is 22 px (half), 2.5 m is 55 px (quarter).
    kinds_points = [(soft_kind("half", 1.0, (0.9, 0.4, 0.2)), [(-1.5, 0.3, 1.0), (0.6, -0.4, 0.5)]),
                    (soft_kind("quarter", 2.5, (0.3, 0.5, 0.9)), [(0.2, 0.1, -3.0)])]
    full, world_full = layer_of(kinds_points, monkeypatch, reduced=False)
    reduced, world = layer_of(kinds_points, monkeypatch, reduced=True)
    assert not world_full.translucent.reduces and world.translucent.reduces
    # Both layers are covered well: the comparison is not of empty images.
    assert (1.0 - full[..., 3]).max() > 0.6
    alpha_error = np.abs(full[..., 3] - reduced[..., 3])
    color_error = np.abs(full[..., :3] - reduced[..., :3])
    # Bilinear reconstruction of the kernel (1 − d²)² of radius r [px] from samples h px apart errs by at
    # most h²/8 · max|f''| = h²/8 · 4 α / r² (Taylor's bound; α = 0.5 the opacity): 0.0052 for the half
    # layer (h = 2, r = 22), 0.0026 for the quarter one (h = 4, r = 55). Up to three sprites overlap and the
    # upsampling blends the layers' orders near equal mean depths, so 0.02 bounds every pixel and 0.002 the mean.
    assert alpha_error.max() < 0.02
    assert color_error.max() < 0.02
    assert alpha_error.mean() < 2e-3


@pytest.mark.parametrize("shape, size", [("star", 1.5), ("soft", 0.3), ("smoke", 0.3)])
def test_sharp_or_small_sprites_stay_at_full_resolution(monkeypatch, shape, size):
    """A star (sharp detail) of any size and soft sprites under HALF_FROM px take the full-resolution
    path: the layer is bit-identical to the one the pass makes with the reduced layers switched off."""
    big_soft = soft_kind("other", 2.5, (0.3, 0.5, 0.9))  # keeps the reduced layers allocated in both builds
    kinds_points = [(soft_kind("tested", size, (0.9, 0.4, 0.2), shape), [(-1.0, 0.2, 2.0), (1.2, -0.3, 1.5)]),
                    (big_soft, [(0.0, 0.0, -60.0)])]  # 2.5 m at 70 m: 8 px, itself at full resolution
    full, _ = layer_of(kinds_points, monkeypatch, reduced=False)
    reduced, world = layer_of(kinds_points, monkeypatch, reduced=True)
    assert world.translucent.reduces
    assert (1.0 - full[..., 3]).max() > 0.1
    assert np.array_equal(full, reduced)


def test_reduced_sprites_do_not_bleed_over_the_edge_of_an_opaque_object(monkeypatch):
    """A big puff behind a ball: pixels on the ball hold no smoke, as at full resolution."""
    ball = engine.Ball(center=(0.0, 0.0, 2.0), radius=1.2)
    kinds_points = [(soft_kind("puff", 3.0, (0.9, 0.9, 0.9)), [(0.0, 0.0, -2.0)])]
    full, _ = layer_of(kinds_points, monkeypatch, reduced=False, props=(ball,))
    reduced, world = layer_of(kinds_points, monkeypatch, reduced=True, props=(ball,))
    on_ball = world.framebuffer.geometry_coverage.to_numpy() > 0.999
    assert on_ball.sum() > 1000
    assert np.all(reduced[on_ball, 3] == 1.0) and np.all(full[on_ball, 3] == 1.0)
    # Around the ball the smoke is there at both resolutions (within the soft-sprite bound above).
    assert np.abs(full[..., 3] - reduced[..., 3]).max() < 0.05
