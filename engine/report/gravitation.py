"""Gravitation for the report: the Barnes-Hut tree's force error against its time per substep.

For each size the bodies are a disk pair like the galaxy preset's (two nuclei
of G·M = 4, each in a disk of stars of 0.8 in all, ε = 0.2), emitted and not
yet moved. The force error is measured on a fixed sample of bodies against
the float64 direct sum, as the relative RMS over the sample,
√(Σ|Δa_i|² / Σ|a_i|²), and the largest |Δa_i| / |a_i|; the float32 direct
sum is measured the same way. Time per substep is the median over the
stage's frames (one substep a frame) after a warm-up, bodies moving: the
force pass (tree build included) and the move; both wall time and the
process's CPU time (all threads), which waits on a shared machine inflate
less.
"""

import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import taichi as ti

from engine.build.world import World
from engine.scene.spec import Burst, Emitter, ParticleKind, Scene
from engine.sim.emit import Point
from engine.sim.emit.orbit import OrbitingDisk
from engine.sim.forces import Gravitation
from engine.sim.forces.gravitation import OPENING_ANGLE

#: Bodies of the full report, and of ``--quick``.
SIZES, QUICK_SIZES = (1_000, 10_000, 100_000), (1_000, 10_000)
#: The opening angles measured.
OPENING_ANGLES = (0.3, 0.5, 0.7, 1.0)
#: Bodies whose error is measured against the float64 sum (all of them below this).
SAMPLE = 1_000
#: Softening of the disk pair [m], as the galaxy preset's.
SOFTENING = 0.2
#: Timed substeps per run: as many as fit in TIME_BUDGET seconds after the warm-up, within
#: [FEWEST_REPEATS, MOST_REPEATS] (a few only for the direct sum at 1e5: one takes seconds).
TIME_BUDGET, FEWEST_REPEATS, MOST_REPEATS = 1.0, 2, 21


@dataclass
class ForceRun:
    bodies: int
    method: str  # "direct" or "tree"
    opening_angle: float  # θ; nan for the direct sum
    ms_per_substep: float  # wall time
    cpu_ms_per_substep: float  # CPU time of all threads
    rms_error: float  # relative, against the float64 direct sum
    max_error: float  # largest |Δa_i| / |a_i| over the sample


