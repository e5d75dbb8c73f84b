"""``ember preview``: a plain error without a display, checked input, and a real window under Xvfb where it exists."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from engine.app.preview import NO_DISPLAY, check_display, to_gui
from engine.errors import EmberError


def ember(*args, env):
    """``ember --verbose ARGS``: with --verbose, Taichi says when it starts, so a test can tell it did not."""
    return subprocess.run([sys.executable, "-m", "engine", "--verbose", *args], capture_output=True, text=True,
                          env=env, timeout=300)


def without_display():
    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def test_without_a_display_it_says_so_in_one_line_before_taichi_starts():
    result = ember("preview", "fireworks", env=without_display())
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"error: {NO_DISPLAY}"]
    assert NO_DISPLAY == "no display (DISPLAY is not set); ember preview needs a window, try ember render"
    # Neither Taichi's runtime nor its GUI was started.
    assert "Starting on arch" not in result.stdout + result.stderr and "GUI" not in result.stderr


def test_the_display_check_by_platform():
    with pytest.raises(EmberError, match="no display"):
        check_display({}, "linux")
    with pytest.raises(EmberError, match="no display"):
        check_display({"DISPLAY": ""}, "linux")
    check_display({"DISPLAY": ":0"}, "linux")
    check_display({}, "darwin")
    check_display({}, "win32")


@pytest.mark.parametrize("args, message", [
    (["nonesuch"], "unknown preset 'nonesuch'"),
    (["fireworks", "--frames", "0"], "frames must be at least 1"),
    (["fireworks", "--size", "big"], "size must look like WIDTHxHEIGHT"),
    (["fireworks", "--set", "kinds.rocket.lifspan=2"], "did you mean 'kinds.rocket.lifespan'"),
])
def test_bad_input_is_refused_before_any_window(args, message):
    # A display that does not exist: the options are checked before anything would connect to it.
    result = ember("preview", *args, env={**without_display(), "DISPLAY": ":4242"})
    assert result.returncode == 2, result.stderr
    assert any(line.startswith("error: ") and message in line for line in result.stderr.splitlines()), result.stderr
    assert "Starting on arch" not in result.stdout + result.stderr


def test_frames_are_turned_for_the_gui():
    image = np.zeros((4, 6, 3), np.uint8)
    image[0, 0] = (255, 0, 0)  # top-left in image rows
    image[3, 5] = (0, 255, 0)  # bottom-right
    shown = to_gui(image)
    assert shown.shape == (6, 4, 3) and shown.flags.c_contiguous
    # ti.GUI indexes [x, y] with y up: the top-left pixel is x = 0, y = height - 1.
    assert tuple(shown[0, 3]) == (255, 0, 0) and tuple(shown[5, 0]) == (0, 255, 0)


@pytest.mark.skipif(shutil.which("Xvfb") is None,
                    reason="Xvfb is not installed: no virtual display to open a window on")
def test_a_real_window_plays_under_xvfb():
    # -displayfd: Xvfb picks a free display and writes its number once it accepts connections.
    server = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        number = server.stdout.readline().strip()
        assert number.isdigit(), f"Xvfb did not start (exit {server.poll()})"
        display = f":{number}"
        # The command line's own path, stopped after a few frames shown (a user quits with escape).
        script = ("import sys; from engine.app.cli import _parser; from engine.app.preview import prepare, run; "
                  "job = prepare(_parser().parse_args(['preview', 'fountain', '--size', '160x90', '--frames', '4', "
                  "'--arch', 'cpu'])); sys.exit(run(job, limit=10))")
        env = {**without_display(), "DISPLAY": display}
        result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
        assert result.returncode == 0, result.stderr
        assert "previewing fountain at 160x90" in result.stdout
        # The keys, pressed by script: pause, resume, start over, and escape, which alone ends this one.
        keys = ("import sys, taichi as ti; from engine.app.cli import main\n"
                "presses = {2: ti.GUI.SPACE, 5: ti.GUI.SPACE, 7: 'r', 9: ti.GUI.ESCAPE}\n"
                "calls = [0]\n"
                "def get_events(self, *kinds):\n"
                "    calls[0] += 1\n"
                "    key = presses.get(calls[0])\n"
                "    if key is not None:\n"
                "        event = ti.GUI.Event(); event.key = key; event.type = ti.GUI.PRESS\n"
                "        yield event\n"
                "ti.GUI.get_events = get_events\n"
                "code = main(['preview', 'fountain', '--size', '160x90', '--arch', 'cpu'])\n"
                "print('calls', calls[0]); sys.exit(code)\n")
        result = subprocess.run([sys.executable, "-c", keys], capture_output=True, text=True, timeout=300, env=env)
        assert result.returncode == 0, result.stderr
        assert "calls 9" in result.stdout, "escape quit at once"
    finally:
        server.terminate()
        server.wait(timeout=10)
