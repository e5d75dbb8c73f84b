"""Beyond one machine: split renders and wedges on a local Ray, byte for byte the serial renders.

One local Ray (two CPUs, loopback only, no dashboard) serves the whole file;
the commands run in this process (``engine.app.cli.main``) and find it
connected. Faults are real: a worker process ends itself in the middle of a
chunk (the ``EMBER_FAULT_EXIT`` hook), and Ctrl-C is a real SIGINT to this
process, sent at a chosen point of the driver rather than after a delay.
"""

import hashlib
import json
import os
import signal

import numpy as np
import pytest
from PIL import Image

from engine.app import cli, cluster, split_render, wedge

ray = pytest.importorskip("ray")

WIDTH, HEIGHT = 96, 54
FRAMES = 12
COMMON = ["--size", f"{WIDTH}x{HEIGHT}", "--frames", str(FRAMES), "--arch", "cpu"]


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """The file's Ray: started once, as ``--workers 2`` starts one, and stopped at the end."""
    with cluster.Cluster(2, None, 1) as started:
        yield started


def ember(*args) -> int:
    return cli.main([str(a) for a in args])


def hashes(directory) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.glob("frame_*.png"))}


def assert_whole(directory) -> None:
    for path in directory.glob("frame_*.png"):
        with Image.open(path) as image:
            image.verify()
    assert not list(directory.glob("*.tmp"))


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """Serial renders of fountain and rope: the frames every split must reproduce."""
    root = tmp_path_factory.mktemp("serial")
    found = {}
    for preset in ("fountain", "rope"):
        assert ember("render", preset, *COMMON, "--out", root / preset) == 0
        found[preset] = hashes(root / preset)
        assert len(found[preset]) == FRAMES
    return found


def test_values_chunks_and_sizes():
    assert wedge.split_values("(0,-3,0),(0,-9.8,0)") == ["(0,-3,0)", "(0,-9.8,0)"]
    assert wedge.split_values("'Uniform(1, 3)',2") == ["'Uniform(1, 3)'", "2"]
    assert wedge.parse_vary("seed=1..4") == ("seed", ["1", "2", "3", "4"])
    assert split_render.plan_chunks([0, 1, 2, 3, 4, 7, 8], 2) == [(0, 2), (2, 2), (4, 1), (7, 2)]
    assert split_render.chunk_frames(10_000, 64, 1920, 1080) == 40  # four chunks a worker
    assert split_render.chunk_frames(10_000, 2, 1920, 1080) == 64  # 512 MiB of frames at most
    assert split_render.chunk_frames(5, 8, 96, 54) == 1


def test_split_render_of_particles_is_the_serial_render(serial, tmp_path, capsys):
    out = tmp_path / "fountain"
    assert ember("render", "fountain", *COMMON, "--out", out, "--workers", 2, "--chunk", 3) == 0
    text = capsys.readouterr().out
    assert hashes(out) == serial["fountain"]
    manifest = json.loads((out / split_render.MANIFEST_NAME).read_text())
    assert manifest["sha256"] == serial["fountain"] and len(manifest["chunks"]) == 4
    assert "speed-up" in text and "CPU-s over the workers" in text and "chunk start" in text


# The workers keep their fountain world between commands, so this runs before the fault test, whose
# environment (the hook) makes Ray start workers of its own.
def test_ctrl_c_keeps_whole_frames_exits_130_and_resume_completes_them(serial, tmp_path, monkeypatch, capsys):
    out = tmp_path / "stopped"
    write = split_render.write_bytes_atomically
    calls = []

    def write_then_interrupt(path, data):
        write(path, data)
        calls.append(path)
        if [p.name.startswith("frame_") for p in calls].count(True) == 1 and path.name.startswith("frame_"):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C, once the first frame is on disk

    monkeypatch.setattr(split_render, "write_bytes_atomically", write_then_interrupt)
    assert ember("render", "fountain", *COMMON, "--out", out, "--workers", 2, "--chunk", 2) == 130
    text = capsys.readouterr().out
    assert "stopped       by SIGINT" in text and "speed-up" in text
    kept = hashes(out)
    assert 0 < len(kept) < FRAMES
    assert all(serial["fountain"][name] == digest for name, digest in kept.items())
    assert_whole(out)
    monkeypatch.setattr(split_render, "write_bytes_atomically", write)
    (out / sorted(kept)[0]).write_bytes(b"not the frame")  # a damaged frame is rendered again, not kept
    assert ember("render", "fountain", "--out", out, "--workers", 2, "--resume") == 0
    assert f"{len(kept) - 1} kept from before" in capsys.readouterr().out
    assert hashes(out) == serial["fountain"]