def disk_pair(bodies: int, method: str, opening_angle: float = OPENING_ANGLE, substeps: int = 1) -> Scene:
    """Two nuclei and two disks of stars, ``bodies`` in all (rounded down to even), at 30 fps."""
    stars = max((bodies - 2) // 2, 1)
    kinds, emitters = [], []
    for name, centre, velocity, normal in (("a", (-1.5, 0.0, 0.0), (0.0, 0.0, 0.3), (0.0, 1.0, 0.0)),
                                           ("b", (1.5, 0.0, 0.5), (0.0, 0.0, -0.3), (0.6, 0.8, 0.0))):
        kinds += [ParticleKind(f"{name}_nucleus", mass=4.0), ParticleKind(f"{name}_star", mass=0.8 / stars)]
        disk = OrbitingDisk(center=centre, normal=normal, radius=1.6, inner=0.15, gm=4.0, softening=SOFTENING,
                            thickness=0.02)
        emitters += [Emitter(f"{name}_nucleus", shape=Point(centre), velocity=velocity, bursts=(Burst(0.0, 1),)),
                     Emitter(f"{name}_star", shape=disk, velocity=velocity, bursts=(Burst(0.0, stars),))]
    gravitation = Gravitation(tuple(k.name for k in kinds), constant=1.0, softening=SOFTENING, method=method,
                              opening_angle=opening_angle)
    return Scene(name="disk_pair", description="", kinds=tuple(kinds), emitters=tuple(emitters),
                 capacity=2 * stars + 2, gravity=(0.0, 0.0, 0.0), gravitation=gravitation, substeps=substeps)


def exact_accelerations(x: np.ndarray, m: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(len(rows), 3) float64 Plummer-softened accelerations [m/s²] of bodies ``rows`` (G = 1)."""
    x, m = x.astype(np.float64), m.astype(np.float64)
    out = np.zeros((len(rows), 3))
    for start in range(0, len(rows), 32):
        chunk = rows[start:start + 32]
        r = x[None, :, :] - x[chunk, None, :]
        s2 = (r * r).sum(-1) + SOFTENING * SOFTENING
        out[start:start + 32] = ((m[None, :] / s2 ** 1.5)[..., None] * r).sum(axis=1)
    return out


def _errors(a: np.ndarray, exact: np.ndarray, rows: np.ndarray) -> tuple[float, float]:
    miss = np.linalg.norm(a[rows].astype(np.float64) - exact, axis=1)
    size = np.linalg.norm(exact, axis=1)
    return math.sqrt((miss ** 2).sum() / (size ** 2).sum()), float((miss / size).max())


def _ms_per_substep(world: World) -> tuple[float, float]:
    """Median (wall, CPU) ms per substep of the gravitation stage."""
    stage = world.gravitation
    stage.advance(world.time)  # warm-up (compiles)
    ti.sync()
    walls, cpus = [], []
    while len(walls) < FEWEST_REPEATS or (len(walls) < MOST_REPEATS and sum(walls) < TIME_BUDGET):
        wall, cpu = time.perf_counter(), time.process_time()
        stage.advance(world.time)
        ti.sync()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return tuple(statistics.median(t) * 1e3 / world.scene.substeps for t in (walls, cpus))


def _emitted(scene: Scene) -> World:
    world = World(scene, 16, 9)
    world.lifecycle.run(0, 0.0, world.frame_dt)  # the bodies, not yet moved
    return world


def measure(sizes=SIZES, opening_angles=OPENING_ANGLES, log=print) -> list[ForceRun]:
    """The direct sum and the tree at every θ, for each size of disk pair."""
    runs = []
    for bodies in sizes:
        log(f"report: gravitation, {bodies} bodies")
        direct = _emitted(disk_pair(bodies, "direct"))
        a = direct.gravitation.force_pass(False)
        slots = direct.gravitation.slots()
        x, m = direct.pool.position.to_numpy()[slots], direct.pool.mass.to_numpy()[slots]
        rows = np.random.default_rng(0).choice(len(slots), min(SAMPLE, len(slots)), replace=False)
        exact = exact_accelerations(x, m, rows)
        rms, largest = _errors(a, exact, rows)
        runs.append(ForceRun(len(slots), "direct", math.nan, *_ms_per_substep(direct), rms, largest))
        del direct
        tree = _emitted(disk_pair(bodies, "tree"))
        stage = tree.gravitation
        errors = {}
        for theta in opening_angles:  # at the bodies' start, as the direct sum's
            stage.tree.set_opening_angle(theta)  # one compiled kernel serves every θ
            a = stage.force_pass(True)
            assert np.array_equal(tree.pool.position.to_numpy()[stage.slots()], x)
            errors[theta] = _errors(a, exact, rows)
        for theta in opening_angles:  # then moving
            stage.tree.set_opening_angle(theta)
            runs.append(ForceRun(len(slots), "tree", theta, *_ms_per_substep(tree), *errors[theta]))
    return runs


def plot(runs: list[ForceRun], path: Path) -> None:
    """Force error against time per substep, log-log: a line through the θ of each size, the direct sums apart."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    for index, bodies in enumerate(sorted({r.bodies for r in runs})):
        colour = f"C{index}"
        tree = sorted((r for r in runs if r.bodies == bodies and r.method == "tree"), key=lambda r: r.opening_angle)
        axes.loglog([r.cpu_ms_per_substep for r in tree], [r.rms_error for r in tree], "o-", color=colour,
                    markersize=4, label=f"tree, {bodies} bodies (RMS)")
        axes.loglog([r.cpu_ms_per_substep for r in tree], [r.max_error for r in tree], "o--", color=colour,
                    markersize=3, alpha=0.5, label="largest")
        for r in tree:
            axes.annotate(f"θ={r.opening_angle:g}", (r.cpu_ms_per_substep, r.rms_error), fontsize=6,
                          textcoords="offset points", xytext=(3, -9))
        for r in runs:
            if r.bodies == bodies and r.method == "direct":
                axes.loglog([r.cpu_ms_per_substep], [r.rms_error], "s", color=colour, markersize=6,
                            label=f"direct sum, {bodies} bodies")
    axes.set_xlabel("CPU time per substep [ms] (median, both threads; wall time in the summary)")
    axes.set_ylabel("force error against the float64 direct sum")
    axes.set_title("Barnes-Hut tree against the direct sum, disk pair (galaxy-like)", fontsize=9)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=6, ncol=2)
    figure.tight_layout()
    temporary = path.with_name(path.name + ".tmp.png")
    figure.savefig(temporary)
    plt.close(figure)
    temporary.replace(path)


def csv_rows(runs: list[ForceRun]) -> list[str]:
    rows = ["bodies,method,opening_angle,ms_per_substep,cpu_ms_per_substep,rms_error,max_error"]
    rows += [f"{r.bodies},{r.method},{'' if math.isnan(r.opening_angle) else f'{r.opening_angle:g}'},"
             f"{r.ms_per_substep:.6g},{r.cpu_ms_per_substep:.6g},{r.rms_error:.6g},{r.max_error:.6g}" for r in runs]
    return rows


def section(runs: list[ForceRun]) -> list[str]:
    """The report's Markdown section: one row per size and method."""
    lines = ["## Gravitation: the Barnes-Hut tree against the direct sum", "",
             "A disk pair like the galaxy preset's (two nuclei of G M = 4 in disks of stars, softening 0.2). "
             "Force error on a sample of up to 1000 bodies against the float64 direct sum: relative RMS, and "
             "the largest |da| / |a| of one body. Time per substep: median wall and CPU (both threads) time "
             "of the stage (force pass, tree build included, and the move) on a shared machine, so +-30 % "
             "or worse. Plot: gravitation.png; figures: gravitation.csv.", "",
             "| bodies | method | wall ms / substep | CPU ms / substep | RMS error | largest error |",
             "|---|---|---|---|---|---|"]
    for r in sorted(runs, key=lambda r: (r.bodies, r.method, r.opening_angle)):
        method = "direct sum" if r.method == "direct" else f"tree, θ = {r.opening_angle:g}"
        lines.append(f"| {r.bodies} | {method} | {r.ms_per_substep:.3g} | {r.cpu_ms_per_substep:.3g} | "
                     f"{r.rms_error:.2g} | {r.max_error:.2g} |")
    return lines + [""]
