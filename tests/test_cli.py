"""The command line: listing, showing, rendering, and one-line errors for bad input."""

import os
import subprocess
import sys

import pytest

from engine.app.cli import main


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "engine", *args], capture_output=True, text=True, cwd=cwd)


def test_list_names_every_preset_with_a_description():
    result = run_cli("list")
    assert result.returncode == 0
    lines = dict(line.split(None, 1) for line in result.stdout.strip().splitlines())
    assert "fireworks" in lines and "fountain" in lines
    assert all(len(text) > 20 for text in lines.values())


def test_show_lists_stages_attributes_and_parameters():
    result = run_cli("show", "fireworks", "--set", "capacity=5000")
    assert result.returncode == 0, result.stderr
    stages, _, parameters = result.stdout.partition("\nparameters")
    assert "spawn on death" in stages and "render: sprites" in stages
    assert "spring" not in stages and "collide" not in stages, "fireworks compile no springs and no colliders"
    assert "bytes per particle" in stages and "position" in stages
    rows = {line.split()[0]: line.split()[1:] for line in parameters.strip().splitlines()[1:]}
    assert rows["capacity"][:3] == ["5000", "(preset:", "120000)"] and rows["capacity"][-1] == "particles"
    assert rows["kinds.rocket.mass"] == ["0.3", "kg"]
    assert rows["emitters.launcher.rate"] == ["1.6", "1/s"]
    assert rows["gravity"] == ["0,", "-9.81,", "0", "m/s²"]


def test_render_writes_numbered_frames_and_a_summary(tmp_path):
    out = tmp_path / "frames"
    result = run_cli("render", "fountain", "--frames", "3", "--size", "64x36", "--arch", "cpu", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]
    for word in ("frames", "simulate", "render", "peak", "dropped"):
        assert word in result.stdout


@pytest.fixture
def read_only_dir(tmp_path):
    path = tmp_path / "locked"
    path.mkdir()
    path.chmod(0o500)
    yield path
    path.chmod(0o700)


BAD_INPUTS = [
    (["render", "nonesuch"], "unknown preset 'nonesuch'; known presets: "),
    (["render", "firework"], "unknown preset 'firework'; did you mean 'fireworks'? known presets: "),
    (["render", "fireworks", "--set", "emitters.launcher.rate=fast"],
     "--set emitters.launcher.rate=fast: takes a number (now "),
    (["render", "fireworks", "--frames", "0"], "frames must be at least 1"),
    (["render", "fireworks", "--frames", "-3"], "frames must be at least 1"),
    (["render", "fireworks", "--frames", "many"], "invalid int value"),
    (["render", "fireworks", "--size", "1280"], "size must look like WIDTHxHEIGHT"),
    (["render", "fireworks", "--size", "12x-4"], "size must look like WIDTHxHEIGHT"),
    (["render", "fireworks", "--size", "0x10"], "size must be between"),
    (["render", "fireworks", "--fps", "0"], "fps must be in"),
    (["render", "fireworks", "--seed", "-1"], "seed must be in"),
    (["render", "fireworks", "--arch", "tpu"], "unknown arch 'tpu'"),
    (["render", "fireworks", "--profile=often"], "invalid choice: 'often'"),
    (["render", "./missing_effect.py"], "no effect file"),
    (["frobnicate"], "invalid choice"),
]


@pytest.mark.parametrize("args, message", BAD_INPUTS)
def test_bad_input_is_one_line_and_exit_code_2_and_writes_nothing(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err
    assert err.count("\n") == 1, "one line"
    assert list(tmp_path.iterdir()) == [], "nothing written"


def test_unwritable_output_folder(read_only_dir, capsys):
    if os.geteuid() == 0:
        pytest.skip("root may write anywhere")
    assert main(["render", "fireworks", "--out", str(read_only_dir / "sub")]) == 2
    assert "not writable" in capsys.readouterr().err


def test_output_folder_the_system_refuses():
    """/proc refuses new folders even to root: the failure comes from mkdir itself."""
    result = run_cli("render", "fountain", "--frames", "1", "--size", "32x18", "--arch", "cpu",
                     "--out", "/proc/ember-frames")
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr


def test_output_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("")
    assert main(["render", "fireworks", "--out", str(target)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["render", "fireworks", "--out", str(target / "below")]) == 2
    assert "cannot create output folder" in capsys.readouterr().err


def test_errors_reach_the_shell_without_a_traceback(tmp_path):
    result = run_cli("render", "fireworks", "--size", "big", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr == "error: size must look like WIDTHxHEIGHT, e.g. 1280x720; got 'big'\n"
    assert "Traceback" not in result.stdout + result.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_command_line_says_nothing_of_taichi_unless_asked(tmp_path):
    """Taichi prints its version banner at import and the arch at start-up: ember keeps both to itself,
    shows the second with --verbose, and --quiet prints nothing at all."""
    helped = run_cli("--help", cwd=tmp_path)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: ember")
    assert "[Taichi]" not in helped.stdout + helped.stderr
    quiet = run_cli("render", "fireworks", "--size", "32x18", "--frames", "2", "--arch", "cpu", "--quiet",
                    "--out", str(tmp_path / "quiet"), cwd=tmp_path)
    assert quiet.returncode == 0 and (quiet.stdout, quiet.stderr) == ("", "")
    assert len(list((tmp_path / "quiet").glob("frame_*.png"))) == 2
    told = run_cli("--verbose", "render", "fireworks", "--size", "32x18", "--frames", "1", "--arch", "cpu",
                   "--out", str(tmp_path / "told"), cwd=tmp_path)
    assert told.returncode == 0 and "[Taichi] Starting on arch=" in told.stdout
    assert "frames        1 in" in told.stdout
