"""Flipbook atlases: every cell is its transparent frame, the gutters are clear, the JSON tells the layout,
defaults and refusals, an interrupted bake leaves no atlas and resumes byte-identical, and a baked
explosion plays back as a Flipbook sprite."""

import contextlib
import dataclasses
import io
import json

import numpy as np
import pytest
from in_process import assert_refused
from PIL import Image

import engine
from engine import Burst, Camera, Emitter, Flipbook, ParticleKind, Point, Scene, Sprite
from engine.app import render_job
from engine.app.cli import _parser, main
from engine.errors import EmberError
from engine.outputs.atlas import (
    FlipbookAtlas,
    cell_pixels,
    cells_path,
    checkpoint_path,
    chosen_frames,
    default_cell,
    default_grid,
    plan_layout,
    sidecar_path,
)
from engine.outputs.sink import partial_path

SIZE, FRAMES, EVERY = 96, 12, 2
#: One burst of sparks that cools from white to red as it spreads and fades: 20 fps, so the atlas plays at 10.
EFFECT = '''"""Boom: one burst of hot sparks thrown out from a point, cooling from white to red as they fade."""

from engine import Burst, Camera, Curve, Directional, Emitter, Gradient, OnSphere, ParticleKind, Point, Scene, Sprite
from engine import Uniform


def scene() -> Scene:
    spark = ParticleKind(
        "spark", lifespan=Uniform(0.45, 0.6), mass=1e-4, size=0.04,
        look=Sprite(intensity=2.0, fade=0.0,
                    color_over_life=Gradient(((0.0, (2.0, 1.7, 1.2)), (0.5, (1.6, 0.5, 0.1)),
                                              (1.0, (0.6, 0.06, 0.0)))),
                    opacity_over_life=Curve(((0.0, 1.0), (1.0, 0.2)))),
    )
    return Scene(name="boom", description=__doc__, kinds=(spark,),
                 emitters=(Emitter("spark", shape=Point((0.0, 0.0, 0.0)),
                                   velocity=Directional(OnSphere(), Uniform(1.0, 2.0)), bursts=(Burst(0.0, 300),)),),
                 gravity=(0.0, -1.0, 0.0), capacity=400, fps=20.0, duration=0.6,
                 camera=Camera(position=(0.0, 0.0, 2.6), look_at=(0.0, 0.0, 0.0), fov=50.0))
'''


def render(effect, *args):
    return main(["render", str(effect), "--size", f"{SIZE}x{SIZE}", "--frames", str(FRAMES), "--arch", "cpu",
                 "--quiet", *args])


def read_rgba(path):
    with Image.open(path) as image:
        assert image.mode == "RGBA"
        return np.asarray(image).copy()


