"""``ember preview PRESET``: play an effect in a window, in real time, with Taichi's GUI.

Keys: space pauses and resumes, ``r`` starts over, escape (or closing the
window) quits. The effect starts over by itself after ``--frames`` frames
(default: the preset's duration). Playback is paced to the scene's frame
rate; a scene that simulates slower than that plays slower.

Where there is no display (on Linux and other X11 systems: ``DISPLAY`` is
not set) the command says so in one line and exits with 2 before Taichi's
GUI is touched, since ``ti.GUI`` fails there with a long native error.
"""

from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import taichi as ti

from engine.app import runtime
from engine.app.frames import prepare_scene
from engine.app.options import parse_size
from engine.app.render_job import playback_problems, requested_fps
from engine.build import checkpoint
from engine.build.world import build
from engine.errors import EffectError, EmberError, raise_all
from engine.scene.params import collect_overrides
from engine.scene.spec import Scene

#: Window size when ``--size`` is not given.
DEFAULT_SIZE = "960x540"

NO_DISPLAY = "no display (DISPLAY is not set); ember preview needs a window, try ember render"


def check_display(environ=None, platform: str | None = None) -> None:
    """Raise the one-line no-display error unless a window can open.

    Windows and macOS always have one; elsewhere ``ti.GUI`` draws through
    X11, which needs ``DISPLAY`` (Wayland desktops provide it through
    XWayland).
    """
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith(("win", "darwin")):
        return
    if not environ.get("DISPLAY"):
        raise EmberError(NO_DISPLAY)


@dataclass
class PreviewJob:
    """A checked ``ember preview``."""

    scene: Scene
    width: int
    height: int
    seed: int | None
    frames: int  # frames before it starts over
    arch: str
    threads: int | None
    integrator: str | None
    precision: str = "f32"  # the simulation's float type (engine.sim.precision)


def prepare(args) -> PreviewJob:
    """Check an ``ember preview`` command line: the display first, then every option, one line each."""
    check_display()
    problems = playback_problems(args)
    width = height = None
    try:
        width, height = parse_size(args.size or DEFAULT_SIZE)
    except EmberError as error:
        problems.append(str(error))
    scene = None
    try:
        overrides = collect_overrides(args.config, args.set)
        scene = prepare_scene(args.preset, overrides, fps=requested_fps(args), integrator=args.integrator,
                              substeps=args.substeps)
    except EffectError:
        raise  # a failing effect file: its own traceback, alone
    except EmberError as error:
        problems += error.problems
    raise_all(problems)
    frames = args.frames or max(1, round(scene.duration * scene.fps))
    return PreviewJob(scene, width, height, args.seed, frames, args.arch, args.threads, args.integrator,
                      getattr(args, "precision", "f32"))


def to_gui(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8, row 0 at the top -> (W, H, 3) for ``ti.GUI.set_image`` (x right, y up)."""
    return np.ascontiguousarray(np.flipud(image).transpose(1, 0, 2))


def run(job: PreviewJob, limit: int | None = None) -> int:
    """Open the window and play until escape or the window closes; the exit code.

    Args:
        limit: quit after this many frames have been shown (``None``: only on a key).
    """
    backend = runtime.init(job.arch, threads=job.threads, precision=job.precision)
    options = {"integrator": job.integrator} if job.integrator else {}
    world = build(job.scene, job.width, job.height, seed=job.seed, **options)
    with tempfile.TemporaryDirectory(prefix="ember-preview-") as folder:
        start = checkpoint.save(world, Path(folder) / "start.npz")  # "r" and the loop restore it
        title = f"ember preview: {job.scene.name}"
        gui = ti.GUI(title, res=(job.width, job.height))
        gui.fps_limit = job.scene.fps
        print(f"previewing {job.scene.name} at {job.width}x{job.height} on {backend}: "
              "space pauses, r starts over, escape quits")
        paused, shown, image = False, 0, None
        while gui.running:
            for event in gui.get_events(ti.GUI.PRESS):
                if event.key in (ti.GUI.ESCAPE, ti.GUI.EXIT):
                    gui.running = False
                elif event.key == ti.GUI.SPACE:
                    paused = not paused
                elif event.key == "r":
                    checkpoint.restore(world, start)
                    image = None
            if not gui.running:
                break
            if world.frame >= job.frames:
                checkpoint.restore(world, start)
            if image is None or not paused:
                world.step()
                image = world.render()
            gui.set_image(to_gui(image))
            if paused:
                gui.text("paused", pos=(0.02, 0.97), font_size=16, color=0xDDDDDD)
            gui.show()
            shown += 1
            if limit is not None and shown >= limit:
                break
        gui.close()
    return 0
