"""Explicit Taichi start-up: the only place the engine chooses a backend.

Nothing in ``engine`` calls ``ti.init`` at import; the CLI and the tests call
:func:`init` once before building a scene.
"""

from __future__ import annotations

import contextlib
import io
import os

import taichi as ti
from taichi._lib import core as _taichi_core

from engine.app import taichi_frontend
from engine.errors import EmberError
from engine.sim.precision import PRECISIONS

#: GPU backends in the order ``auto`` and ``gpu`` try them, each with the
#: probe that says whether its driver loads. OpenGL is left out on purpose:
#: ``ti.init(arch=ti.opengl)`` crashes the process on machines without a
#: display instead of falling back.
_GPU_PROBES = (
    ("cuda", ti.cuda, _taichi_core.with_cuda),
    ("vulkan", ti.vulkan, _taichi_core.with_vulkan),
    ("metal", ti.metal, _taichi_core.with_metal),
)

#: The offline kernel cache's size [bytes] past which Taichi evicts a quarter of it, least recently
#: used first. Taichi's own 100 MB holds the kernels of a few scenes: the integrator report's
#: fill more (it compiled some again each time: 160 s instead of 106 s for ``--quick``), and the
#: test suite's about 300 MB.
OFFLINE_CACHE_BYTES = 1 << 30
_CACHE_CAP_VARIABLE = "TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES"

#: The program :func:`init` started last and its settings: asked again for the same, it keeps it.
_running: dict = {}

#: Whether ti.init may print its start-up line ("Starting on arch=...") (``ember --verbose``).
_speech = {"verbose": False}

#: Every value ``--arch`` accepts.
ARCHES = ("auto", "cpu", "gpu", "cuda", "vulkan", "metal")


def _choose_arch(arch: str):
    """Map an ``--arch`` name to a Taichi arch, probing drivers for GPUs."""
    if arch == "cpu":
        return ti.cpu
    wanted = [p for p in _GPU_PROBES if arch in ("auto", "gpu", p[0])]
    ti.set_logging_level(ti.ERROR)  # a missing driver is an answer here, not a warning
    for _name, taichi_arch, available in wanted:
        if available():
            return taichi_arch
    if arch == "auto":
        return ti.cpu
    raise EmberError(f"arch {arch!r} is not available on this machine (try --arch cpu)")


def init(arch: str = "auto", threads: int | None = None, debug: bool = False, kernel_profiler: bool = False,
         precision: str = "f32") -> str:
    """Start Taichi on the chosen backend with the offline kernel cache on.

    Args:
        arch: one of :data:`ARCHES`; ``auto`` takes a GPU where one works,
            else the CPU.
        threads: CPU worker threads (``None``: all cores). Results do not
            depend on it; the determinism tests vary it.
        debug: Taichi's bounds-checked debug mode (slow), with Taichi's full
            source excerpts in its compile errors; otherwise those keep the
            file and line only (:mod:`engine.app.taichi_frontend`).
        kernel_profiler: Taichi's kernel profiler, which times every
            launch (``ember render --profile=kernels``; it slows launches).
        precision: ``"f32"`` (default) or ``"f64"``: the float type of every
            simulation field and kernel (Taichi's ``default_fp``; see
            :mod:`engine.sim.precision`).

    Called again with the same settings, it keeps the running Taichi
    program, and the worlds built on it (:mod:`engine.app.resident`); with
    other settings, or with the kernel profiler (whose counts start at zero),
    it starts a new program: build worlds after it.

    Returns:
        The name of the backend actually running (``"x64"``, ``"cuda"``, ...).
    """
    if arch not in ARCHES:
        raise EmberError(f"unknown arch {arch!r}; choose one of {', '.join(ARCHES)}")
    if threads is not None and threads < 1:
        raise EmberError(f"threads must be at least 1, got {threads}")
    if precision not in PRECISIONS:
        raise EmberError(f"unknown precision {precision!r}; choose f32 or f64")
    options = {"default_fp": PRECISIONS[precision], "offline_cache": True, "debug": debug, "log_level": ti.WARN,
               "kernel_profiler": kernel_profiler}
    if threads is not None:
        options["cpu_max_num_threads"] = threads
    if _CACHE_CAP_VARIABLE not in os.environ:  # a cap the user set is theirs
        options["offline_cache_max_size_of_files"] = OFFLINE_CACHE_BYTES
    chosen = _choose_arch(arch)
    settings = (chosen, tuple(sorted(options.items())))
    program = ti.lang.impl.get_runtime().prog
    if program is not None and not kernel_profiler and _running.get("program") is program \
            and _running.get("settings") == settings:
        return ti.lang.impl.current_cfg().arch.name  # the running program, and the worlds built on it
    _start(chosen, options, debug)
    _running.update(settings=settings)
    return ti.lang.impl.current_cfg().arch.name


def set_verbose(verbose: bool) -> None:
    """Let Taichi print its start-up line from the next :func:`init` on (``ember --verbose``), or not."""
    _speech["verbose"] = bool(verbose)


def _start(arch, options: dict, debug: bool) -> None:
    if _speech["verbose"]:
        ti.init(arch=arch, **{**options, "log_level": ti.INFO})
    else:
        with contextlib.redirect_stdout(io.StringIO()):  # ti.init prints the arch it starts on
            ti.init(arch=arch, **options)
    taichi_frontend.lighten(full_positions=debug)
    _running.update(program=ti.lang.impl.get_runtime().prog, start=(arch, options, debug))


def restart() -> None:
    """A new Taichi program with the settings :func:`init` started the running one with.

    Its fields are numbered from zero again, so the kernels a build compiles get the same
    offline-cache keys whatever the process built before (the keys hold the fields' ids). Every
    world built before is gone with the old program.
    """
    if "start" not in _running:
        raise EmberError("Taichi is not started: call engine.init first")
    _start(*_running["start"])
