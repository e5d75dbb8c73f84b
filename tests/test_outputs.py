"""Output formats: every one writes and reads back with its frame count, size and timing; transparency,
interruptions, contact sheets, the command line's refusals, and the NumPy frames API.

The renders run ``ember`` in this process (:func:`engine.app.cli.main`), which saves a Python and
Taichi start-up each; only the two tests that kill or signal a render start a process of their own.
"""

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from in_process import assert_refused, ember
from PIL import Image

import engine
from engine.app.cli import main
from engine.errors import EmberError
from engine.outputs import (
    ContactSheet,
    Mp4Video,
    PillowAnimation,
    PngSequence,
    chosen_frames,
    frame_durations,
    partial_path,
)
from engine.outputs.sheet import GAP, SHEET_COLUMNS, shrink
from engine.outputs.video import even_size, pad_to_even

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="MP4 needs the video extra (imageio-ffmpeg)")

WIDTH, HEIGHT, FRAMES = 96, 54, 16
# fountain: a gradient background and visible droplets from the first frames.
RENDER = ["render", "fountain", "--size", f"{WIDTH}x{HEIGHT}", "--frames", str(FRAMES), "--seed", "3",
          "--arch", "cpu"]


def png_frames(directory):
    return [np.asarray(Image.open(p)) for p in sorted(directory.glob("frame_*.png"))]


def animation_frames(path):
    """Every frame of a GIF, WebP or APNG as RGB(A) arrays, and each frame's duration [ms]."""
    frames, durations = [], []
    with Image.open(path) as image:
        for index in range(image.n_frames):
            image.seek(index)
            frames.append(np.asarray(image.convert("RGBA" if image.mode in ("RGBA", "LA", "PA") else "RGB")))
            durations.append(image.info.get("duration"))
    return frames, durations


def mp4_frames(path):
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    width, height = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader]
    return meta, frames


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    """The PNG frames the same command line renders: the reference for every other format."""
    out = tmp_path_factory.mktemp("sequence") / "frames"
    result = ember(*RENDER, "--out", str(out), "--contact-sheet")
    assert result.returncode == 0, result.stderr
    return out, png_frames(out)


