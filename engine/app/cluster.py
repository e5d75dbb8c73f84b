"""Ray for ``--workers`` and ``--ray``: start a local cluster or join one, run tasks with retries, add up their costs.

Ray is an optional extra (``pip install 'ember[cluster]'``), imported only
here and only when a command asks for workers; :func:`option_problems` turns
its absence into one line naming the install command, checked with the other
problems of a command line before anything starts.

``--workers N`` alone starts a local Ray of N task slots for this command and
stops it at the end. It listens on the loopback address only (Ray's servers
bind to the node's address, which is made the loopback one) and starts no
dashboard, so nothing outside the machine can reach it. ``--ray ADDRESS``, or
``RAY_ADDRESS`` in the environment, joins a running cluster instead (every
node needs the same ember installed); ``--workers`` then caps the tasks in
flight. A process already connected to Ray (the Python API, the tests) keeps
its connection.

Every task asks Ray for as many CPUs as it runs Taichi threads, and Ray runs
it again when its worker process dies (:data:`TASK_RETRIES`); an exception
raised by the task itself is not retried, as it would only be raised again.
A task is deterministic, so a retried one returns the same bytes.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from importlib import import_module
from importlib.util import find_spec
from pathlib import Path

from engine.errors import EmberError

#: The command that installs Ray.
INSTALL_HINT = "pip install 'ember[cluster]'"
#: Ray's own variable for the address of a cluster to join.
ADDRESS_VARIABLE = "RAY_ADDRESS"
#: Times Ray runs a task again after its worker process dies.
TASK_RETRIES = 3
#: How long the driver waits for a finished task before it looks at Ctrl-C again [s].
POLL_SECONDS = 0.1
#: The fault-injection hook: ``MARKER@FRAME`` makes the task that simulates frame FRAME end its worker
#: process right after that frame, unless the file MARKER exists (it creates it first, so only once).
FAULT_VARIABLE = "EMBER_FAULT_EXIT"
#: The exit status of a worker ended by the hook.
FAULT_EXIT_STATUS = 71


def available() -> bool:
    """Whether Ray is installed."""
    return find_spec("ray") is not None


def option_problems(workers: int | None, address: str | None, what: str) -> list[str]:
    """What is wrong with ``--workers`` and ``--ray`` for ``what`` (the command or option that needs Ray)."""
    problems = []
    if workers is not None and workers < 1:
        problems.append(f"workers must be at least 1, got {workers}")
    if address is not None and not (address or os.environ.get(ADDRESS_VARIABLE)):
        problems.append(f"--ray needs the address of a cluster (HOST:PORT), or {ADDRESS_VARIABLE} in the environment")
    if not available():
        problems.append(f"{what} runs on Ray, which is not installed: {INSTALL_HINT}")
    return problems


def cluster_address(given: str | None) -> str | None:
    """The cluster to join: ``--ray ADDRESS``, else ``RAY_ADDRESS``, else ``None`` (start a local one)."""
    return given or os.environ.get(ADDRESS_VARIABLE) or None


def local_threads(workers: int, threads: int | None) -> int:
    """Taichi threads for each of ``workers`` on this machine: ``--threads``, else a fair share of the cores."""
    return threads or max(1, (os.cpu_count() or 1) // workers)


@dataclass
class Costs:
    """The wall and CPU seconds of the tasks of one command, for its summary."""

    task_seconds: float = 0.0  # each task's wall time, added up
    cpu_seconds: float = 0.0  # each task's process CPU time (every thread), added up
    tasks: int = 0

    def add(self, result: dict) -> None:
        """Count a task's ``wall_seconds`` and ``cpu_seconds``."""
        self.task_seconds += result["wall_seconds"]
        self.cpu_seconds += result["cpu_seconds"]
        self.tasks += 1

    def lines(self, wall_seconds: float, where: str, driver_cpu_seconds: float) -> list[str]:
        speedup = self.task_seconds / max(wall_seconds, 1e-9)
        return [f"workers       {where}",
                f"time          {wall_seconds:.2f} s wall, {self.cpu_seconds:.1f} CPU-s over the workers "
                f"(+ {driver_cpu_seconds:.1f} on the driver), {self.tasks} tasks of {self.task_seconds:.1f} s in all: "
                f"{speedup:.2f}x speed-up"]


