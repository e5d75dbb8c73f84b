"""Interrupted renders leave only whole PNGs; resumed renders match uninterrupted ones byte for byte.

The renders that are killed or signalled are processes of their own; the others, and every render
that resumes one, run ``ember`` in this process (:func:`engine.app.cli.main`), which saves a Python
and Taichi start-up each.
"""

import hashlib
import os
import signal
import subprocess
import sys
import time

import pytest
from in_process import ember
from PIL import Image

WIDTH, HEIGHT = 96, 54
#: Long enough that the rockets of the first bursts have died and spawned their shells.
FRAMES = 54
RENDER = ["render", "fireworks", "--size", f"{WIDTH}x{HEIGHT}", "--arch", "cpu", "--seed", "3",
          "--threads", "2"]


def start(*args):
    return subprocess.Popen([sys.executable, "-m", "engine", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(path, process, timeout=120.0):
    """Block until ``path`` exists; fail if the render ends or takes too long first."""
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert process.poll() is None, f"the render ended before {path.name}: {process.communicate()}"
        assert time.monotonic() < deadline, f"no {path.name} after {timeout} s"
        time.sleep(0.02)


def hashes(directory):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.glob("frame_*.png"))}


def assert_whole_prefix(directory):
    """Every PNG decodes completely, and they are frames 0..n-1 with none missing. Returns n."""
    names = sorted(p.name for p in directory.glob("*.png"))
    assert names == [f"frame_{i:04d}.png" for i in range(len(names))]
    for name in names:
        with Image.open(directory / name) as image:
            image.verify()  # the whole file: chunks and checksums
        with Image.open(directory / name) as image:
            assert image.size == (WIDTH, HEIGHT) and image.load() is not None
    return len(names)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    result = ember(*RENDER, "--frames", str(FRAMES), "--out", str(out / "frames"))
    assert result.returncode == 0, result.stderr
    return hashes(out / "frames")


def test_killed_render_leaves_whole_pngs_and_resumes_byte_identical(tmp_path, uninterrupted):
    out = tmp_path / "frames"
    process = start(*RENDER, "--frames", str(FRAMES), "--out", str(out), "--checkpoint-every", "6")
    wait_for(out / "frame_0020.png", process)
    process.kill()  # SIGKILL: no handler runs, nothing is flushed
    process.communicate()
    assert process.returncode == -signal.SIGKILL
    written = assert_whole_prefix(out)
    assert 20 < written < FRAMES, "killed mid-run"
    assert (out / "checkpoint.npz").exists()

    # The interrupted folder is not silently reused...
    refused = ember(*RENDER, "--frames", str(FRAMES), "--out", str(out))
    assert refused.returncode == 2 and "already holds" in refused.stderr and "--resume" in refused.stderr
    # ...but continues from its checkpoint, which knows the size, seed and length.
    resumed = ember("render", "fireworks", "--arch", "cpu", "--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming fireworks at frame" in resumed.stdout and "resumed" in resumed.stdout
    assert not list(out.glob("*.tmp"))
    assert hashes(out) == uninterrupted


@pytest.mark.parametrize("which, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["ctrl-c", "sigterm"])
def test_a_signal_stops_after_the_frame_with_a_summary(which, code, tmp_path, uninterrupted):
    out = tmp_path / "frames"
    process = start(*RENDER, "--frames", str(FRAMES), "--out", str(out), "--checkpoint-every", "100")
    wait_for(out / "frame_0008.png", process)
    process.send_signal(which)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr
    assert f"stopped       by {signal.Signals(which).name} after frame" in stdout
    assert "frames " in stdout and "particles " in stdout, "the summary is printed"
    written = assert_whole_prefix(out)
    assert 8 < written < FRAMES and not list(out.glob("*.tmp"))
    assert f"after frame {written - 1};" in stdout, "every frame it rendered reached the disk"
    # It saved a checkpoint as it stopped, so nothing rendered is lost.
    assert "checkpoint    saved after frame" in stdout
    if which == signal.SIGTERM:
        return  # resuming is the same as after Ctrl-C
    resumed = ember(*RENDER, "--frames", str(FRAMES), "--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"at frame {written} of {FRAMES}" in resumed.stdout
    assert hashes(out) == uninterrupted


def test_overwrite_replaces_an_earlier_render(tmp_path):
    out = tmp_path / "frames"
    out.mkdir()
    for index in range(5):
        (out / f"frame_{index:04d}.png").write_bytes(b"old")
    (out / "frame_0005.png.tmp").write_bytes(b"partial")
    (out / "checkpoint.npz").write_bytes(b"old state")
    result = ember(*RENDER, "--frames", "2", "--out", str(out), "--overwrite")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["frame_0000.png", "frame_0001.png"]
    assert_whole_prefix(out)


def test_the_default_render_goes_into_an_empty_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = ember("render", "fountain", "--frames", "2", "--size", "32x18", "--arch", "cpu")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "renders" / "fountain").iterdir()) == ["frame_0000.png",
                                                                                     "frame_0001.png"]
    again = ember("render", "fountain", "--frames", "2", "--size", "32x18", "--arch", "cpu")
    assert again.returncode == 2
    # No checkpoint was kept, so --resume is not offered: it could not help.
    assert again.stderr == ("error: output folder renders/fountain/ already holds 2 frames from an earlier render; "
                            "pass --overwrite to replace them or choose another --out\n")
    assert os.listdir(tmp_path) == ["renders"]
    ember("render", "fountain", "--frames", "2", "--size", "32x18", "--arch", "cpu", "--overwrite",
          "--checkpoint-every", "1")
    kept = ember("render", "fountain", "--frames", "2", "--size", "32x18", "--arch", "cpu")
    assert kept.returncode == 2
    assert kept.stderr == ("error: output folder renders/fountain/ already holds 2 frames and a checkpoint from an "
                           "earlier render; pass --overwrite to replace them, --resume to continue from its "
                           "checkpoint, or choose another --out\n")
