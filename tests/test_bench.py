"""``ember bench``: it runs, its NumPy and plain Taichi counterparts agree with the engine, its JSON
has every figure.

No timing is asserted: the machine is shared and noisy. What can fail here
is a counterpart that no longer does the engine's work (the comparison
breaks its stated tolerance), a missing field, or a crash.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import engine
from bench import ballistic, ballistic_numpy, cloth, splatting, suite
from bench.measure import scaling_exponent
from engine.app.discovery import preset_names
from engine.outputs.png import FrameWriter, encode_png, frame_path

ROOT = Path(__file__).resolve().parent.parent
ROW_FIELDS = {"n", "simulate_ms", "render_ms", "numpy_ms", "taichi_ms", "speedup_vs_numpy", "speedup_vs_taichi",
              "particle_steps_per_s", "bytes_per_particle", "agreement", "taichi_agreement", "live"}
PRESET_FIELDS = {"fps", "simulate_ms", "render_ms", "live", "peak_live", "bytes_per_particle", "compile"}


@pytest.fixture(scope="module")
def quick_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    result = subprocess.run([sys.executable, "-m", "engine", "bench", "--quick", "--json", str(out)],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(out.read_text()), result.stdout


def test_quick_bench_runs_and_prints_the_table(quick_result):
    data, stdout = quick_result
    assert data["quick"] is True
    assert "| series | N | simulate ms" in stdout and "Copy bandwidth" in stdout


def test_every_counterpart_agrees_within_its_tolerance(quick_result):
    data, _ = quick_result
    rows = [r for s in data["series"].values() for r in s["rows"]]
    assert len(rows) >= 6
    for row in rows:
        for key in ("agreement", "taichi_agreement"):
            a = row[key]
            # Each tolerance is justified where it is defined (bench/ballistic.py, cloth.py, splatting.py).
            assert a["max_error"] <= a["tolerance"], (row["n"], key, a)
            assert a["ok"] and a["why"]
    assert data["agreement_ok"] is True


def test_targets_set_the_engine_beside_both_counterparts(quick_result):
    data, stdout = quick_result
    named = {t["target"] for t in data["targets"]}
    # --quick runs 1e4 and 1e5 particles, 32² and 64² cloth, 1e4 and 1e5 sprites.
    assert {"ballistic 1e4: within 1.5x of plain Taichi", "ballistic 1e5: >= plain Taichi",
            "ballistic 1e5: >= 1x expert NumPy", "cloth 64²: >= 2x expert NumPy", "cloth 64²: >= plain Taichi",
            "splatting 1e5: >= 2x expert NumPy", "splatting 1e5: >= plain Taichi"} <= named
    assert not any("5x NumPy" in t for t in named)  # against the old, naive NumPy: retired
    for row in (r for s in data["series"].values() for r in s["rows"]):
        assert row["speedup_vs_taichi"] == pytest.approx(row["taichi_ms"] / (row.get("splat_ms") or row["simulate_ms"]))
    assert "| × NumPy | × Taichi |" in stdout


def test_json_has_every_figure(quick_result):
    data, _ = quick_result
    assert data["copy_bandwidth_gb_s"] > 0
    assert {"platform", "cpus", "taichi", "numpy", "date"} <= set(data["machine"])
    assert set(data["series"]) == {"ballistic", "cloth", "splatting"}
    for name, series in data["series"].items():
        assert np.isfinite(series["scaling_exponent"]), name
        assert "compile" in series
        for row in series["rows"]:
            assert ROW_FIELDS <= set(row), (name, ROW_FIELDS - set(row))
            assert row["bytes_per_particle"] > 0 and row["numpy_ms"] > 0
    for row in data["series"]["ballistic"]["rows"]:
        assert {"update_ms", "bandwidth_bound_ms", "bandwidth_fraction", "gb_s"} <= set(row)
    assert {"splat_ms", "resolve_ms", "image_copy_ms"} <= set(data["series"]["splatting"]["rows"][0])
    assert data["series"]["ballistic"]["compile"]["cold_s"] > 0
    assert data["series"]["ballistic"]["compile"]["warm_s"] > 0
    assert set(data["presets"]) == set(preset_names())
    for name, preset in data["presets"].items():
        assert "error" not in preset, (name, preset.get("error"))
        assert preset["bytes_per_particle"] > 0 and preset["attributes"], name
    # --quick times the fireworks only; the full run times every preset.
    assert PRESET_FIELDS <= set(data["presets"]["fireworks"]), PRESET_FIELDS - set(data["presets"]["fireworks"])
    fireworks = data["fireworks_50k"]
    assert {"simulate_ms", "render_ms", "live", "written_fps", "sim_plus_render_ms"} <= set(fireworks)
    assert data["first_png"]["warm_cache_s"] > 0
    assert all({"target", "measured", "met"} <= set(t) for t in data["targets"])


def test_timed_presets_carry_a_stage_profile_and_print_their_slowest_stages(quick_result):
    data, stdout = quick_result
    profile = data["presets"]["fireworks"]["profile"]
    names = [s["name"] for s in profile["stages"]]
    assert {"lifecycle", "motion", "sprites (additive)", "resolve", "image to host"} <= set(names)
    assert profile["frames"] > 0 and sum(s["share"] for s in profile["stages"]) == pytest.approx(1.0)
    row = next(line for line in stdout.splitlines() if line.startswith("| fireworks | ") and " · " in line)
    assert row.count(" · ") == 2, "the three costliest stages"


# -- the counterparts in this process, at small sizes -------------------------------


def test_ballistic_counterparts_step_as_the_engine():
    world = engine.build(ballistic.scene(3000), 64, 36)
    world.step()
    agreements, _numpy_peer, taichi_peer = ballistic.check(world)
    taichi_peer.close()
    for agreement in agreements.values():
        # Tolerance: a few float32 roundings per operation (see ballistic.TOLERANCE).
        assert agreement.max_error <= agreement.tolerance, agreement
        # The check must have had contacts to compare, or the plane would go untested.
        assert int(re.search(r"\((\d+) met the plane", agreement.quantity).group(1)) > 0


def test_ballistic_numpy_blocks_do_not_change_the_step(monkeypatch):
    world = engine.build(ballistic.scene(2500), 64, 36)
    world.step()
    x, v, m = ballistic.state(world)
    c = ballistic.constants(world)
    whole = ballistic_numpy.BallisticNumpy(x, v, m, c)
    monkeypatch.setattr(ballistic_numpy, "BLOCK", 1000)  # three blocks, the last one short
    blocked = ballistic_numpy.BallisticNumpy(x, v, m, c)
    assert len(blocked._blocks) == 3
    assert whole.step() == blocked.step() > 0
    # Every operation is elementwise: the same bits, however the particles are split.
    assert np.array_equal(whole.positions(), blocked.positions())
    assert np.array_equal(whole.velocities(), blocked.velocities())


def test_ballistic_pool_holds_only_position_velocity_and_mass():
    world = engine.build(ballistic.scene(100), 64, 36)
    assert set(world.pool.attributes) == {"position", "velocity", "mass"}
    # 3 + 3 + 1 float32, the slot state (u8) and the free-stack entry (i32).
    assert world.pool.bytes_per_particle == 12 + 12 + 4 + 1 + 4


def test_cloth_counterparts_frame_as_the_engine():
    world = engine.build(cloth.scene(12), 64, 36)
    for _ in range(4):
        world.step()
    agreements, _numpy_peer, taichi_peers = cloth.check(world)
    for peer in taichi_peers.values():
        peer.close()
    # NumPy, and plain Taichi launched per substep and serially.
    assert {"numpy", "serial", "parallel", "taichi"} <= set(agreements)
    for agreement in agreements.values():
        # Tolerance: float32 state through 16 stiff substeps (see cloth.TOLERANCE).
        assert agreement.max_error <= agreement.tolerance, agreement


def test_splatting_counterparts_match_the_engine():
    world = engine.build(splatting.scene(2000, 160, 90), 160, 90)
    world.step()
    taichi_peer = splatting.counterpart(world)
    agreements = splatting.check(world, taichi_peer)
    # Something was drawn: the comparison is not of two empty images.
    assert taichi_peer.accumulated().sum() > 0
    taichi_peer.close()
    for agreement in agreements.values():
        # Tolerance: an ulp of the perspective divide and single fixed-point units (see splatting.TOLERANCE).
        assert agreement.max_error <= agreement.tolerance, agreement


def test_scaling_exponent_recovers_a_power_law():
    sizes = np.array([1e4, 1e5, 1e6])
    assert scaling_exponent(sizes, 3e-9 * sizes**1.0) == pytest.approx(1.0, abs=1e-9)
    assert scaling_exponent(sizes, 1e-12 * sizes**2) == pytest.approx(2.0, abs=1e-9)


# -- PNG output ----------------------------------------------------------------------


@pytest.mark.parametrize("channels", [3, 4])
def test_png_encoder_round_trips_through_pillow(tmp_path, channels):
    image = np.random.default_rng(channels).integers(0, 256, (37, 53, channels), dtype=np.uint8)
    path = tmp_path / "frame.png"
    path.write_bytes(encode_png(image))
    decoded = Image.open(path)
    assert decoded.mode == ("RGB" if channels == 3 else "RGBA")
    assert np.array_equal(np.asarray(decoded), image)


def test_frame_writer_bytes_do_not_depend_on_encoder_threads(tmp_path):
    rng = np.random.default_rng(5)
    frames = [rng.integers(0, 40, (90, 160, 3), dtype=np.uint8) for _ in range(6)]
    written = {}
    for threads in (1, 3):
        folder = tmp_path / str(threads)
        folder.mkdir()
        with FrameWriter(folder, threads=threads) as writer:
            for index, image in enumerate(frames):
                writer.put(index, image)
        assert writer.written == len(frames)
        written[threads] = [frame_path(folder, k).read_bytes() for k in range(len(frames))]
        assert not list(folder.glob("*.tmp"))
    assert written[1] == written[3]


def test_bench_refuses_a_json_path_it_cannot_write_before_measuring(tmp_path):
    missing = tmp_path / "no" / "such" / "bench.json"
    result = subprocess.run([sys.executable, "-m", "engine", "--verbose", "bench", "--quick", "--json", str(missing)],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"error: --json: folder {missing.parent} does not exist"]
    # Nothing measured: Taichi never started (with --verbose it says when it does).
    assert "Starting on arch" not in result.stdout + result.stderr


def test_preset_targets_take_the_slowest_and_the_median_preset():
    """Every preset at 30 fps and the median at 60, from the presets' own figures."""
    ballistic = {"n": 1_000_000, "simulate_ms": 5.0, "bandwidth_bound_ms": 2.0,
                 "speedup_vs_taichi": 1.0, "speedup_vs_numpy": 2.0}
    result = {"series": {"ballistic": {"rows": [ballistic]}, "cloth": {"rows": []}, "splatting": {"rows": []}},
              "presets": {name: {"fps": fps, "width": 1280, "height": 720}
                          for name, fps in (("a", 90.0), ("b", 40.0), ("c", 70.0), ("d", 20.0))},
              "fireworks_50k": {"width": 1280, "height": 720, "sim_plus_render_ms": 12.0, "live": 60_000,
                                "written_fps": 31.0},
              "first_png": {"size": "1280x720", "warm_cache_s": 1.0}}
    targets = {t["target"]: t for t in suite.targets(result)}
    slowest = targets["every preset >= 30 fps at 1280x720 (slowest: d)"]
    assert slowest["measured"] == 20.0 and not slowest["met"]
    median = targets["the median preset >= 60 fps"]
    assert median["measured"] == 55.0 and not median["met"]  # the median of 20, 40, 70, 90
    bound = targets["ballistic 1e6: whole frame within 2x of the bandwidth bound"]
    assert bound["measured"] == 2.5 and not bound["met"]
    assert targets["fireworks 1280x720, >= 50k live: simulate + render <= 16 ms"]["met"]
    assert targets["ember render writes >= 30 frames/s at that size"]["met"]
