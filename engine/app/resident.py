"""The resident world: a process keeps the last world it built, for the next job that builds the same.

Building a world costs seconds: Taichi's front end walks every kernel
again, even where its offline cache then spares the compiling, and the
cached machine code is loaded and linked (a fountain at 96x54: about 4
CPU-s before its first frame). Rewinding a built one costs milliseconds.
Jobs run one after another in one process often build the same thing: the
chunks of a split render in a worker, renders driven from Python or a
notebook (``engine.app.cli.main``), a test file. Each asks
:func:`world_for`: the same scene (by its digest), image size, seed and
build options, on the same Taichi program, get the resident world back,
rewound to its state as built; anything else is built anew, in a new
Taichi program, and becomes resident. One world is kept, so the memory
held is one job's. ``engine.frames`` builds its own world each call: its
frames are a generator, and two of them may be read in turn.

Rewinding restores the simulation state, the state a checkpoint holds
(:meth:`engine.build.world.World.state`, the time and the frame), and
gives the world a new stage clock. The renderer keeps what it remembers of
the frame it drew last, as it does from one frame to the next: the still
floor redraws what that frame covered, and everything when the camera
differs (:meth:`engine.render.geometry.GeometryRenderer.draw`), so no
frame changes; the tests render the same frames from a rewound world and
from a new one.
"""

from __future__ import annotations

import inspect

import taichi as ti

from engine.app import runtime
from engine.build import checkpoint
from engine.build.world import World, build
from engine.scene.params import scene_digest
from engine.scene.spec import Scene
from engine.sim.timing import StageClock

#: The resident world: {"key", "program", "world", "start" (its state as built, checkpoint bytes)}.
_resident: dict = {}


def world_for(scene: Scene, width: int, height: int, seed: int | None = None, **options) -> tuple[World, bool]:
    """A world of ``scene`` at frame 0, as :func:`engine.build.world.build` (same arguments) makes it,
    and whether it was built for this call (``False``: the resident world, rewound).

    Start Taichi (:func:`engine.app.runtime.init`) first: a world is resident in the program that
    built it, and a new program builds anew. A build starts a new program
    (:func:`engine.app.runtime.restart`): worlds built before in this process are gone.
    """
    given = inspect.signature(build).bind(scene, width, height, seed, **options)
    given.apply_defaults()  # a default named or left out is the same build
    key = (scene_digest(scene), *((name, value) for name, value in given.arguments.items() if name != "scene"))
    program = ti.lang.impl.get_runtime().prog
    if program is not None and _resident.get("program") is program and _resident.get("key") == key:
        world = _resident["world"]
        checkpoint.restore_bytes(world, _resident["start"], "as built")
        world.clock = StageClock()
        return world, False
    _resident.clear()
    # A new program for a new build, as a process that builds once has: its fields' ids, and so its
    # kernels' cache keys, do not depend on what this process built before (a split render's
    # worker takes chunks and wedge variants in whatever order they come). A program no field
    # tree was built on yet (destroyed ones still count) is as new: no second start-up (0.14 s).
    if program is None or program.get_snode_tree_size() > 0:
        runtime.restart()
    world = build(scene, width, height, seed=seed, **options)
    program = ti.lang.impl.get_runtime().prog
    _resident.update(key=key, program=program, world=world, start=checkpoint.to_bytes(world))
    return world, True


def forget() -> None:
    """Let the resident world go (its fields are freed once nothing else holds it)."""
    _resident.clear()