def test_the_png_sequence_is_the_default_and_can_carry_a_contact_sheet(sequence):
    out, frames = sequence
    assert len(frames) == FRAMES and all(f.shape == (HEIGHT, WIDTH, 3) for f in frames)
    with Image.open(out / "contact_sheet.png") as sheet:
        tiles = np.asarray(sheet.convert("RGB"))
    # 12 of 16 frames, 4 to a row, tiles at full size (under the 320 px tile width).
    assert tiles.shape == (3 * HEIGHT + 4 * GAP, SHEET_COLUMNS * WIDTH + 5 * GAP, 3)
    wanted = chosen_frames(FRAMES)
    assert wanted[0] == 0 and wanted[-1] == FRAMES - 1 and len(wanted) == 12
    for slot, index in enumerate(wanted):
        row, column = divmod(slot, SHEET_COLUMNS)
        top, left = GAP + row * (HEIGHT + GAP), GAP + column * (WIDTH + GAP)
        # The label covers the tile's bottom-left corner; the top half is the frame itself, untouched.
        tile = tiles[top:top + HEIGHT // 2, left:left + WIDTH]
        assert np.array_equal(tile, frames[index][:HEIGHT // 2]), f"tile {slot} is frame {index}"


def test_a_resumed_sequence_fills_its_contact_sheet_from_the_frames_on_disk(sequence, tmp_path):
    out = tmp_path / "frames"
    first = ember(*RENDER, "--frames", "10", "--checkpoint-every", "5", "--out", str(out), "--contact-sheet")
    assert first.returncode == 0, first.stderr
    resumed = ember(*RENDER, "--resume", "--out", str(out), "--contact-sheet")
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming fountain at frame 10 of 16" in resumed.stdout
    with Image.open(out / "contact_sheet.png") as mine, Image.open(sequence[0] / "contact_sheet.png") as whole:
        assert np.array_equal(np.asarray(mine), np.asarray(whole)), "the same sheet as one uninterrupted render"


@pytest.mark.parametrize("name", ["gif", "webp", "apng"])
def test_pillow_animations_hold_every_frame_at_the_frame_rate(name, sequence, tmp_path):
    path = tmp_path / f"shot.{name}"
    result = ember(*RENDER, "--out", str(path))  # the format from the suffix
    assert result.returncode == 0, result.stderr
    assert f"{path}: {FRAMES} frames" in result.stdout
    assert not list(tmp_path.glob("*.tmp"))
    with Image.open(path) as image:
        assert image.n_frames == FRAMES and image.size == (WIDTH, HEIGHT)
        assert image.format == {"gif": "GIF", "webp": "WEBP", "apng": "PNG"}[name]
    frames, durations = animation_frames(path)
    # fountain runs at 30 fps: 33.3 ms a frame. Durations are whole units of the format (10 ms for GIF,
    # 1 ms otherwise), rounded cumulatively, so the total is within half a unit of 16 / 30 s.
    unit = 10 if name == "gif" else 1
    assert abs(sum(durations) - 1000 * FRAMES / 30) <= unit / 2 + 1e-9
    assert all(abs(d - 1000 / 30) < unit for d in durations)
    reference = sequence[1]
    errors = [np.abs(f.astype(int) - r).mean() for f, r in zip(frames, reference)]
    if name == "apng":
        assert all(np.array_equal(f, r) for f, r in zip(frames, reference)), "APNG is lossless"
    else:
        # GIF: 256 shared colours, dithered; WebP: lossy at quality 90. Both measured at about 1 level in
        # 255 on these frames; 3 levels would be a visible change of the image.
        assert max(errors) < 3.0, errors


def test_mp4_streams_every_frame_and_pads_odd_sizes(sequence, tmp_path):
    path = tmp_path / "shot.mp4"
    result = ember(*RENDER, "--format", "mp4", "--out", str(path))
    assert result.returncode == 0, result.stderr
    meta, frames = mp4_frames(path)
    assert meta["size"] == (WIDTH, HEIGHT) and len(frames) == FRAMES
    assert abs(meta["fps"] - 30) < 1e-6 and meta["codec"].startswith("h264")
    # yuv420p halves the chroma resolution, and x264 at crf 18 is near-lossless in luma: a mean error of a few
    # levels on these small frames (measured about 2); a wrong frame order or a colour swap gives tens.
    errors = [np.abs(f.astype(int) - r).mean() for f, r in zip(frames, sequence[1])]
    assert max(errors) < 6.0, errors

    odd = tmp_path / "odd.mp4"
    result = ember(*RENDER, "--size", "95x53", "--frames", "3", "--out", str(odd))
    assert result.returncode == 0, result.stderr
    meta, frames = mp4_frames(odd)
    assert meta["size"] == (96, 54) and len(frames) == 3


def test_even_padding_repeats_the_edge():
    image = np.arange(3 * 5 * 3, dtype=np.uint8).reshape(3, 5, 3)
    padded = pad_to_even(image)
    assert padded.shape == (4, 6, 3) and even_size(5, 3) == (6, 4)
    assert np.array_equal(padded[:3, :5], image)
    assert np.array_equal(padded[3, :5], image[2]) and np.array_equal(padded[:3, 5], image[:, 4])
    assert pad_to_even(padded) is padded


@pytest.mark.parametrize("count, fps, unit", [(16, 30.0, 0.01), (100, 24.0, 0.001), (7, 50.0, 0.01), (3, 7.0, 0.001)])
def test_frame_durations_add_up_to_the_length(count, fps, unit):
    durations = frame_durations(count, fps, unit)
    assert len(durations) == count and all(d >= 1 for d in durations)
    assert sum(durations) == round(count / (fps * unit))
    assert max(durations) - min(durations) <= 1  # the rounding spread evenly, never bunched


def test_contact_sheet_picks_evenly_spaced_frames():
    assert chosen_frames(5) == [0, 1, 2, 3, 4]
    assert chosen_frames(100) == [0, 9, 18, 27, 36, 45, 54, 63, 72, 81, 90, 99]
    assert chosen_frames(13, 12)[0] == 0 and chosen_frames(13, 12)[-1] == 12 and len(chosen_frames(13, 12)) == 12
    assert shrink(np.zeros((720, 1280, 3), np.uint8)).size == (320, 180)


def rgba_frames(count, width=48, height=32):
    """A soft disc moving right on a fully transparent background: (count, h, w, 4) uint8, straight alpha."""
    y, x = np.mgrid[0:height, 0:width]
    frames = []
    for index in range(count):
        distance = np.hypot(x - 12 - 2 * index, y - height / 2)
        alpha = np.clip(255 * (1 - distance / 8), 0, 255).astype(np.uint8)
        frame = np.zeros((height, width, 4), np.uint8)
        frame[..., :3] = (255, 160, 40)
        frame[..., 3] = alpha
        frame[alpha == 0, :3] = 0
        frames.append(frame)
    return frames


@pytest.mark.parametrize("name", ["webp", "apng", "png"])
def test_transparency_round_trips(name, tmp_path):
    frames = rgba_frames(6)
    if name == "png":
        with PngSequence(tmp_path) as sink:
            for index, frame in enumerate(frames):
                sink.put(index, frame)
        back = [np.asarray(Image.open(tmp_path / f"frame_{i:04d}.png")) for i in range(6)]
    else:
        path = tmp_path / f"a.{name}"
        with PillowAnimation(path, name, fps=24.0, planned=6) as sink:
            for index, frame in enumerate(frames):
                sink.put(index, frame)
        back, _ = animation_frames(path)
    assert len(back) == 6
    for frame, read in zip(frames, back):
        assert read.shape == frame.shape
        assert np.all(read[frame[..., 3] == 0, 3] == 0), "nothing drawn: alpha 0"
        if name == "webp":
            # Lossy colour, but WebP keeps alpha lossless by default; colour within the quality-90 error.
            assert np.array_equal(read[..., 3], frame[..., 3])
            opaque = frame[..., 3] == 255
            assert np.abs(read[opaque, :3].astype(int) - frame[opaque, :3]).mean() < 6
        else:
            assert np.array_equal(read, frame)


def test_transparent_render_leaves_the_background_out(tmp_path):
    if "transparent" not in engine.World.render.__code__.co_varnames:
        pytest.skip("World.render has no transparent keyword in this tree")
    path = tmp_path / "alpha.apng"
    # Fireworks: rockets and sparks on an empty night sky, no floor.
    result = ember("render", "fireworks", "--size", f"{WIDTH}x{HEIGHT}", "--frames", "60", "--seed", "3",
                   "--arch", "cpu", "--out", str(path), "--transparent")
    assert result.returncode == 0, result.stderr
    frames, _ = animation_frames(path)
    assert len(frames) == 60 and frames[-1].shape == (HEIGHT, WIDTH, 4)
    # Frame 20: three rockets climbing, a few pixels each (0.3 % of this frame); the sky is left out entirely.
    alpha = frames[20][..., 3]
    assert 0 < (alpha > 0).mean() < 0.02 and frames[20][alpha > 0, :3].max() > 0
    # Frame 59: a shell's glow spreads wide, yet the corners stay clear.
    assert all(frames[-1][y, x, 3] == 0 for y, x in ((0, 0), (0, -1), (-1, 0), (-1, -1)))


def test_a_transparent_sequence_resumes_transparent(tmp_path):
    if "transparent" not in engine.World.render.__code__.co_varnames:
        pytest.skip("World.render has no transparent keyword in this tree")
    out = tmp_path / "alpha"
    base = ["render", "fireworks", "--size", f"{WIDTH}x{HEIGHT}", "--seed", "3", "--arch", "cpu",
            "--out", str(out)]
    first = ember(*base, "--frames", "6", "--checkpoint-every", "3", "--transparent")
    assert first.returncode == 0, first.stderr
    resumed = ember(*base, "--frames", "9", "--resume")  # the checkpoint remembers the transparency
    assert resumed.returncode == 0, resumed.stderr
    assert [f.shape for f in png_frames(out)] == [(HEIGHT, WIDTH, 4)] * 9
    opaque = tmp_path / "opaque"
    assert ember(*base[:-1], str(opaque), "--frames", "3", "--checkpoint-every", "3").returncode == 0
    refused = ember(*base[:-1], str(opaque), "--frames", "6", "--resume", "--transparent")
    assert refused.returncode == 2
    assert "error: the frames before the checkpoint have a background; resume without --transparent" in refused.stderr


def test_an_error_while_rendering_leaves_no_file(tmp_path):
    path = tmp_path / "broken.gif"
    with pytest.raises(RuntimeError):
        with PillowAnimation(path, "gif", fps=30.0, planned=10) as sink:
            sink.put(0, np.zeros((8, 8, 3), np.uint8))
            raise RuntimeError("stopped in the middle")
    assert not path.exists() and not partial_path(path).exists()
    mp4 = tmp_path / "broken.mp4"
    with pytest.raises(RuntimeError):
        with Mp4Video(mp4, 30.0, 8, 8, planned=10) as sink:
            for index in range(4):
                sink.put(index, np.zeros((8, 8, 3), np.uint8))
            sink.flush()
            raise RuntimeError("stopped in the middle")
    assert not mp4.exists() and not partial_path(mp4).exists()


def test_a_contact_sheet_is_not_written_when_the_render_stops_short(tmp_path):
    path = tmp_path / "sheet.png"
    with ContactSheet(path, total=40, fps=30.0) as sheet:
        for index in range(20):
            sheet.put(index, np.zeros((9, 16, 3), np.uint8))
    assert not path.exists() and "stopped before frame 21" in sheet.report()


def start(*args):
    return subprocess.Popen([sys.executable, "-m", "engine", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for_size(path, process, size=1, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not (path.exists() and path.stat().st_size >= size):
        assert process.poll() is None, f"the render ended first: {process.communicate()}"
        assert time.monotonic() < deadline, f"no {path.name} after {timeout} s"
        time.sleep(0.02)


LONG = ["render", "fountain", "--size", "64x36", "--frames", "3000", "--arch", "cpu", "--threads", "1"]


def test_a_killed_mp4_render_leaves_no_file_under_the_final_name(tmp_path):
    path = tmp_path / "long.mp4"
    process = start(*LONG, "--out", str(path))
    wait_for_size(partial_path(path), process)  # ffmpeg has started the file: frames are flowing
    process.kill()
    process.communicate()
    assert not path.exists(), "a half-written video never carries the final name"
    # The next render to the same name clears the leftover and writes a whole file.
    result = ember(*LONG[:4], "--frames", "4", *LONG[6:], "--out", str(path))  # LONG but 4 frames
    assert result.returncode == 0, result.stderr
    assert path.exists() and not partial_path(path).exists()
    assert len(mp4_frames(path)[1]) == 4


def test_ctrl_c_finishes_the_video_with_the_frames_so_far(tmp_path):
    path = tmp_path / "long.mp4"
    process = start(*LONG, "--out", str(path))
    wait_for_size(partial_path(path), process)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "stopped       by SIGINT after frame" in stdout
    last = int(stdout.split("stopped       by SIGINT after frame ")[1].split(";")[0])
    assert len(mp4_frames(path)[1]) == last + 1 < 3000, "every frame rendered, and no more"
    assert f"{last + 1} of the 3000 planned" in stdout and not partial_path(path).exists()


class StopAfter:
    """Asks the frame loop to stop once it has seen ``frames`` frames, as a first Ctrl-C does."""

    def __init__(self, frames):
        self.frames, self.seen = frames, 0
        self.signal_name = "SIGINT"

    @property
    def requested(self):
        self.seen += 1
        return self.seen >= self.frames


def test_a_stopped_render_finishes_a_held_animation(tmp_path):
    from engine.app.frame_loop import render_sequence

    world = engine.build(engine.app.frames.prepare_scene("fountain"), 32, 18, seed=3)
    path = tmp_path / "short.webp"
    summary = render_sequence(world, 20, None, progress=False, stop=StopAfter(5),
                              output=PillowAnimation(path, "webp", 30.0, planned=20))
    assert summary.stopped == "SIGINT" and summary.frames == 5
    with Image.open(path) as image:
        assert image.n_frames == 5 and image.size == (32, 18)
    assert "5 of the 20 planned" in summary.lines()[-1] and not partial_path(path).exists()


BAD = [
    (["--format", "gif", "--transparent"], "--transparent needs an alpha channel, which gif lacks"),
    (["--format", "mp4", "--transparent"], "--transparent needs an alpha channel, which mp4 lacks"),
    (["--format", "gif", "--checkpoint-every", "5"], "--format gif cannot be resumed"),
    (["--format", "webp", "--resume"], "--resume continues a PNG sequence"),
    (["--out", "{tmp}/shot.png"], "a PNG sequence goes into a folder"),
    (["--format", "gif", "--out", "{tmp}/shot.mp4"], "has the suffix of mp4, but --format is gif"),
    (["--format", "gif", "--fps", "60"], "a GIF plays at most 50 fps"),
    (["--format", "apng", "--frames", "100000", "--size", "1920x1080"], "holds every frame in memory"),
    (["--out", "{tmp}/exists.gif"], "already exists; pass --overwrite"),
    (["--format", "gif", "--out", "{tmp}"], "is a folder, but --format gif writes one file"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_output_options_are_refused_in_one_line(args, message, tmp_path, capsys):
    (tmp_path / "exists.gif").write_bytes(b"earlier")
    assert_refused(args, message, tmp_path, capsys)


def test_mp4_without_the_extra_names_the_install_command(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails as if it were not installed
    assert main(["render", "fountain", "--format", "mp4", "--out", str(tmp_path / "x.mp4")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == \
        ["error: --format mp4 needs the imageio-ffmpeg package: pip install 'ember[video]'"]
    assert not list(tmp_path.iterdir())


def test_numpy_frames_are_the_rendered_pngs(sequence):
    frames = list(engine.frames("fountain", FRAMES, size=(WIDTH, HEIGHT), seed=3))
    assert len(frames) == FRAMES
    for index, (frame, written) in enumerate(zip(frames, sequence[1])):
        assert frame.dtype == np.uint8 and frame.shape == (HEIGHT, WIDTH, 3)
        assert np.array_equal(frame, written), f"frame {index}"


def test_numpy_frames_continue_a_world_and_check_their_input():
    world = engine.build(engine.app.frames.prepare_scene("fountain"), 32, 18, seed=3)
    first = list(engine.frames(world, 2))
    assert world.frame == 2 and len(first) == 2 and first[0].shape == (18, 32, 3)
    with pytest.raises(EmberError, match="leave out size"):
        engine.frames(world, 2, size=(64, 36))
    with pytest.raises(EmberError, match="count must be a whole number of frames"):
        engine.frames("fountain", 0)
    with pytest.raises(EmberError, match="width must be between"):
        engine.frames("fountain", 2, size=(0, 36))
    with pytest.raises(EmberError, match="unknown preset"):
        engine.frames("nonesuch", 2)
