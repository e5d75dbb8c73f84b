"""Timing, memory bandwidth and scaling fits shared by every series.

Every figure is a median over several runs after warm-up runs, and every
engine timing ends with ``ti.sync()`` so queued kernels are counted. The
machine is shared and noisy (``shared/NOTES.md``: ±30 % between runs), so
the suite compares the engine with NumPy side by side in one process and
reports ratios.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np
import taichi as ti


@dataclass(frozen=True)
class Effort:
    """How hard to measure: ``repeats`` timed runs after ``warmup`` untimed ones."""

    warmup: int = 2
    repeats: int = 7


def median_seconds(run, effort: Effort, sync: bool = True) -> float:
    """Median wall time [s] of ``run()`` over ``effort.repeats`` runs, after ``effort.warmup``."""
    for _ in range(effort.warmup):
        run()
    if sync:
        ti.sync()
    times = []
    for _ in range(effort.repeats):
        start = time.perf_counter()
        run()
        if sync:
            ti.sync()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def copy_bandwidth(megabytes: int = 400, repeats: int = 5) -> float:
    """The machine's copy bandwidth [bytes/s]: median of ``np.copyto`` of a
    ``megabytes`` buffer, counting the read and the write (as NOTES.md does)."""
    source = np.ones(megabytes * 2**20 // 8, np.float64)
    target = np.empty_like(source)
    np.copyto(target, source)  # touch every page before timing
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        np.copyto(target, source)
        times.append(time.perf_counter() - start)
    return 2 * source.nbytes / statistics.median(times)


def scaling_exponent(sizes, seconds) -> float:
    """Least-squares slope p of log t = p log N + c: time grows as N^p."""
    if len(sizes) < 2:
        return float("nan")
    x = np.log(np.asarray(sizes, float))
    y = np.log(np.asarray(seconds, float))
    return float(np.polyfit(x, y, 1)[0])


@dataclass
class Agreement:
    """How closely the NumPy counterpart reproduced the engine.

    ``max_error`` is in the units of ``quantity``; the check passes when it is
    at most ``tolerance``, whose reason is in ``why``.
    """

    quantity: str
    max_error: float
    tolerance: float
    why: str

    @property
    def ok(self) -> bool:
        return bool(math.isfinite(self.max_error) and self.max_error <= self.tolerance)

    def as_dict(self) -> dict:
        return {"quantity": self.quantity, "max_error": self.max_error, "tolerance": self.tolerance,
                "why": self.why, "ok": self.ok}


def relative_error(engine: np.ndarray, reference: np.ndarray, scale: float) -> float:
    """max |engine − reference| / scale over every element (inf if shapes differ)."""
    if engine.shape != reference.shape:
        return float("inf")
    if engine.size == 0:
        return 0.0
    return float(np.max(np.abs(engine.astype(np.float64) - reference.astype(np.float64))) / scale)
