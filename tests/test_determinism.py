"""The same seed gives byte-identical frames whatever the thread count."""

import hashlib
import subprocess
import sys

import pytest


def render(tmp_path, preset, threads, seed=3):
    out = tmp_path / f"{preset}-{threads}-{seed}"
    # Frame counts chosen so that spawn on death (fireworks) and on contact
    # (fountain) have fired by the last frames, and smoke puffs overlap.
    frames = {"fireworks": 66, "fountain": 40, "cloth": 30, "smoke": 45}[preset]
    subprocess.run([sys.executable, "-m", "engine", "render", preset, "--frames", str(frames), "--size", "96x54",
                    "--threads", str(threads), "--arch", "cpu", "--seed", str(seed), "--quiet", "--out", str(out)],
                   check=True, capture_output=True)
    return [hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.glob("frame_*.png"))]


@pytest.mark.parametrize("preset", ["fireworks", "fountain", "cloth", "smoke"])
def test_frames_identical_with_one_and_two_threads(tmp_path, preset):
    one = render(tmp_path, preset, threads=1)
    two = render(tmp_path, preset, threads=2)
    assert len(one) > 0 and one == two
    assert len(set(one)) > len(one) // 2, "frames should differ from each other"


def test_another_seed_gives_other_frames(tmp_path):
    assert render(tmp_path, "fountain", threads=2, seed=3)[-1] != render(tmp_path, "fountain", threads=2, seed=4)[-1]
