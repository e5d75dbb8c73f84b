"""Ribbons: the pool's history of positions, and the strip drawn through it."""

import numpy as np
import pytest

import engine
from engine import (
    Burst,
    Camera,
    Constant,
    Curve,
    EmberError,
    Emitter,
    Gravitation,
    ParticleKind,
    Point,
    Ribbon,
    Scene,
    Sphere,
    SpringLayer,
    Uniform,
    rope,
)
from engine.build import checkpoint
from engine.build.memory import estimate_bytes

WIDTH, HEIGHT = 160, 90


def straight(look, speed=(2.0, 0.0, 0.0), start=(-1.5, 0.0, 0.0), capacity=1):
    """One particle from ``start`` at a constant ``speed`` [m/s] (no gravity) across a camera 5 m away."""
    kind = ParticleKind("comet", size=0.05, color=(1.0, 1.0, 1.0), look=look)
    return Scene(name="ribbon", description="", kinds=(kind,), capacity=capacity, gravity=(0.0, 0.0, 0.0),
                 emitters=(Emitter("comet", shape=Point(start), velocity=Constant(speed),
                                   bursts=(Burst(0.0, capacity),)),),
                 camera=Camera(position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=50.0))


def test_the_history_holds_the_position_at_the_start_of_each_of_the_last_frames():
    length = 6
    world = engine.build(straight(Ribbon(length=length)), WIDTH, HEIGHT)
    starts = []
    for frame in range(11):
        # Frame f starts where frame f - 1 ended; the first, where the burst puts the particle.
        starts.append(world.pool.position.to_numpy()[0].copy() if frame else np.float32((-1.5, 0.0, 0.0)))
        world.step()
        history = world.pool.history.to_numpy()[0]
        for back in range(length):  # column f mod N holds frame f's start; before birth, the birth position
            f = frame - back
            expected = starts[f] if f >= 0 else starts[0]
            np.testing.assert_array_equal(history[f % length], expected)


def test_a_straight_ribbon_fades_along_its_length_as_its_curve_says():
    """Seen square on, the strip's light summed down each column is its width times its light there: the
    anti-aliased edge is a 1 px ramp, and a ramp sampled at whole pixels sums to its integral whatever
    the offset. The default opacity runs 1 at the head to 0 at the tail, linearly."""
    look = Ribbon(length=16, fade=0.0, width_over_length=None)
    world = engine.build(straight(look, speed=(6.0, 0.0, 0.0), start=(-3.0, 0.0, 0.0)), WIDTH, HEIGHT)
    for _ in range(20):
        world.step()
    light = world.render_linear().rgba[..., 0]
    # Head and tail on screen: the particle now, and where it was at the start of 10 frames ago.
    head = world.pool.position.to_numpy()[0]
    tail = head - np.array([6.0, 0.0, 0.0]) * look.length / world.scene.fps
    (hx, _hy), (tx, _ty) = world.scene.camera.project(np.array([head, tail]), WIDTH, HEIGHT)[0]
    width = 2.0 * 0.05 * world._view.focal / 5.0  # the strip's full width [px]: 2 × radius × focal / depth
    columns = np.arange(int(np.ceil(tx)) + 2, int(np.floor(hx)) - 2)
    assert len(columns) > 20
    t = (hx - (columns + 0.5)) / (hx - tx)  # 0 at the head, 1 at the tail
    summed = light[:, columns].sum(axis=0)
    # Tolerances: the curve table (1/256 steps, linear between), and the fixed-point accumulator (6e-5 a pixel).
    np.testing.assert_allclose(summed, width * (1.0 - t), atol=0.01 * width)


def test_a_bending_ribbon_lights_no_pixel_twice():
    """A particle on a tight turn (a strong central pull): where segments meet at an angle, a pixel is in
    one segment alone, so with full, constant light it never exceeds the light of one."""
    look = Ribbon(length=24, fade=0.0, opacity_over_length=None)
    kind = ParticleKind("comet", size=0.1, color=(1.0, 1.0, 1.0), look=look)
    scene = Scene(name="turn", description="", kinds=(kind,), capacity=1, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("comet", shape=Point((1.0, 0.0, 0.0)), velocity=Constant((0.0, 3.0, 0.0)),
                                    bursts=(Burst(0.0, 1),)),),
                  forces=(engine.Attractor((0.0, 0.0, 0.0), strength=9.0, softening=0.05),),
                  camera=Camera(position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=50.0))
    world = engine.build(scene, WIDTH, HEIGHT)
    for _ in range(20):
        world.step()
    light = world.render_linear().rgba[..., 0]
    assert light.max() <= 1.0 + 1e-3
    assert (light > 0.9).sum() > 100  # the strip is drawn, and wide enough to have a solid core


def test_the_history_is_state_a_resumed_ribbon_continues_byte_for_byte(tmp_path):
    scene = straight(Ribbon(length=8), capacity=50)
    scene = Scene(**{**{f: getattr(scene, f) for f in scene.__dataclass_fields__},
                     "emitters": (Emitter("comet", shape=Sphere((0.0, 0.0, 0.0), 0.3),
                                          velocity=Uniform((-2.0, -1.0, 0.0), (2.0, 1.0, 0.0)),
                                          bursts=(Burst(0.0, 50),)),)})
    world = engine.build(scene, WIDTH, HEIGHT)
    for _ in range(5):
        world.step()
    assert "pool.history" in world.state()
    checkpoint.save(world, tmp_path / "state.npz")
    for _ in range(6):
        world.step()
    expected = world.render()
    fresh = engine.build(scene, WIDTH, HEIGHT)
    checkpoint.restore(fresh, tmp_path / "state.npz")
    for _ in range(6):
        fresh.step()
    np.testing.assert_array_equal(fresh.render(), expected)


def test_the_history_is_allocated_only_for_ribbons_and_counted_in_the_estimate():
    plain = straight(engine.Streak(), capacity=1000)
    short, long = straight(Ribbon(length=16), capacity=1000), straight(Ribbon(length=48), capacity=1000)
    assert estimate_bytes(long, 64, 64) - estimate_bytes(short, 64, 64) == 1000 * 32 * 12
    world = engine.build(plain, 32, 32)
    assert world.pool.history is None and "pool.history" not in world.state()


@pytest.mark.parametrize("make, message", [
    (lambda: Ribbon(length=0), "Ribbon.length must be >= 1"),
    (lambda: Ribbon(length=65), "Ribbon.length must be <= 64"),
    (lambda: Ribbon(width_over_length=Curve(((0.0, 1.0), (1.0, 0.5)), over="speed")),
     "runs along the ribbon, head 0 to tail 1: leave out over='speed'"),
    (lambda: Scene(name="s", description="", emitters=(),
                   kinds=(ParticleKind("rope", look=Ribbon()),),
                   networks=(rope("rope", (0, 1, 0), (1, 1, 0), 4, 0.1, SpringLayer(50.0)),)),
     "belongs to a spring network, whose nodes keep no history for a Ribbon"),
    (lambda: Scene(name="s", description="", emitters=(), kinds=(ParticleKind("star", look=Ribbon()),),
                   gravitation=Gravitation(("star",))), "gravitates, and its bodies keep no history"),
])
def test_what_a_ribbon_cannot_be_is_refused_in_one_line(make, message):
    with pytest.raises(EmberError, match=message) as error:
        make()
    assert "\n" not in str(error.value)