class StopAt:
    """Stands in for GracefulStop: once ``frames`` frames are rendered, a second Ctrl-C (KeyboardInterrupt),
    or with ``graceful`` a first one (stop after this frame)."""

    def __init__(self, frames, graceful=False):
        self.frames, self.seen, self.graceful = frames, 0, graceful
        self.signal_name, self.exit_code = "SIGINT", 130

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    @property
    def requested(self):
        self.seen += 1
        if self.seen >= self.frames and not self.graceful:
            raise KeyboardInterrupt
        return self.seen >= self.frames


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """One effect rendered as transparent PNGs, baked into atlases (straight; premultiplied and shrunk),
    and a bake interrupted by a KeyboardInterrupt after frame 6, then resumed."""
    root = tmp_path_factory.mktemp("atlas")
    effect = root / "boom.py"
    effect.write_text(EFFECT)
    runs = {}
    runs["frames"] = render(effect, "--transparent", "--out", str(root / "frames"))
    runs["straight"] = render(effect, "--format", "atlas", "--atlas-frames", str(EVERY), "--checkpoint-every", "4",
                              "--out", str(root / "whole" / "boom.png"))
    runs["shrunk"] = render(effect, "--format", "atlas", "--atlas-frames", str(EVERY), "--atlas-cell", "48x48",
                            "--atlas-alpha", "premultiplied", "--out", str(root / "shrunk"))
    cut, stopped = root / "cut" / "boom.png", root / "stopped" / "boom.png"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(render_job, "GracefulStop", lambda: StopAt(7))
        runs["interrupted"] = render(effect, "--format", "atlas", "--atlas-frames", str(EVERY),
                                     "--checkpoint-every", "4", "--out", str(cut))
        patch.setattr(render_job, "GracefulStop", lambda: StopAt(6, graceful=True))
        runs["stopped"] = render(effect, "--format", "atlas", "--atlas-frames", str(EVERY),
                                 "--checkpoint-every", "4", "--out", str(stopped))
    left_stopped = sorted(p.name for p in stopped.parent.iterdir())
    runs["resumed after the stop"] = main(["render", str(effect), "--arch", "cpu", "--quiet", "--format", "atlas",
                                           "--out", str(stopped), "--resume"])
    left = sorted(p.name for p in cut.parent.iterdir())
    refusals = {}
    for name, args in (("again", []), ("other grid", ["--resume", "--atlas-grid", "2x3"])):
        with contextlib.redirect_stderr(io.StringIO()) as err:
            runs[name] = main(["render", str(effect), "--arch", "cpu", "--quiet", "--format", "atlas", "--out",
                               str(cut), *args])
        refusals[name] = err.getvalue().strip().splitlines()
    runs["resumed"] = main(["render", str(effect), "--arch", "cpu", "--quiet", "--format", "atlas", "--out", str(cut),
                            "--resume"])
    frames = [read_rgba(p) for p in sorted((root / "frames").glob("frame_*.png"))]
    return {"root": root, "runs": runs, "frames": frames, "left_after_interrupt": left, "refusals": refusals,
            "left_after_stop": left_stopped, "cut": cut, "stopped": stopped,
            "whole": root / "whole" / "boom.png", "shrunk": root / "shrunk.png"}


def test_every_bake_ran(baked):
    assert baked["runs"] == {"frames": 0, "straight": 0, "shrunk": 0, "interrupted": 130, "stopped": 130,
                             "resumed after the stop": 0, "again": 2, "other grid": 2, "resumed": 0}
    assert len(baked["frames"]) == FRAMES


def test_each_cell_is_its_transparent_frame_and_the_gutters_are_clear(baked):
    atlas = read_rgba(baked["whole"])
    sidecar = json.loads(sidecar_path(baked["whole"]).read_text())
    padding = sidecar["padding"]
    assert padding == 8
    assert (sidecar["columns"], sidecar["rows"], sidecar["frames"]) == (3, 2, 6)  # six frames: the 3x2 grid
    assert sidecar["cell"] == [SIZE, SIZE] and sidecar["stride"] == [SIZE + 16, SIZE + 16]
    assert sidecar["size"] == [3 * (SIZE + 16), 2 * (SIZE + 16)] == [atlas.shape[1], atlas.shape[0]]
    assert sidecar["fps"] == 10.0 and sidecar["source_fps"] == 20.0 and sidecar["every"] == EVERY
    assert sidecar["source_frames"] == [0, 2, 4, 6, 8, 10]
    assert sidecar["alpha"] == "straight" and sidecar["image"] == "boom.png" and sidecar["scene"] == "boom"
    assert sidecar["order"] == "row-major from the top-left" and sidecar["color"] == "sRGB"
    inside = np.zeros(atlas.shape[:2], bool)
    for slot, (x, y, w, h) in enumerate(sidecar["cells"]):
        row, column = divmod(slot, 3)
        assert (x, y) == (column * (SIZE + 16) + padding, row * (SIZE + 16) + padding)
        # A cell at the render's size is the frame itself, byte for byte.
        np.testing.assert_array_equal(atlas[y:y + h, x:x + w], baked["frames"][sidecar["source_frames"][slot]])
        inside[y:y + h, x:x + w] = True
    assert not atlas[~inside].any(), "gutters are transparent black"
    assert atlas[..., 3].max() > 200, "the frames are not empty"


