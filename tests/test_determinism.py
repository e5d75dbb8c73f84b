"""The same seed gives byte-identical frames whatever the thread count."""

import hashlib
import subprocess
import sys

import pytest


def render(tmp_path, preset, threads, seed=3):
    """SHA-256 of each frame ``ember render`` writes in a process of its own with ``threads`` threads."""
    out = tmp_path / f"{preset}-{threads}-{seed}"
    # Frame counts chosen so that spawn on death (fireworks) and on contact
    # (fountain) have fired by the last frames, smoke puffs overlap, and the sparks light the floor
    # (their light is summed with integer atomics in any thread order).
    frames = {"fireworks": 66, "fountain": 40, "cloth": 30, "smoke": 45, "sparks": 24}[preset]
    subprocess.run([sys.executable, "-m", "engine", "render", preset, "--frames", str(frames), "--size", "96x54",
                    "--threads", str(threads), "--arch", "cpu", "--seed", str(seed), "--quiet", "--out", str(out)],
                   check=True, capture_output=True)
    return [hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.glob("frame_*.png"))]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """``render``, each (preset, threads, seed) once for the whole file."""
    done = {}

    def hashes(preset, threads, seed=3):
        if (preset, threads, seed) not in done:
            done[preset, threads, seed] = render(tmp_path_factory.mktemp("frames"), preset, threads, seed)
        return done[preset, threads, seed]

    return hashes


@pytest.mark.parametrize("preset", ["fireworks", "fountain", "cloth", "smoke", "sparks"])
def test_frames_identical_with_one_and_two_threads(rendered, preset):
    one = rendered(preset, threads=1)
    two = rendered(preset, threads=2)
    assert len(one) > 0 and one == two
    assert len(set(one)) > len(one) // 2, "frames should differ from each other"


def test_another_seed_gives_other_frames(rendered):
    # Seed 3 with two threads is the fountain's render above.
    assert rendered("fountain", threads=2, seed=3)[-1] != rendered("fountain", threads=2, seed=4)[-1]
