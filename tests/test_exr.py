"""EXR frames, read back with the official OpenEXR library: the pixels are the renderer's linear buffer,
the display transform of them is the PNG frame, the depth and bloom layers and the header say what
they claim, a resumed sequence is byte-identical, and what cannot work is refused in one line."""

import numpy as np
import pytest
from PIL import Image

import engine
from engine import Burst, Camera, Emitter, Floor, ParticleKind, Points, Scene, Sprite
from engine.app.cli import main
from engine.app.discovery import load_scene
from engine.outputs import pipeline
from engine.outputs.exr import camera_matrices
from engine.render.display import display_image

OpenEXR = pytest.importorskip("OpenEXR", reason="EXR frames need the pipeline extra (openexr)")

WIDTH, HEIGHT, FRAMES = 160, 90, 6
#: Fireworks' first shells burst at frame 42 at 30 fps, and only then does anything bloom.
FIREWORKS_FRAMES = 48


def read_exr(path):
    """(header, {layer: pixels}) of an EXR file; the library groups ``R``, ``G``, ``B``, ``A`` into
    ``RGBA`` (H, W, 4) and ``bloom.R``, ``bloom.G``, ``bloom.B`` into ``bloom`` (H, W, 3)."""
    with OpenEXR.File(str(path)) as file:
        header = dict(file.header())
        names = [channel.name for channel in header["channels"]]
        return header, {name: channel.pixels for name, channel in file.channels().items()}, names


def render(out, preset, *extra, frames=FRAMES):
    code = main(["render", preset, "--size", f"{WIDTH}x{HEIGHT}", "--frames", str(frames), "--seed", "5",
                 "--arch", "cpu", "--quiet", "--out", str(out), *extra])
    assert code == 0
    return out


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    """smoke (a floor and sorted translucent puffs) and fireworks (additive sparks and bloom), as PNG
    and as EXR, opaque and transparent."""
    root = tmp_path_factory.mktemp("exr")
    return {
        "smoke png transparent": render(root / "smoke_png_t", "smoke", "--transparent"),
        "smoke exr transparent": render(root / "smoke_exr_t", "smoke", "--transparent", "--format", "exr",
                                        "--exr-layers", "Z"),
        "fireworks png": render(root / "fireworks_png", "fireworks", frames=FIREWORKS_FRAMES),
        "fireworks exr": render(root / "fireworks_exr", "fireworks", "--format", "exr", frames=FIREWORKS_FRAMES),
        "fireworks exr bloom": render(root / "fireworks_exr_bloom", "fireworks", "--format", "exr",
                                      "--exr-layers", "bloom", "--exr-compression", "piz", frames=FIREWORKS_FRAMES),
    }


@pytest.mark.parametrize("png, exr, transparent", [("fireworks png", "fireworks exr", False),
                                                   ("smoke png transparent", "smoke exr transparent", True),
                                                   ("fireworks png", "fireworks exr bloom", False)])
def test_an_exr_frame_through_the_display_transform_is_the_png_frame(renders, png, exr, transparent):
    for index in range(len(list(renders[png].glob("frame_*.png")))):
        _header, channels, names = read_exr(renders[exr] / f"frame_{index:04d}.exr")
        assert ("bloom.R" in names) == ("bloom" in exr) and ("Z" in names) == exr.startswith("smoke")
        glow = channels.get("bloom")
        shown = display_image(channels["RGBA"], transparent, glow).astype(int)
        frame = np.asarray(Image.open(renders[png] / f"frame_{index:04d}.png")).astype(int)
        # One 8-bit step: the resolve reads its tone curve from tables within 0.02 of a level of the
        # closed forms display_image uses, half floats move a level by under 0.06, and both see the
        # same dither, so at most a rounding boundary lies between them.
        assert np.abs(shown - frame).max() <= 1, (exr, index)
        assert (shown != frame).mean() < 0.05, (exr, index)  # boundaries are rare, not a shifted curve


def test_exr_pixels_are_the_renderers_linear_buffer_to_half_rounding(renders):
    world = engine.build(load_scene("smoke"), WIDTH, HEIGHT, seed=5, depth_layer=True)
    for index in range(FRAMES):
        world.step()
        frame = world.render_linear(transparent=True)
        _header, channels, _names = read_exr(renders["smoke exr transparent"] / f"frame_{index:04d}.exr")
        assert channels["RGBA"].dtype == np.float16 and channels["Z"].dtype == np.float32
        # Exact: the file holds the buffer rounded to half once, and depth as the float32 it was.
        np.testing.assert_array_equal(channels["RGBA"], frame.rgba.astype(np.float16))
        np.testing.assert_array_equal(channels["Z"], frame.depth)


