"""Test set-up: Taichi starts on the CPU in every process that runs tests, afresh for each test file.

The default run is spread over the cores by pytest-xdist (``-n auto`` in
pyproject.toml). Each worker is one process with one Taichi thread, so two
workers use two cores where one process compiled on one; the controller runs
no test and starts no Taichi. ``pytest -n 0`` runs everything in this process
with every core, as before.

Taichi's offline kernel cache keys a kernel by the ids of the fields it
touches, and those ids count up through a process. So that a file's kernels
get the same keys whichever worker runs it and whatever ran before, every test
file starts on a fresh Taichi program (``ti.reset``): a second run then loads
what the first compiled instead of compiling it again. The files go to the
workers whole (``--dist loadfile``), so a module-scoped world is built once.

The suite's kernels fill more than Taichi's default cache holds (100 MB,
shared with every other Taichi program of the user, least recently used
dropped first), so the tests keep their own, of up to 1 GiB, unless
``TI_OFFLINE_CACHE_FILE_PATH`` is set. The commands the tests start inherit it.
Measured on test_springs.py and test_sprites.py: 75 CPU-s with a cold cache,
32 CPU-s on the second run.
"""

import os
from pathlib import Path

import pytest
import taichi as ti
from hypothesis import settings

import engine
from engine.app import runtime

_CACHE_HOME = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
os.environ.setdefault("TI_OFFLINE_CACHE_FILE_PATH", str(_CACHE_HOME / "taichi" / "ember-tests"))
os.environ.setdefault("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", str(2**30))

# Kernels compile on first use, so an example's time says little; examples are
# not stored between runs (no .hypothesis folder in the working tree).
settings.register_profile("ember", deadline=None, database=None)
settings.register_profile("ember-long", deadline=None, database=None, max_examples=5000)  # --hypothesis-profile
settings.load_profile("ember")


#: Set by pytest-xdist in each of its worker processes.
WORKER = os.environ.get("PYTEST_XDIST_WORKER")


def _start_taichi() -> None:
    # A worker shares the cores with the others: one thread each. Results do not
    # depend on the thread count (the determinism tests vary it in subprocesses).
    engine.init("cpu", threads=1 if WORKER else None)


def _runs_tests(config) -> bool:
    """False in pytest-xdist's controller, which hands tests to its workers and runs none itself."""
    return WORKER is not None or not getattr(config.option, "numprocesses", None) or config.option.dist == "no"


_taichi = {"used": False}


@pytest.fixture(autouse=True)
def one_thread_for_ember_in_process(monkeypatch):
    """In a worker, ``ember`` run in the test's process (``engine.app.cli.main``) starts Taichi on one
    thread unless told ``--threads``, as the worker's own Taichi: two threads a worker would
    oversubscribe the cores, and the thread count is part of the kernel cache's key, so the same
    kernels would be compiled and cached twice."""
    if WORKER:
        start = runtime.init
        monkeypatch.setattr(runtime, "init", lambda arch="auto", threads=None, **options:
                            start(arch, 1 if threads is None else threads, **options))


def pytest_configure(config):
    if _runs_tests(config):
        _start_taichi()


#: The files that take longest, longest first (measured one at a time with a cold cache on 2026-12-21:
#: test_effects 294 CPU-s, test_outputs 265, test_integrators 156; the quick bench alone 90 to 136 s;
#: test_cluster 220 to 250 s and test_exr 175 s of wall time on a shared machine).
#: The workers take whole files in collection order (``--no-loadscope-reorder`` in pyproject.toml: xdist
#: would otherwise order them by their number of tests), so the long ones start first and the short ones
#: fill in at the end, where a long file sent out last would leave one worker running it alone. A file
#: missing here only runs later; nothing depends on the order.
LONGEST_FIRST = ("test_effects.py", "test_outputs.py", "test_cluster.py", "test_bench.py", "test_integrators.py",
                 "test_exr.py", "test_determinism.py", "test_docs.py", "test_interrupt.py", "test_usd.py",
                 "test_atlas.py")


def pytest_collection_modifyitems(items):
    rank = {name: index for index, name in enumerate(LONGEST_FIRST)}
    # A stable sort: each file's tests keep their order, and the others keep theirs after the long files.
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture(scope="module", autouse=True)
def fresh_taichi_per_file():
    """A new Taichi program for each test file, before its module-scoped fixtures build anything."""
    if _taichi["used"]:
        ti.reset()
        _start_taichi()
    _taichi["used"] = True
    yield


@pytest.fixture
def alive():
    """Arrays of the living particles of a world, by attribute name."""

    def read(world, *names):
        mask = world.pool.live_mask()
        out = []
        for name in names:
            field = getattr(world.pool, name, None)
            if field is None:
                field = world.pool.custom[name]
            out.append(field.to_numpy()[mask])
        return out if len(out) > 1 else out[0]

    return read
