"""Pre-roll: ``Scene(preroll=s)`` and ``--preroll`` simulate before the first frame, unseen. The shot's
frame k is the simulation's frame k + P of the same scene without it (P = round(preroll · fps)), the
camera's time starts at the first frame, and checkpoints and resumes carry it."""

import dataclasses

import numpy as np
import pytest
from in_process import ember
from PIL import Image

import engine
from engine import Orbit
from engine.app.discovery import load_scene
from engine.build import checkpoint
from engine.errors import EmberError

WIDTH, HEIGHT = 64, 36
PREROLL = 0.5  # s: 15 frames of the fountain at 30 fps


def test_the_shot_starts_where_the_simulation_without_pre_roll_is_p_frames_later():
    plain = load_scene("fountain")
    rolled = dataclasses.replace(plain, preroll=PREROLL)
    shot, reference = engine.build(rolled, WIDTH, HEIGHT, seed=2), engine.build(plain, WIDTH, HEIGHT, seed=2)
    skip = shot.preroll_frames
    assert skip == round(PREROLL * plain.fps) == 15
    for _ in range(skip):
        reference.step()
    for _ in range(3):
        shot.step()
        reference.step()
        # The same frame of simulation, bit for bit: the random streams are keyed by the frame since the start.
        np.testing.assert_array_equal(shot.pool.position.to_numpy(), reference.pool.position.to_numpy())
        assert shot.time == reference.time
        # The still camera sees the same image.
        np.testing.assert_array_equal(shot.render(), reference.render())
    assert shot.frame == 3 and reference.frame == skip + 3
    assert shot.stats()["alive"] > 0


def test_the_camera_s_time_starts_at_the_first_frame():
    orbiting = dataclasses.replace(load_scene("fountain"), camera=Orbit(center=(0.0, 1.0, 0.0), radius=6.0, period=4.0))
    shot = engine.build(dataclasses.replace(orbiting, preroll=PREROLL), WIDTH, HEIGHT)
    plain = engine.build(orbiting, WIDTH, HEIGHT)
    shot.step()
    plain.step()
    assert shot.clip_time == plain.clip_time == 1.0 / orbiting.fps
    assert shot.time == pytest.approx(plain.time + PREROLL)
    assert shot.render_linear().camera == plain.render_linear().camera


def test_a_resumed_pre_rolled_render_is_the_render_in_one_go_and_a_checkpoint_keeps_its_pre_roll(tmp_path):
    common = ["render", "fountain", "--size", f"{WIDTH}x{HEIGHT}", "--seed", "2", "--arch", "cpu",
              "--preroll", str(PREROLL)]
    whole = ember(*common, "--frames", "6", "--out", str(tmp_path / "whole"))
    assert whole.returncode == 0, whole.stderr
    assert "after a 0.5 s pre-roll" in whole.stdout
    first = ember(*common, "--frames", "3", "--checkpoint-every", "3", "--out", str(tmp_path / "parts"))
    assert first.returncode == 0, first.stderr
    resumed = ember(*common, "--frames", "6", "--resume", "--out", str(tmp_path / "parts"))
    assert resumed.returncode == 0, resumed.stderr
    for k in range(6):
        name = f"frame_{k:04d}.png"
        assert (tmp_path / "whole" / name).read_bytes() == (tmp_path / "parts" / name).read_bytes(), name
    # --preroll is --set preroll: the same frames.
    same = ember("render", "fountain", "--size", f"{WIDTH}x{HEIGHT}", "--seed", "2", "--arch", "cpu",
                 "--set", f"preroll={PREROLL}", "--frames", "2", "--out", str(tmp_path / "set"))
    assert same.returncode == 0, same.stderr
    assert np.array_equal(np.asarray(Image.open(tmp_path / "set" / "frame_0001.png")),
                          np.asarray(Image.open(tmp_path / "whole" / "frame_0001.png")))
    # The scene's digest holds the pre-roll: a world without it refuses the checkpoint.
    plain = engine.build(load_scene("fountain"), WIDTH, HEIGHT, seed=2)
    with pytest.raises(EmberError, match="scene"):
        checkpoint.restore(plain, tmp_path / "parts" / checkpoint.CHECKPOINT_NAME)


@pytest.mark.parametrize("value, message", [("-1", "preroll must be >= 0, got -1"),
                                            ("601", "preroll must be at most 600 s, got 601 s"),
                                            ("soon", "takes a number")])
def test_a_bad_pre_roll_is_refused_in_one_line(value, message, tmp_path):
    result = ember("render", "fountain", "--preroll", value, "--arch", "cpu", "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and message in result.stderr
    assert not (tmp_path / "out").exists()