def test_the_bloom_layer_added_back_is_the_light_with_bloom_in(renders):
    brightest = 0.0
    for index in range(FIREWORKS_FRAMES):
        _h, apart, _names = read_exr(renders["fireworks exr bloom"] / f"frame_{index:04d}.exr")
        _h, joined, _names = read_exr(renders["fireworks exr"] / f"frame_{index:04d}.exr")
        glow = apart["bloom"].astype(np.float64)
        rgb = apart["RGBA"][..., :3].astype(np.float64)
        whole = joined["RGBA"][..., :3].astype(np.float64)
        brightest = max(brightest, glow.max())
        # Each of the three values was rounded to half once (relative error 2^-11 each).
        bound = 2.0 ** -11 * (np.abs(rgb) + np.abs(glow) + np.abs(whole)) + 1e-7
        assert (np.abs(rgb + glow - whole) <= bound).all()
    assert brightest > 1.0  # the bursts glow


def test_the_header_names_the_frame_and_its_camera(renders):
    header, channels, names = read_exr(renders["fireworks exr bloom"] / "frame_0003.exr")
    assert sorted(names) == ["A", "B", "G", "R", "bloom.B", "bloom.G", "bloom.R"]
    assert header["compression"] == OpenEXR.PIZ_COMPRESSION
    assert header["ember:scene"] == "fireworks" and header["ember:frame"] == 3
    scene = load_scene("fireworks")
    assert header["ember:fps"] == pytest.approx(scene.fps)
    assert header["ember:time"] == pytest.approx(4 / scene.fps, rel=1e-6)  # frame 3 shows the 4th step's end
    assert channels["RGBA"].shape == (HEIGHT, WIDTH, 4)
    assert header["ember:fovY"] == pytest.approx(scene.camera.fov)


def test_world_to_ndc_projects_a_point_onto_the_pixel_the_renderer_uses():
    camera = Camera(position=(1.0, 2.0, 9.0), look_at=(0.0, 0.5, 0.0), fov=35.0)
    points = np.array([[0.0, 0.5, 0.0], [1.5, -0.3, 1.0], [-2.0, 1.2, -3.0]])
    expected, depth = camera.project(points, WIDTH, HEIGHT)
    to_camera, to_ndc = camera_matrices(camera, WIDTH, HEIGHT)
    homogeneous = np.c_[points, np.ones(len(points))]
    clip = homogeneous @ to_ndc.astype(np.float64)  # Imath's row vectors: p · M
    ndc = clip[:, :3] / clip[:, 3:]
    pixels = np.stack([(ndc[:, 0] + 1) * 0.5 * WIDTH, (1 - ndc[:, 1]) * 0.5 * HEIGHT], axis=1)
    # float32 matrices: 1e-3 px is a thousand times their rounding at this size.
    np.testing.assert_allclose(pixels, expected, atol=1e-3)
    in_camera = homogeneous @ to_camera.astype(np.float64)
    np.testing.assert_allclose(-in_camera[:, 2], depth, rtol=1e-5)  # looking down -z, depth along the axis


def sprite_scene(opacity: float, floor: bool = False) -> Scene:
    kind = ParticleKind("puff", size=0.6, color=(0.8, 0.7, 0.6),
                        look=Sprite(fade=0.0, blend="over", shape="soft", opacity_over_life=engine.Curve(opacity)))
    return Scene(name="depth", description="", kinds=(kind,), capacity=4, gravity=(0.0, 0.0, 0.0),
                 emitters=(Emitter("puff", shape=Points(((0.4, 0.3, -1.0),)), bursts=(Burst(0.0, 1),)),),
                 camera=Camera(position=(0.0, 1.0, 8.0), look_at=(0.0, 0.0, 0.0), fov=40.0),
                 floor=Floor(height=-1.5) if floor else None)


@pytest.fixture(scope="module")
def sprite_frames():
    """Linear frames of one opaque disc sprite over nothing, of a faint one, and of one over a floor."""
    frames = {}
    for name, scene in (("opaque", sprite_scene(1.0)), ("faint", sprite_scene(0.3)),
                        ("floor", sprite_scene(1.0, floor=True))):
        world = engine.build(scene, WIDTH, HEIGHT, depth_layer=True)
        world.step()
        frames[name] = world.render_linear(transparent=True)
    return frames


def centre_pixel(scene):
    (x, y), = scene.camera.project(np.array([[0.4, 0.3, -1.0]]), WIDTH, HEIGHT)[0]
    return int(y), int(x)


