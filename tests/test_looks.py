"""Looks over life, sprite images, translucent ordering, soft particles, bloom and cameras."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image

import engine
from engine import (
    Bloom,
    Burst,
    Camera,
    CameraPath,
    Curve,
    EmberError,
    Emitter,
    Flipbook,
    Gradient,
    Orbit,
    ParticleKind,
    Point,
    Points,
    Scene,
    Sprite,
    Texture,
)
from engine.render.curves import TABLE_SIZE
from engine.render.framebuffer import FIXED_ONE

SIZE = 96
CAMERA = Camera(position=(0.0, 0.0, 10.0), look_at=(0.0, 0.0, 0.0), fov=40.0)


def scene_of(kind, points, **extra):
    options = dict(capacity=16, gravity=(0.0, 0.0, 0.0), camera=CAMERA)
    options.update(extra)
    return Scene(name="looks", description="", kinds=(kind,),
                 emitters=(Emitter(kind.name, shape=Points(tuple(points)), bursts=(Burst(0.0, len(points)),)),),
                 **options)


def view_of(world):
    return world.scene.camera.view(world.width, world.height)


def additive_light(world) -> np.ndarray:
    """(H, W, 3) linear light the additive passes put down this frame, before tone mapping."""
    world.framebuffer.clear()
    world.sprites.draw(view_of(world))
    return world.framebuffer.accum.to_numpy() / FIXED_ONE


def over_layer(world) -> np.ndarray:
    """(H, W, 4) translucent layer of this frame: premultiplied colour and transmittance."""
    world.translucent.draw(view_of(world))
    layer = world.framebuffer.over.to_numpy()
    world.render()  # resolves and clears the layers for the next frame
    return layer


# -- curves -----------------------------------------------------------------


def test_linear_curves_pass_through_their_keys_and_hold_beyond_them():
    curve = Curve(((0.2, 0.0), (0.5, 2.0), (0.9, 1.0)), interpolation="linear")
    assert curve.evaluate([0.0, 0.2, 0.35, 0.5, 0.7, 0.9, 1.0]) == pytest.approx([0, 0, 1.0, 2.0, 1.5, 1.0, 1.0])


@given(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=6), st.floats(0.0, 1.0))
def test_smooth_curves_never_overshoot_their_keys(values, age):
    """Fritsch-Carlson tangents keep each cubic segment within its end keys (monotone data stays monotone)."""
    ages = np.linspace(0.0, 1.0, len(values))
    curve = Curve(tuple(zip(ages, values)))
    k = min(int(np.searchsorted(ages, age, side="right")) - 1, len(values) - 2)
    lo, hi = sorted((values[k], values[k + 1]))
    value = curve.evaluate(age)[0]
    assert lo - 1e-9 <= value <= hi + 1e-9


def test_baked_tables_follow_the_curve():
    """Linear reads of 257 samples stay within h² max|f''| / 8 of the cubic (h = 1/256): here below 1e-4."""
    curve = Curve(((0.0, 0.0), (0.3, 1.0), (1.0, 0.2)))
    table = curve.table()
    ages = np.random.default_rng(1).random(1000)
    u = ages * TABLE_SIZE
    k = np.minimum(u.astype(int), TABLE_SIZE - 1)
    read = table[k] * (1 - (u - k)) + table[k + 1] * (u - k)
    assert np.abs(read - curve.evaluate(ages)).max() < 1e-4


def test_bad_curves_are_refused_with_one_line():
    for make in (lambda: Curve(((0.5, 1.0), (0.2, 0.0))), lambda: Curve(((0.0, 1.0), (1.5, 0.0))),
                 lambda: Gradient(((0.0, (1.0, -0.1, 0.0)),)), lambda: Sprite(opacity_over_life=Curve(-1.0)),
                 lambda: Sprite(blend="multiply"), lambda: Sprite(shape="heart"),
                 lambda: Sprite(shape=Texture("/no/such.png"))):
        with pytest.raises(EmberError) as error:
            make()
        assert "\n" not in str(error.value)


# -- looks over life in the image ---------------------------------------------


def test_opacity_and_colour_over_life_scale_the_light_put_down():
    """The total additive light of one sprite at age a is its colour · gradient(a) · opacity(a) · π r² / 3 px²."""
    opacity = Curve(((0.0, 0.2), (0.5, 1.0), (1.0, 0.0)), interpolation="linear")
    gradient = Gradient(((0.0, (1.0, 0.5, 0.25)), (1.0, (0.25, 0.5, 1.0))), interpolation="linear")
    kind = ParticleKind("p", lifespan=1.0, size=0.5, color=(1.0, 1.0, 1.0),
                        look=Sprite(fade=0.0, opacity_over_life=opacity, color_over_life=gradient))
    world = engine.build(scene_of(kind, [(0.0, 0.0, 0.0)], fps=10.0, substeps=1), SIZE, SIZE)
    focal = world.scene.camera.basis(SIZE, SIZE)["focal"]
    area = math.pi * (0.5 * focal / 10.0) ** 2 / 3.0  # the soft kernel's integral, px²
    for frame in range(1, 8):
        world.step()
        age = float(world.pool.age.to_numpy()[world.pool.live_mask()][0])
        totals = additive_light(world).sum(axis=(0, 1))
        expected = gradient.evaluate(age)[0] * opacity.evaluate(age)[0] * area
        # Pixel sampling of a 12 px-radius kernel is within 0.5 % of its integral.
        assert totals == pytest.approx(expected, rel=5e-3), age


def test_size_over_life_scales_the_drawn_radius():
    kind = ParticleKind("p", lifespan=1.0, size=0.5,
                        look=Sprite(fade=0.0, size_over_life=Curve(((0.0, 1.0), (1.0, 0.25)), "linear")))
    world = engine.build(scene_of(kind, [(0.0, 0.0, 0.0)], fps=4.0, substeps=1), SIZE, SIZE)
    focal = world.scene.camera.basis(SIZE, SIZE)["focal"]
    for _ in range(3):
        world.step()
        age = float(world.pool.age.to_numpy()[world.pool.live_mask()][0])
        light = additive_light(world).sum(axis=2)
        ys, xs = np.nonzero(light > 0)
        reach = np.sqrt(((xs + 0.5 - SIZE / 2) ** 2 + (ys + 0.5 - SIZE / 2) ** 2).max())
        expected = 0.5 * (1.0 - 0.75 * age) * focal / 10.0
        assert expected - 1.0 <= reach <= expected  # pixel centres strictly inside the radius


# -- images: textures, rotation, flipbooks -----------------------------------


@pytest.fixture
def halves(tmp_path):
    """A 16 x 16 PNG, red on the left half, blue on the right, opaque."""
    image = np.zeros((16, 16, 3), np.uint8)
    image[:, :8] = (255, 0, 0)
    image[:, 8:] = (0, 0, 255)
    path = tmp_path / "halves.png"
    Image.fromarray(image).save(path)
    return str(path)


def red_minus_blue_on_the_right(light):
    right, left = light[:, SIZE // 2 + 4:], light[:, :SIZE // 2 - 4]
    return (right[..., 0].sum() - right[..., 2].sum()) - (left[..., 0].sum() - left[..., 2].sum())


def test_a_texture_turns_with_rotation_plus_spin_times_age(halves):
    still = ParticleKind("p", size=0.8, look=Sprite(fade=0.0, shape=Texture(halves)))
    world = engine.build(scene_of(still, [(0.0, 0.0, 0.0)]), SIZE, SIZE)
    world.step()
    assert red_minus_blue_on_the_right(additive_light(world)) < 0  # blue on the right, as in the file
    turned = ParticleKind("p", size=0.8, rotation=math.pi, look=Sprite(fade=0.0, shape=Texture(halves)))
    world = engine.build(scene_of(turned, [(0.0, 0.0, 0.0)]), SIZE, SIZE)
    world.step()
    assert red_minus_blue_on_the_right(additive_light(world)) > 0  # half a turn: red on the right
    # Spinning at pi rad/s from 0, it has turned half a turn after one second of age.
    spinning = ParticleKind("p", size=0.8, lifespan=10.0, rotation=0.0, spin=math.pi,
                            look=Sprite(fade=0.0, shape=Texture(halves)))
    world = engine.build(scene_of(spinning, [(0.0, 0.0, 0.0)], fps=2.0, substeps=1), SIZE, SIZE)
    for _ in range(2):
        world.step()  # born at t = 0 and aged through each frame: 1 s after two frames of 0.5 s
    age = float(world.pool.age.to_numpy()[world.pool.live_mask()][0])
    assert age == pytest.approx(1.0)
    assert red_minus_blue_on_the_right(additive_light(world)) > 0


def test_a_flipbook_plays_its_frames_over_life(tmp_path):
    atlas = np.zeros((16, 32, 3), np.uint8)
    atlas[:, :16] = (255, 0, 0)  # frame 0
    atlas[:, 16:] = (0, 255, 0)  # frame 1
    path = tmp_path / "atlas.png"
    Image.fromarray(atlas).save(path)
    kind = ParticleKind("p", size=0.8, lifespan=1.0,
                        look=Sprite(fade=0.0, shape=Flipbook(str(path), columns=2, rows=1, blend=False)))
    world = engine.build(scene_of(kind, [(0.0, 0.0, 0.0)], fps=10.0, substeps=1), SIZE, SIZE)
    seen = []
    for _ in range(9):
        world.step()
        totals = additive_light(world).sum(axis=(0, 1))
        seen.append("red" if totals[0] > totals[1] else "green")
    ages = [0.1 * (k + 1) for k in range(9)]  # ages after each step: frame 0 for a < 0.5, frame 1 after
    assert seen == ["red" if a < 0.5 - 1e-6 else "green" for a in ages]


# -- translucent compositing -----------------------------------------------


def soft_alpha(offset_px, radius_px):
    return max(1.0 - (offset_px / radius_px) ** 2, 0.0) ** 2


@pytest.mark.parametrize("near_first", [True, False])
def test_translucent_sprites_composite_back_to_front_whatever_their_order(near_first):
    """At the pixel between two overlapping sprites the layer holds
    c_near α_near + (1 − α_near) c_far α_far with transmittance (1 − α_near)(1 − α_far),
    in whichever order they were emitted (float32 rounding: 1e-5)."""
    look = Sprite(fade=0.0, blend="over", opacity_over_life=Curve(0.8))
    sprites = {"near": ((0.0, 0.0, 2.0), (1.0, 0.0, 0.0)), "far": ((0.0, 0.0, -2.0), (0.0, 0.0, 1.0))}
    names = ["near", "far"] if near_first else ["far", "near"]
    kinds = tuple(ParticleKind(n, size=0.6, color=sprites[n][1], look=look) for n in names)
    emitters = tuple(Emitter(n, shape=Point(sprites[n][0]), bursts=(Burst(0.0, 1),)) for n in names)
    scene = Scene(name="order", description="", kinds=kinds, emitters=emitters, capacity=4,
                  gravity=(0.0, 0.0, 0.0), camera=CAMERA)
    world = engine.build(scene, SIZE, SIZE)
    world.step()
    layer = over_layer(world)
    focal = CAMERA.basis(SIZE, SIZE)["focal"]
    y, x = SIZE // 2, SIZE // 2  # pixel centre (48.5, 48.5): half a pixel off both projected centres
    total, through = np.zeros(3), 1.0
    for name in ("near", "far"):  # nearest first
        position, color = sprites[name]
        (px, py), depth = (v[0] for v in CAMERA.project(np.array([position]), SIZE, SIZE))
        alpha = 0.8 * soft_alpha(math.hypot(x + 0.5 - px, y + 0.5 - py), 0.6 * focal / depth)
        total += through * alpha * np.array(color)
        through *= 1.0 - alpha
    assert layer[y, x, :3] == pytest.approx(total, abs=1e-5)
    assert layer[y, x, 3] == pytest.approx(through, abs=1e-5)
    assert layer[y, x, 0] > 3 * layer[y, x, 2]  # the nearer, red sprite dominates


def test_many_translucent_sprites_composite_the_same_on_every_frame_and_build():
    """Hundreds of overlapping puffs: the layer is identical between two builds (ties broken by slot)."""
    rng = np.random.default_rng(5)
    points = [tuple(map(float, p)) for p in rng.uniform(-1.5, 1.5, (300, 3))]
    kind = ParticleKind("p", size=engine.Uniform(0.2, 0.6), color=engine.Uniform((0.2, 0.2, 0.2), (1, 1, 1)),
                        look=Sprite(fade=0.0, blend="over", shape="smoke"), rotation=engine.Uniform(0.0, 6.28))
    layers = []
    for _ in range(2):
        world = engine.build(scene_of(kind, points, capacity=400), SIZE, SIZE)
        world.step()
        layers.append(over_layer(world))
    assert np.array_equal(layers[0], layers[1])
    assert world.translucent.dropped_count() == 0


# -- soft particles, bloom, transparency -----------------------------------


def test_soft_particles_fade_into_geometry_instead_of_cutting():
    """A sprite half sunk into the floor: with a soft distance its light near the
    contact falls off gradually rather than stopping at the floor's edge."""
    kind_hard = ParticleKind("p", size=0.8, look=Sprite(fade=0.0))
    kind_soft = ParticleKind("p", size=0.8, look=Sprite(fade=0.0, soft=0.5))
    camera = Camera(position=(0.0, 1.5, 6.0), look_at=(0.0, 0.0, 0.0), fov=40.0)
    totals = []
    for kind in (kind_hard, kind_soft):
        world = engine.build(scene_of(kind, [(0.0, 0.0, 0.0)], camera=camera, floor=engine.Floor()), SIZE, SIZE)
        world.step()
        world.geometry.draw(view_of(world))
        totals.append(additive_light(world).sum())
    # Softening only takes light away, and visibly (the sprite's lower half sits within 0.5 m of the floor).
    assert totals[1] < 0.97 * totals[0]


