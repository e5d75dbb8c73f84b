"""A frame of free particles: the lifecycle pass where it has work, then the motion.

Every path launches the lifecycle only in frames where
:meth:`engine.sim.lifecycle.Lifecycle.needed` (a host-side emitter schedule
and one scalar read), so a quiet frame is the motion's launch alone. How the
motion is launched is chosen once, when the world is built, from the
backend it is built for (:class:`FramePath`):

- **serial** (the CPU only, small pools): the motion loop runs on the
  launching thread. A parallel loop wakes the thread pool, 20-130 µs here
  (``shared/NOTES.md``), more than a small frame's work, and on the shared
  machine a woken thread may wait for a core while its partner idles.
- **parallel**: on the thread pool (or the GPU).
- **every frame**: parallel, with the lifecycle launched every frame as
  before it could be skipped: the reference the other two reproduce.

The paths give the same state to the byte (``tests/test_frame_paths.py``
forces each on the CPU). That is not automatic: fast math lets LLVM
reassociate sums, and it orders them by where their terms are computed, so
a loop compiled into another function may round otherwise. The serial
motion kernel wraps the very loop of the parallel one, with the kernel's
argument passed through as a template rather than copied, and matches it
on every preset. The lifecycle stays parallel: run serially, its spawning
phases, merged by Taichi into one function, were rounded otherwise on a few
particles of two presets.
"""

from enum import IntEnum

from engine.errors import EmberError

#: Backends whose kernels' top-level loops run on a CPU thread pool.
CPU_ARCHS = ("x64", "arm64")

#: Slot-substeps per frame (capacity × substeps) up to which a CPU runs the motion serially.
#: Measured on the 2 shared cores (load 3 to 5), a frame's time serially over in parallel,
#: medians of 3 runs: ballistic 10k 0.83, 20k 1.00, 50k 1.00; smoke (8k) 0.91; the tornado's
#: heavy kinds 3k 0.95, 9k 1.05, 30k 1.11; fountain 10k 1.02, confetti 10k 0.99.
SERIAL_WORK_LIMIT = 10_000


class FramePath(IntEnum):
    """How a world launches its particles' lifecycle and motion (a build option)."""

    AUTO = 0  # SERIAL on the CPU up to SERIAL_WORK_LIMIT slot-substeps, else PARALLEL
    SERIAL = 1
    PARALLEL = 2
    EVERY_FRAME = 3


def choose_path(path: FramePath, arch: str, work: int) -> FramePath:
    """The path a world built for ``arch`` (Taichi's arch name) takes, ``work`` slot-substeps a frame."""
    path = FramePath(path)
    if path is FramePath.AUTO:
        return FramePath.SERIAL if arch in CPU_ARCHS and work <= SERIAL_WORK_LIMIT else FramePath.PARALLEL
    if path is FramePath.SERIAL and arch not in CPU_ARCHS:
        raise EmberError(f"the serial frame path runs on the CPU only, not on {arch}")
    return path


class ParticleFrame:
    """Launches one frame of ``lifecycle`` (:class:`engine.sim.lifecycle.Lifecycle`) then
    ``free_motion`` (:class:`engine.sim.motion.FreeMotion`) along ``path``."""

    def __init__(self, lifecycle, free_motion, path: FramePath, arch: str):
        self.lifecycle = lifecycle
        self.free_motion = free_motion
        self.path = choose_path(path, arch, lifecycle.pool.capacity * free_motion.substeps)
        self.serial = self.path is FramePath.SERIAL

    def advance(self, frame: int, t0: float, t1: float, clock) -> None:
        """Frame ``frame``, the interval [t0, t1) [s], each stage timed by ``clock``
        (:class:`engine.sim.timing.StageClock`)."""
        with clock.stage("lifecycle"):
            if self.path is FramePath.EVERY_FRAME or self.lifecycle.needed(frame, t0, t1):
                self.lifecycle.run(frame, t0, t1)
        with clock.stage("motion"):
            self.move(t0, frame)

    def move(self, t0: float, frame: int = 0) -> None:
        """The motion of frame ``frame``, from ``t0`` [s], alone, launched along the path."""
        self.free_motion.advance(t0, self.serial, frame)