def reference_cell(frame, factor, alpha):
    """An independent cell: float64 sRGB decoding, premultiplying, factor x factor block means, storing."""
    rgba = frame.astype(np.float64) / 255.0
    c = rgba[..., :3]
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    premultiplied = np.concatenate([linear * rgba[..., 3:], rgba[..., 3:]], axis=-1)
    h, w = frame.shape[0] // factor, frame.shape[1] // factor
    premultiplied = premultiplied.reshape(h, factor, w, factor, 4).mean(axis=(1, 3))
    a = premultiplied[..., 3:]
    colour = premultiplied[..., :3] if alpha == "premultiplied" else \
        np.where(a > 0, premultiplied[..., :3] / np.maximum(a, 1e-300), 0.0)
    colour = np.clip(colour, 0.0, 1.0)
    encoded = np.where(colour <= 0.0031308, 12.92 * colour, 1.055 * colour ** (1 / 2.4) - 0.055)
    levels = np.floor(np.concatenate([encoded, a], axis=-1) * 255.0 + 0.5)
    levels[..., :3] *= levels[..., 3:] > 0
    return levels.astype(np.int64)


@pytest.mark.parametrize("alpha", ["straight", "premultiplied"])
@pytest.mark.parametrize("factor", [1, 2])
def test_cells_are_shrunk_and_stored_in_linear_light(baked, alpha, factor):
    """Against float64 arithmetic a float32 cell is off by at most one level: where a value lies within
    float32's rounding of a half level, the two round apart (measured: alpha 180 against 181 once)."""
    worst = 0
    for frame in baked["frames"][::3]:
        cell = cell_pixels(frame, SIZE // factor, SIZE // factor, alpha).astype(np.int64)
        expected = reference_cell(frame, factor, alpha)
        assert cell.shape == expected.shape
        worst = max(worst, int(np.abs(cell - expected).max()))
        if factor == 1 and alpha == "straight":
            np.testing.assert_array_equal(cell, frame)
    assert worst <= 1


def test_every_kth_frame_and_the_default_grid_and_cell():
    assert chosen_frames(12, 1) == tuple(range(12))
    assert chosen_frames(12, 5) == (0, 5, 10)
    assert chosen_frames(1, 4) == (0,)
    grids = {n: default_grid(n) for n in (1, 2, 3, 4, 5, 6, 7, 9, 10, 16, 17, 64)}
    assert grids == {1: (1, 1), 2: (2, 1), 3: (2, 2), 4: (2, 2), 5: (3, 2), 6: (3, 2), 7: (3, 3), 9: (3, 3),
                     10: (4, 3), 16: (4, 4), 17: (5, 4), 64: (8, 8)}
    for n, (columns, rows) in grids.items():
        assert columns * rows >= n and columns - 1 <= rows <= columns  # holds them, near square
        assert (columns - 1) * rows < n or columns * (rows - 1) < n  # and no smaller near-square grid does
    # 1280x720 in an 8x8 grid: 4096 / 8 = 512 px a cell, 496 inside its two 8 px gutters, aspect kept.
    assert default_cell(1280, 720, 8, 8, 8) == (496, 279)
    assert default_cell(96, 96, 3, 2, 8) == (96, 96)  # never enlarged
    layout, problems = plan_layout(90, 1280, 720, 30.0, every=3)
    assert not problems and layout.frames == 30 and (layout.columns, layout.rows) == (6, 5)
    assert layout.width <= 4096 and layout.height <= 4096 and layout.fps == 10.0


REFUSED = [
    (["--atlas-grid", "3x3"], "--atlas-grid is an option of --format atlas, and the format is png"),
    (["--format", "atlas", "--frames", "12", "--atlas-grid", "2x2"],
     "12 frames (all rendered) do not fit the 2x2 grid's 4 cells; pass --atlas-grid 4x3 or --atlas-frames 3 or "
     "--frames 4"),
    (["--format", "atlas", "--frames", "30", "--atlas-frames", "2", "--atlas-grid", "3x3"],
     "15 frames (every 2nd of 30) do not fit the 3x3 grid's 9 cells; pass --atlas-grid 4x4 or --atlas-frames 4"),
    (["--format", "atlas", "--atlas-grid", "4by4"], "--atlas-grid must look like COLUMNSxROWS"),
    (["--format", "atlas", "--atlas-cell", "0x10"], "--atlas-cell must look like WIDTHxHEIGHT"),
    (["--format", "atlas", "--size", "96x96", "--atlas-cell", "128x96"], "is larger than the 96x96 frames"),
    (["--format", "atlas", "--size", "4096x4096", "--frames", "16", "--atlas-cell", "4096x4096"],
     "the atlas would be 16448x16448 px, over the 16384 px"),
    (["--format", "atlas", "--atlas-frames", "0"], "--atlas-frames must be at least 1"),
    (["--format", "atlas", "--atlas-padding", "-1"], "--atlas-padding must be 0 or more"),
    (["--format", "atlas", "--contact-sheet"], "an atlas is a sheet of its frames already"),
    (["--format", "atlas", "--resume", "--out", "{tmp}/never.png"], "nothing to resume for"),
    (["--format", "atlas", "--out", "{tmp}/exists.png"], "already exists; pass --overwrite"),
    (["--format", "atlas", "--out", "{tmp}/left.png"], "left.checkpoint.npz beside"),
    (["--format", "atlas", "--out", "{tmp}/shot.gif"], "has the suffix of gif, but --format is atlas"),
]


@pytest.mark.parametrize("args, message", REFUSED, ids=[" ".join(a) for a, _ in REFUSED])
def test_bad_atlas_options_are_refused_in_one_line(args, message, tmp_path, capsys):
    (tmp_path / "exists.png").write_bytes(b"earlier")
    (tmp_path / "left.checkpoint.npz").write_bytes(b"earlier")
    assert_refused(args, message, tmp_path, capsys)


def test_the_default_names_and_out_with_a_png_suffix(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    job = render_job.prepare(_parser().parse_args(["render", "fountain", "--format", "atlas", "--arch", "cpu"]))
    assert job.out.as_posix() == "renders/fountain_atlas.png" and job.transparent
    assert sidecar_path(job.out).as_posix() == "renders/fountain_atlas.json"
    assert checkpoint_path(job.out).name == "fountain_atlas.checkpoint.npz"
    assert cells_path(job.out).name == "fountain_atlas.cells.npz"
    job = render_job.prepare(_parser().parse_args(["render", "fountain", "--format", "atlas", "--out", "shot.png",
                                                   "--size", "320x180", "--frames", "40", "--arch", "cpu"]))
    assert job.out.as_posix() == "shot.png"
    assert (job.atlas.columns, job.atlas.rows, job.atlas.cell_width, job.atlas.cell_height) == (7, 6, 320, 180)


def test_an_interrupted_bake_leaves_no_atlas_and_resumes_byte_identical(baked):
    cut, whole = baked["cut"], baked["whole"]
    # After the KeyboardInterrupt: no atlas, no JSON, no temporary file; the checkpoint after frame 3 and its cells.
    assert baked["left_after_interrupt"] == ["boom.cells.npz", "boom.checkpoint.npz"]
    # An unfinished bake is not silently started over, nor resumed with another layout.
    assert baked["refusals"]["again"] == [
        f"error: boom.checkpoint.npz and boom.cells.npz beside {cut} hold an unfinished bake; pass --resume to "
        "finish it, --overwrite to start again, or choose another --out"]
    assert baked["refusals"]["other grid"] == [
        "error: the bake being resumed has --atlas-grid 3x2; resume without --atlas-grid or render again with "
        "--overwrite"]
    assert cut.read_bytes() == whole.read_bytes()
    assert sidecar_path(cut).read_bytes() == sidecar_path(whole).read_bytes()
    assert not partial_path(cut).exists() and not partial_path(sidecar_path(cut)).exists()


def test_a_bake_stopped_by_ctrl_c_keeps_its_cells_and_resumes_byte_identical(baked):
    """A first Ctrl-C after frame 5 saves a checkpoint there (not on a multiple of 4) with the cells of
    frames 0, 2 and 4, and writes no atlas; --resume re-renders from frame 6 on."""
    stopped, whole = baked["stopped"], baked["whole"]
    assert baked["left_after_stop"] == ["boom.cells.npz", "boom.checkpoint.npz"]
    assert stopped.read_bytes() == whole.read_bytes()
    assert sidecar_path(stopped).read_bytes() == sidecar_path(whole).read_bytes()


def small_layout(frames=4):
    layout, problems = plan_layout(frames, 8, 8, 30.0, padding=2)
    assert not problems
    return layout


def test_a_bake_that_stops_short_or_fails_writes_no_atlas(tmp_path):
    frame = np.zeros((8, 8, 4), np.uint8)
    frame[2:6, 2:6] = (255, 128, 0, 200)
    path = tmp_path / "short.png"
    with FlipbookAtlas(path, small_layout()) as sink:
        for index in range(3):
            sink.put(index, frame)
    assert not path.exists() and not sidecar_path(path).exists()
    assert "not written: the render stopped before frame 3" in sink.report()
    with pytest.raises(RuntimeError):
        with FlipbookAtlas(path, small_layout()) as sink:
            for index in range(4):
                sink.put(index, frame)
            sink.flush()
            raise RuntimeError("stopped in the middle")
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "no atlas, no JSON, no temporary file"
    sidecar_path(path).write_text("an earlier bake's")
    with FlipbookAtlas(path, small_layout()) as sink:
        for index in range(4):
            sink.put(index, frame)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.json", "short.png"]
    assert json.loads(sidecar_path(path).read_text())["frames"] == 4
    assert "4 frames in 2x2 cells of 8x8 px" in sink.report()


def test_a_flipbook_reads_only_inside_the_gutters_and_undoes_premultiplying(tmp_path):
    """Cells of one straight colour each, in gutters of opaque magenta: every layer is its cell's colour alone.
    A premultiplied atlas stores encode(decode(c) a): read back, its layers are the straight atlas's within
    the 8-bit rounding of the stored colour (at alpha 0.6: about 1 / (255 * 0.6) of linear light)."""
    layout, problems = plan_layout(3, 10, 10, 24.0, padding=3, scene="swatches")
    colours = [(255, 0, 0), (0, 255, 0), (40, 80, 255)]
    alpha = 153
    layers = {}
    for mode in ("straight", "premultiplied"):
        layout = dataclasses.replace(layout, alpha=mode)
        atlas = np.zeros((layout.height, layout.width, 4), np.uint8)
        atlas[...] = (255, 0, 255, 255)
        for slot, colour in enumerate(colours):
            x, y = layout.cell_origin(slot)
            atlas[y:y + 10, x:x + 10] = cell_pixels(np.full((10, 10, 4), (*colour, alpha), np.uint8), 10, 10, mode)
        image = tmp_path / f"{mode}.png"
        Image.fromarray(atlas, "RGBA").save(image)
        json_path = tmp_path / f"{mode}.json"
        json_path.write_text(json.dumps(layout.to_json(image.name)))
        book = Flipbook.from_atlas(json_path, blend=False)
        assert (book.columns, book.rows, book.frame_count, book.fps, book.padding, book.alpha) == \
            (2, 2, 3, 24.0, 3, mode)
        layers[mode] = book.layers()
        assert layers[mode].shape[0] == 3
        for k, colour in enumerate(colours):
            straight = np.array(colour) / 255.0
            linear = np.where(straight <= 0.04045, straight / 12.92, ((straight + 0.055) / 1.055) ** 2.4)
            expected = np.concatenate([linear * alpha / 255.0, [alpha / 255.0]])
            assert np.abs(layers[mode][k] - expected).max() < 1.5 / 255.0, "no magenta from the gutters"
    assert Flipbook.from_atlas(tmp_path / "straight.json", over_life=True).fps is None
    with pytest.raises(EmberError, match="no atlas JSON"):
        Flipbook.from_atlas(tmp_path / "missing.json")
    (tmp_path / "other.json").write_text('{"format": "something else"}')
    with pytest.raises(EmberError, match="is not a flipbook atlas JSON"):
        Flipbook.from_atlas(tmp_path / "other.json")


# -- playback ---------------------------------------------------------------

CAMERA = Camera(position=(0.0, 0.0, 10.0), look_at=(0.0, 0.0, 0.0), fov=40.0)
#: The sprite's projected radius [px], in a frame tall enough that it is drawn whole
#: (engine.render.sprites.max_radius: 15 % of the height).
RADIUS_PX, PLAY_SIZE = 32.0, 240


def sample(image, x, y):
    """Bilinear samples of (h, w) ``image`` at pixel coordinates (x, y) (centres at +0.5), zero outside."""
    h, w = image.shape
    tx, ty = x - 0.5, y - 0.5
    x0, y0 = np.floor(tx).astype(int), np.floor(ty).astype(int)
    fx, fy = tx - x0, ty - y0
    out = np.zeros_like(tx)
    for dy in (0, 1):
        for dx in (0, 1):
            xi, yi = x0 + dx, y0 + dy
            ok = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
            weight = (fx if dx else 1 - fx) * (fy if dy else 1 - fy)
            out += np.where(ok, image[np.clip(yi, 0, h - 1), np.clip(xi, 0, w - 1)], 0.0) * weight
    return out


def test_a_baked_explosion_plays_back_as_a_flipbook_sprite(baked):
    """One translucent sprite textured with the premultiplied, shrunk atlas, in a scene at twice the
    atlas's frame rate: after step s its age is s / 20 s and it shows cell floor(age x 10 fps). Its
    rendered opacity is compared with the cell's alpha resampled onto the sprite's square. The engine
    goes through a bicubic 128 x 128 layer and this test samples the 48 x 48 cell bilinearly, two
    interpolations of the same samples that part only at sparks a pixel or two wide: the mean difference
    over the sprite's square stays under 1 % of full opacity (measured: 0.4 % at most), where the other
    cells differ by 1.6 % or more; so each frame is also nearer its own cell than any other."""
    json_path = sidecar_path(baked["shrunk"])
    sidecar = json.loads(json_path.read_text())
    atlas = read_rgba(baked["shrunk"]).astype(np.float64) / 255.0
    cells = [atlas[y:y + h, x:x + w] for x, y, w, h in sidecar["cells"]]
    book = Flipbook.from_atlas(json_path, blend=False)
    assert book.fps == sidecar["fps"] == 10.0 and book.alpha == "premultiplied"

    focal = CAMERA.basis(PLAY_SIZE, PLAY_SIZE)["focal"]
    kind = ParticleKind("p", size=RADIUS_PX * 10.0 / focal, lifespan=10.0,
                        look=Sprite(fade=0.0, blend="over", shape=book))
    scene = Scene(name="playback", description="", kinds=(kind,), capacity=4, gravity=(0.0, 0.0, 0.0),
                  emitters=(Emitter("p", shape=Point((0.0, 0.0, 0.0)), bursts=(Burst(0.0, 1),)),),
                  camera=CAMERA, fps=20.0, substeps=1)
    world = engine.build(scene, PLAY_SIZE, PLAY_SIZE)
    (cx, cy), _ = (v[0] for v in CAMERA.project(np.array([(0.0, 0.0, 0.0)]), PLAY_SIZE, PLAY_SIZE))
    y, x = np.mgrid[0:PLAY_SIZE, 0:PLAY_SIZE] + 0.5
    cell_w, cell_h = sidecar["cell"]
    u, v = (x - (cx - RADIUS_PX)) / (2 * RADIUS_PX) * cell_w, (y - (cy - RADIUS_PX)) / (2 * RADIUS_PX) * cell_h
    expected = [sample(cell[..., 3], u, v) for cell in cells]
    square = (np.abs(x - cx) < RADIUS_PX) & (np.abs(y - cy) < RADIUS_PX)
    seen, warmth = [], []
    for step in range(1, 12):
        world.step()
        image = world.render(transparent=True)
        if step % 2 == 0:
            continue  # ages on a frame boundary
        shown = image[..., 3] / 255.0
        k = step // 2
        errors = [np.abs(shown - e)[square].mean() for e in expected]
        assert errors[k] < 0.01, (step, errors)
        seen.append(int(np.argmin(errors)))
        # Colour: blue over red, weighted by opacity, as the sprite cools.
        weight = image[..., 3].astype(np.float64)
        warmth.append((image[..., 2] * weight).sum() / max((image[..., 0] * weight).sum(), 1.0))
    assert seen == list(range(6)), "each age shows its own cell"
    cell_warmth = [(c[..., 2] * c[..., 3]).sum() / (c[..., 0] * c[..., 3]).sum() for c in cells]
    assert np.all(np.diff(cell_warmth) < 0) and np.all(np.diff(warmth) < 0), (cell_warmth, warmth)