def test_bloom_adds_a_glow_worth_strength_times_the_light_above_threshold():
    kind = ParticleKind("p", size=0.2, color=(8.0, 8.0, 8.0), look=Sprite(fade=0.0))
    plain = engine.build(scene_of(kind, [(0.0, 0.0, 0.0)], background=(0, 0, 0)), SIZE, SIZE)
    bloom = Bloom(threshold=1.0, strength=0.5, radius=0.03)
    glowing = engine.build(scene_of(kind, [(0.0, 0.0, 0.0)], background=(0, 0, 0), bloom=bloom), SIZE, SIZE)
    for world in (plain, glowing):
        world.step()
    light = additive_light(glowing)  # left in the accumulator for the bloom pass
    peak = light.max(axis=2, keepdims=True)
    bright = np.where(peak > 1.0, light * (peak - 1.0) / np.maximum(peak, 1e-9), 0.0)
    assert bright.sum() > 1.0
    glowing.bloom.run(1.0)
    tight = glowing.bloom.tight.to_numpy().sum(axis=(0, 1)) * 16  # each low-res pixel stands for 4 x 4
    # Downsampling and the normalised blur keep the bright light's total
    # (fixed-point light: 1/16384 a pixel; float sums: 1e-3 relative).
    assert tight == pytest.approx(bright.sum(axis=(0, 1)), rel=1e-3)
    a, b = plain.render().astype(float), glowing.render().astype(float)
    corner = (slice(SIZE // 2 - 8, SIZE // 2 + 8), slice(SIZE // 2 + 3, SIZE // 2 + 8))
    assert b[corner].mean() > a[corner].mean() + 1.0  # the glow reaches beyond the sprite
    assert np.abs(b[:10, :10] - a[:10, :10]).max() <= 1.0  # and fades out far from it


def test_transparent_frames_leave_the_background_out():
    kind = ParticleKind("p", size=0.5, look=Sprite(fade=0.0, blend="over"))
    world = engine.build(scene_of(kind, [(0.0, 0.0, 0.0)], background=(0.2, 0.3, 0.9)), SIZE, SIZE)
    world.step()
    rgba = world.render(transparent=True)
    assert rgba.shape == (SIZE, SIZE, 4)
    assert rgba[0, 0, 3] == 0 and rgba[SIZE // 2, SIZE // 2, 3] > 240
    # Straight colour is the puff's own wherever it shows, even at its faint edge
    # (within 3 levels of the centre: dither and the sRGB table's rounding).
    shown = rgba[..., 3] > 10
    centre = rgba[SIZE // 2, SIZE // 2, :3].astype(int)
    assert np.abs(rgba[shown][:, :3].astype(int) - centre).max() <= 3


# -- cameras --------------------------------------------------------------------


def test_an_orbit_keeps_its_radius_and_height_and_closes_after_a_period():
    orbit = Orbit(center=(1.0, 2.0, 3.0), radius=5.0, height=1.5, period=8.0)
    for t in np.linspace(0.0, 8.0, 9):
        eye = np.subtract(orbit.at(t).position, (1.0, 2.0, 3.0))
        assert math.hypot(eye[0], eye[2]) == pytest.approx(5.0)
        assert eye[1] == pytest.approx(1.5)
    assert orbit.at(8.0).position == pytest.approx(orbit.at(0.0).position)
    assert orbit.at(2.0).position == pytest.approx((6.0, 3.5, 3.0))  # a quarter turn toward +x


def test_a_camera_path_passes_through_its_keys_without_corners():
    keys = ((0.0, Camera(position=(0, 2, 10))), (1.0, Camera(position=(5, 2, 8))),
            (2.0, Camera(position=(8, 4, 2), fov=30.0)))
    path = CameraPath(keys)
    for t, camera in keys:
        assert path.at(t).position == pytest.approx(camera.position)
    assert path.at(-1.0).position == pytest.approx(keys[0][1].position)
    # C1 at the middle key: the velocity just before and just after agree (Catmull-Rom).
    h = 1e-4
    before = (np.subtract(path.at(1.0).position, path.at(1.0 - h).position)) / h
    after = (np.subtract(path.at(1.0 + h).position, path.at(1.0).position)) / h
    assert before == pytest.approx(after, rel=1e-2)
    assert path.at(1.5).fov == pytest.approx(37.5)


def test_the_world_renders_from_its_camera_at_the_current_time():
    kind = ParticleKind("p", size=0.3, look=Sprite(fade=0.0))
    orbit = Orbit(center=(0.0, 0.0, 0.0), radius=10.0, height=0.0, period=4.0, phase=0.0)
    world = engine.build(scene_of(kind, [(2.0, 0.0, 0.0)], camera=orbit, fps=1.0, substeps=1), SIZE, SIZE)
    world.step()  # t = 1 s: a quarter turn, the camera on +x looking back at the origin
    image = world.render().astype(float).sum(axis=2)
    ys, xs = np.nonzero(image > image.max() * 0.5)
    assert abs(xs.mean() + 0.5 - SIZE / 2) < 1.0  # the particle on +x is straight ahead, not off to the side


def test_the_display_table_is_aces_then_srgb():
    """Reading the log-spaced table (linear between entries 1/1024 of an octave
    apart) reproduces 255 · sRGB(ACES(x)) to 1e-3 of a level from black to
    far above white; the curve's second derivative bounds the error well below that."""
    from engine.render.framebuffer import (
        TONE_HIGH,
        TONE_LOW,
        TONE_LOWEST,
        TONE_SHIFT,
        TONE_SIZE,
        aces_filmic_numpy,
        srgb_encode,
        tone_table,
    )

    x = np.concatenate([np.geomspace(1e-7, 500.0, 50_000), np.linspace(0.0, 2.0, 5_000)]).astype(np.float32)
    tone = tone_table()
    bits = np.minimum(x.view(np.int32), TONE_HIGH) - TONE_LOW
    i = np.clip(bits >> TONE_SHIFT, 0, TONE_SIZE)
    f = (bits & ((1 << TONE_SHIFT) - 1)) / float(1 << TONE_SHIFT)
    above = tone[i] * (1 - f) + tone[np.minimum(i + 1, TONE_SIZE)] * f
    read = np.where(x < TONE_LOWEST, tone[0] * x / TONE_LOWEST, above)
    exact = 255.0 * srgb_encode(aces_filmic_numpy(np.minimum(x, 2.0**6)))
    assert np.abs(read - exact).max() < 1e-3
