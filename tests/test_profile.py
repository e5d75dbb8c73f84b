"""``--profile``: the stage clock, the table a profiled render prints, and frames unchanged by profiling."""

import re
import subprocess
import sys

import pytest

import engine
from engine.app.discovery import load_scene
from engine.sim.timing import OTHER, StageClock

PRESET, SIZE, FRAMES = "cloth", (64, 36), 4  # springs, floor and cloth geometry, sprites: many kinds of stage
ROW = re.compile(r"^  (\S.*?)\s+(\d+\.\d\d)\s+(\d+\.\d)%\s+(\d+\.\d)$")


def render(out, *extra):
    args = ["render", PRESET, "--size", f"{SIZE[0]}x{SIZE[1]}", "--frames", str(FRAMES), "--arch", "cpu",
            "--quiet", "--out", str(out), *extra]
    result = subprocess.run([sys.executable, "-m", "engine", *args], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return result


def table_rows(stderr: str) -> dict[str, tuple[float, float]]:
    """The profile's rows: stage name -> (median ms, share %), the frame row left out."""
    rows = {}
    for line in stderr.splitlines():
        match = ROW.match(line)
        if match and match[1] != "frame":
            rows[match[1]] = (float(match[2]), float(match[3]))
    return rows


def expected_stages(world) -> set[str]:
    """The stages a world's frame runs through the frame loop, from what it was built with."""
    names = {"lifecycle", "motion", "camera", "sprites (additive)", "resolve", "image to host",
             "write: hand-off to the writer", OTHER}
    optional = {"network_stage": ["networks"], "gravitation": ["gravitation"], "translucent": ["translucent (sorted)"],
                "bloom": ["bloom"], "geometry": ["geometry: rasterise", "geometry: shade"]}
    for attribute, stages in optional.items():
        if getattr(world, attribute) is not None:
            names.update(stages)
    return names


@pytest.fixture(scope="module")
def profiled(tmp_path_factory):
    out = tmp_path_factory.mktemp("profiled")
    return out, render(out, "--profile")


def test_a_profiled_render_prints_every_stage_of_its_scene_and_shares_that_add_up(profiled):
    _, result = profiled
    table = re.compile(r"^profile ", re.MULTILINE)
    assert table.search(result.stderr) and not table.search(result.stdout), "the table goes to stderr"
    rows = table_rows(result.stderr)
    world = engine.build(load_scene(PRESET), *SIZE)  # builds the stages; compiles nothing
    assert set(rows) == expected_stages(world)
    assert "networks" in rows and "geometry: shade" in rows, "the cloth's own stages"
    assert all(ms >= 0.0 and share >= 0.0 for ms, share in rows.values())
    # Shares are of the timed frames' total time and "other" holds the rest of
    # each frame, so they add up to 100 % exactly but for printing: each is
    # rounded to 0.1 %, so the sum is off by at most 0.05 % a row.
    assert sum(share for _, share in rows.values()) == pytest.approx(100.0, abs=0.05 * len(rows) + 1e-9)
    assert f"{FRAMES - 1} frames after the first" in result.stderr
    assert "encoding and writing png" in result.stderr


def test_profiling_leaves_every_frame_byte_identical(profiled, tmp_path):
    profiled_out, _ = profiled
    render(tmp_path)
    names = sorted(p.name for p in tmp_path.glob("frame_*.png"))
    assert len(names) == FRAMES
    for name in names:
        assert (tmp_path / name).read_bytes() == (profiled_out / name).read_bytes(), name


def test_kernel_profile_adds_taichis_table(tmp_path):
    result = render(tmp_path, "--profile=kernels")
    assert "geometry: rasterise" in result.stderr and "Kernel Profiler" in result.stderr


def test_the_clock_does_nothing_when_off():
    clock = StageClock()
    assert clock.stage("a") is clock.stage("b") is clock.frame(), "one shared null context"
    with clock.frame():
        with clock.stage("a"):
            pass
    assert clock.meters == {} and clock.frame_ms.count == 0 and clock.frame_ms.first is None


def test_the_clock_leaves_the_first_frame_out_and_its_shares_add_to_one():
    clock = StageClock(enabled=True)
    for _ in range(5):
        with clock.frame():
            with clock.stage("a"):
                sum(range(20_000))
            with clock.stage("b"):
                sum(range(5_000))
            with clock.stage("a"):  # a stage run twice in a frame counts both
                pass
    summary = clock.summary()
    assert summary["frames"] == 4 and summary["first_frame_ms"] > 0
    assert [s["name"] for s in summary["stages"]] == ["a", "b", OTHER]
    assert sum(s["share"] for s in summary["stages"]) == pytest.approx(1.0, rel=1e-9)
    assert all(s["first_ms"] > 0 for s in summary["stages"][:2])