def test_a_killed_worker_is_retried_and_the_spring_network_split_is_the_serial_render(serial, tmp_path, monkeypatch,
                                                                                       capsys):
    marker = tmp_path / "killed"
    monkeypatch.setenv(cluster.FAULT_VARIABLE, f"{marker}@7")  # the task of frames 6-8 dies after frame 7
    out = tmp_path / "rope"
    assert ember("render", "rope", *COMMON, "--out", out, "--workers", 2, "--chunk", 3) == 0
    assert marker.exists(), "the fault hook never fired"
    assert hashes(out) == serial["rope"]
    assert_whole(out)


VARY = ["--vary", "kinds.droplet.drag.area=1e-4,4e-4", "--vary", "seed=1..2"]


@pytest.fixture(scope="module")
def wedged(tmp_path_factory):
    out = tmp_path_factory.mktemp("wedge") / "fountain_wedge"
    assert ember("wedge", "fountain", *VARY, *COMMON, "--out", out, "--workers", 2, "--sheet-frames", "5,-1") == 0
    return out


def test_wedge_manifest_and_sheet(wedged):
    manifest = json.loads((wedged / wedge.MANIFEST_NAME).read_text())
    names = [v["name"] for v in manifest["variants"]]
    assert names == ["area=1e-4_seed=1", "area=1e-4_seed=2", "area=4e-4_seed=1", "area=4e-4_seed=2"]
    for entry in manifest["variants"]:
        assert entry["frames"] == FRAMES and entry["complete"] and entry["seed"] == int(entry["overrides"]["seed"])
        assert entry["seconds"] > 0 and entry["health"].endswith("non-finite")
        assert entry["sha256"] == hashes(wedged / entry["path"]) and len(entry["sha256"]) == FRAMES
    assert len({json.dumps(e["sha256"]) for e in manifest["variants"]}) == 4  # every variant differs
    assert manifest["sheet_frames"] == [5, FRAMES - 1]
    with Image.open(wedged / wedge.SHEET_NAME) as sheet:
        pixels = np.asarray(sheet.convert("RGB"))
    # Two columns (the seeds) of two tiles each, two rows (the areas), headings above and to the left.
    assert sheet.width > 4 * WIDTH and sheet.height > 2 * HEIGHT
    assert pixels.std() > 5


def test_a_variant_is_the_render_with_its_values_and_the_in_process_wedge_agrees(wedged, tmp_path, monkeypatch,
                                                                                  capsys):
    manifest = json.loads((wedged / wedge.MANIFEST_NAME).read_text())
    entry = manifest["variants"][2]
    out = tmp_path / "render"
    sets = [a for key, value in entry["overrides"].items() for a in ("--set", f"{key}={value}")]
    assert ember("render", "fountain", *COMMON, *sets, "--out", out) == 0
    assert hashes(out) == entry["sha256"]
    monkeypatch.setattr(cluster, "available", lambda: False)  # one worker needs no Ray
    local = tmp_path / "local"
    assert ember("wedge", "fountain", "--vary", "kinds.droplet.drag.area=4e-4", "--vary", "seed=2", *COMMON,
                 "--out", local) == 0
    assert "in turn in this process" in capsys.readouterr().out
    in_process = json.loads((local / wedge.MANIFEST_NAME).read_text())["variants"]
    assert [v["sha256"] for v in in_process] == [manifest["variants"][3]["sha256"]]


def test_wedge_resume_keeps_the_variants_whose_files_match(wedged, capsys):
    assert ember("wedge", "fountain", *VARY, "--arch", "cpu", "--out", wedged, "--workers", 2,
                 "--sheet-frames", "5,-1", "--resume") == 0
    assert "0 rendered, 4 kept of 4" in capsys.readouterr().out
    entry = json.loads((wedged / wedge.MANIFEST_NAME).read_text())["variants"][1]
    assert wedge.files_match(wedged, entry)
    frame = wedged / entry["path"] / "frame_0003.png"
    whole = frame.read_bytes()
    frame.write_bytes(whole[:-1])  # one byte short: that variant would be rendered again
    assert not wedge.files_match(wedged, entry)
    frame.write_bytes(whole)


def test_bad_vary_values_are_refused_one_line_each(tmp_path, capsys):
    out = tmp_path / "bad"
    assert ember("wedge", "fountain", "--vary", "emitters.0.rate=5,-1,bogus", "--vary", "seed=3..1",
                 *COMMON, "--out", out) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert len(errors) == 3, errors
    assert any("seed" in line and "empty" in line for line in errors)
    assert any("rate=-1" in line for line in errors) and any("rate=bogus" in line for line in errors)
    assert not out.exists()


@pytest.mark.parametrize("args", [
    ["render", "fountain", "--workers", "2"],
    ["render", "fountain", "--ray", "10.0.0.1:6379"],
    ["wedge", "fountain", "--vary", "seed=1,2", "--workers", "2"],
])
def test_without_ray_workers_are_refused_with_the_install_command(args, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cluster, "available", lambda: False)
    assert ember(*args, "--out", tmp_path / "out") == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 1 and cluster.INSTALL_HINT in errors[0]
    assert not (tmp_path / "out").exists()