def test_depth_is_a_sprites_view_depth_where_it_covers_and_infinite_elsewhere(sprite_frames):
    scene = sprite_scene(1.0)
    y, x = centre_pixel(scene)
    _xy, (depth,) = scene.camera.project(np.array([[0.4, 0.3, -1.0]]), WIDTH, HEIGHT)
    opaque = sprite_frames["opaque"]
    assert opaque.rgba[y, x, 3] > 0.99
    # One sprite's opacity-weighted mean depth is its own depth, up to float32 rounding.
    assert opaque.depth[y, x] == pytest.approx(depth, rel=1e-5)
    assert np.isinf(opaque.depth[0, 0]) and opaque.rgba[0, 0, 3] == 0.0  # the background: nothing covers
    covered = opaque.rgba[..., 3] >= 0.5
    assert np.isfinite(opaque.depth[covered]).all() and np.isinf(opaque.depth[~covered]).all()
    # A sprite that leaves most of the light through gives no depth (the rule: opacity at least 0.5).
    assert np.isinf(sprite_frames["faint"].depth).all()


def test_depth_of_the_floor_is_the_nearest_of_a_pixels_samples(sprite_frames):
    scene = sprite_scene(1.0, floor=True)
    frame = sprite_frames["floor"]
    basis = scene.camera.basis(WIDTH, HEIGHT)
    eye, right, up, forward, focal = (np.asarray(basis[k], np.float64) for k in ("eye", "right", "up", "forward",
                                                                                   "focal"))
    for y, x in ((HEIGHT - 1, 5), (HEIGHT - 10, WIDTH // 2), (HEIGHT // 2 + 8, WIDTH - 3)):
        depths = []
        for sy in (0.25, 0.75):  # the 2 x 2 samples of the visibility buffer
            for sx in (0.25, 0.75):
                ray = forward + right * ((x + sx - 0.5 * WIDTH) / focal) - up * ((y + sy - 0.5 * HEIGHT) / focal)
                depths.append((-1.5 - eye[1]) / ray[1])
        # Float32 ray arithmetic over a few metres: 1e-5 relative is a hundred times its rounding.
        assert frame.depth[y, x] == pytest.approx(min(depths), rel=1e-5), (y, x)
    y, x = centre_pixel(scene)
    assert frame.depth[y, x] < min(depths)  # the sprite stands in front of the floor


def test_the_8bit_frame_does_not_depend_on_keeping_depth():
    scene = load_scene("smoke")
    images = []
    for depth_layer in (False, True):
        world = engine.build(scene, WIDTH, HEIGHT, seed=2, depth_layer=depth_layer)
        for _ in range(4):
            world.step()
        images.append(world.render().copy())
    np.testing.assert_array_equal(images[0], images[1])


def test_a_resumed_exr_sequence_is_byte_identical(tmp_path):
    whole = render(tmp_path / "whole", "fountain", "--format", "exr", "--exr-layers", "Z")
    part = tmp_path / "part"
    assert main(["render", "fountain", "--size", f"{WIDTH}x{HEIGHT}", "--frames", "4", "--seed", "5", "--arch",
                 "cpu", "--quiet", "--out", str(part), "--format", "exr", "--exr-layers", "Z",
                 "--checkpoint-every", "3"]) == 0
    assert main(["render", "fountain", "--frames", str(FRAMES), "--quiet", "--out", str(part), "--format", "exr",
                 "--resume", "--arch", "cpu"]) == 0
    for index in range(FRAMES):
        name = f"frame_{index:04d}.exr"
        assert (part / name).read_bytes() == (whole / name).read_bytes(), name
    assert not list(part.glob("*.tmp"))


@pytest.mark.parametrize("extra, message", [
    (["--exr-layers", "Z"], "--exr-layers applies to --format exr, not png"),
    (["--format", "exr", "--exr-layers", "Z,depth"], "--exr-layers takes a comma-separated list of Z, bloom"),
    (["--format", "exr", "--contact-sheet"], "--contact-sheet lays out 8-bit frames"),
    (["--format", "gif", "--exr-compression", "piz"], "--exr-compression applies to --format exr, not gif"),
])
def test_what_cannot_work_is_refused_in_one_line(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    assert main(["render", "smoke", "--frames", "2", "--quiet", "--out", str(out), *extra]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and message in errors[0]
    assert not out.exists() and not out.with_suffix(".gif").exists()


def test_without_openexr_the_refusal_names_the_install_command(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(pipeline, "available", lambda feature: False)
    out = tmp_path / "out"
    assert main(["render", "smoke", "--frames", "2", "--quiet", "--out", str(out), "--format", "exr"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --format exr needs the openexr package: pip install 'ember[pipeline]'"]
    assert not out.exists()


def test_a_resume_with_other_layers_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["render", "fountain", "--size", "64x36", "--frames", "3", "--quiet", "--out", str(out),
                 "--format", "exr", "--checkpoint-every", "2", "--arch", "cpu"]) == 0
    capsys.readouterr()
    assert main(["render", "fountain", "--frames", "5", "--quiet", "--out", str(out), "--format", "exr",
                 "--resume", "--exr-layers", "Z"]) == 2
    err = capsys.readouterr().err
    assert "the frames before the checkpoint have the layers RGBA only" in err
    assert len(list(out.glob("frame_*.exr"))) == 3  # the refusal touched nothing