class Cluster:
    """A connection to Ray for the length of a ``with`` block, and the tasks run through it.

    Args:
        workers: task slots of a local cluster, or the most tasks in flight on a joined one (``None``:
            as many as the cluster has CPUs for).
        address: the cluster to join (:func:`cluster_address`), or ``None`` to start a local one.
        threads: Taichi threads each task runs, and the CPUs it asks Ray for.
    """

    def __init__(self, workers: int | None, address: str | None, threads: int):
        self.workers = workers
        self.address = address
        self.threads = threads
        self.started = False
        self.slots = workers or 1
        self.start_seconds = 0.0  # to import Ray and start or join the cluster [s]
        self._ray = None
        self._remote: dict = {}

    def __enter__(self) -> "Cluster":
        began = time.perf_counter()
        ray = self._ray = import_module("ray")
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, log_to_driver=False, logging_level=logging.WARNING)
            else:
                _listen_on_loopback(ray)
                _workers_import_this_engine()
                ray.init(num_cpus=self.slots * self.threads, include_dashboard=False, log_to_driver=False,
                         logging_level=logging.WARNING)
            self.started = True
        if self.workers is None:
            self.slots = max(1, int(ray.cluster_resources().get("CPU", 1)) // self.threads)
        self.start_seconds = time.perf_counter() - began
        return self

    def __exit__(self, *exc) -> None:
        if self.started:
            self._ray.shutdown()

    def describe(self) -> str:
        """Where the tasks run, for the summary."""
        where = f"Ray at {self.address}" if self.address else "a local Ray on the loopback address"
        started = f"started in {self.start_seconds:.1f} s" if self.started else "already connected"
        return (f"{self.slots} at a time on {where} ({started}), {self.threads} Taichi "
                f"thread{'s' if self.threads > 1 else ''} each")

    def put(self, value):
        """``value`` in Ray's object store; its ObjectRef."""
        return self._ray.put(value)

    def submit(self, function, *args):
        """Run ``function(*args)`` as a task (retried when its worker dies); its ObjectRef."""
        if function not in self._remote:
            options = {"num_cpus": self.threads, "max_retries": TASK_RETRIES, "retry_exceptions": False}
            if os.environ.get(FAULT_VARIABLE):  # the tests' hook reaches the workers through their environment
                options["runtime_env"] = {"env_vars": {FAULT_VARIABLE: os.environ[FAULT_VARIABLE]}}
            self._remote[function] = self._ray.remote(**options)(function)
        return self._remote[function].remote(*args)

    def finished(self, refs: list, timeout: float = POLL_SECONDS) -> list:
        """The refs of ``refs`` whose tasks have ended, waiting up to ``timeout`` seconds for the first."""
        if not refs:
            return []
        done, _ = self._ray.wait(list(refs), num_returns=len(refs), timeout=timeout)
        if not done and timeout:
            done, _ = self._ray.wait(list(refs), num_returns=1, timeout=timeout)
        return done

    def result(self, ref):
        """What a finished task returned; its :class:`EmberError` raised as it is, any other failure as one line."""
        ray = self._ray
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as error:
            if isinstance(error.cause, EmberError):
                raise error.cause from None
            raise EmberError(f"a task failed: {type(error.cause).__name__}: {error.cause}") from None
        except ray.exceptions.WorkerCrashedError:
            raise EmberError(f"a task's worker died {TASK_RETRIES + 1} times; giving up (see the Ray logs under "
                             "/tmp/ray/session_latest/logs)") from None

    def cancel(self, refs) -> None:
        """Cancel the tasks of ``refs`` that have not ended (a running one's worker is stopped)."""
        for ref in refs:
            try:
                self._ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - a task that ended meanwhile cannot be cancelled
                pass


def _listen_on_loopback(ray) -> None:
    """Make the node's address the loopback one, which Ray's servers then bind to alone.

    Ray takes a node's address from the route out of the machine unless
    clusters are turned off (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER``, read when
    Ray is imported); ``_node_ip_address="127.0.0.1"`` is resolved back to
    that outside address, so the flag is what decides.
    """
    ray._private.ray_constants.ENABLE_RAY_CLUSTER = False


def _workers_import_this_engine() -> None:
    """Put this engine's source first on the ``PYTHONPATH`` the local cluster's workers inherit.

    The workers of a local cluster are new Python processes: they must import
    the engine this process runs (a working tree, say), not another one
    installed on the machine.
    """
    root = str(Path(__file__).resolve().parents[2])
    paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if paths[:1] != [root]:
        os.environ["PYTHONPATH"] = os.pathsep.join([root, *[p for p in paths if p != root]])


class TaskClock:
    """A task's wall and CPU seconds, started when the task starts."""

    def __init__(self):
        self.wall = time.perf_counter()
        self.cpu = time.process_time()

    def costs(self, **more) -> dict:
        return {"wall_seconds": time.perf_counter() - self.wall, "cpu_seconds": time.process_time() - self.cpu,
                **more}


class FaultPoint:
    """A recorder (:func:`engine.app.frame_loop.render_sequence`) that ends its process after one frame, once.

    Read from :data:`FAULT_VARIABLE` in a task's environment: the tests kill a
    worker in the middle of a task this way, at a chosen frame rather than
    after a guessed delay.
    """

    def __init__(self, marker: Path, frame: int):
        self.marker = marker
        self.frame = frame

    @classmethod
    def from_environment(cls) -> list:
        """``[FaultPoint]`` when the hook is set, else ``[]``."""
        value = os.environ.get(FAULT_VARIABLE, "")
        if "@" not in value:
            return []
        marker, frame = value.rsplit("@", 1)
        return [cls(Path(marker), int(frame))]

    def __enter__(self) -> "FaultPoint":
        return self

    def __exit__(self, *exc) -> None:
        return None

    def record(self, world, index: int) -> None:
        if index == self.frame and not self.marker.exists():
            self.marker.touch()
            os._exit(FAULT_EXIT_STATUS)

    def checkpoint(self, frames: int) -> None:
        return None

    def report(self) -> str:
        return ""
