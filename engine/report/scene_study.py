"""Error against run time for a user's own scene: ``ember report --preset NAME``.

For the spring networks and the gravitation of a scene, each integrator the
scene allows runs ``frames`` frames from the same start at a ladder of
substep counts (:func:`ladder`: half, one, two and four times what
``--substeps auto`` chooses for symplectic Euler). The error is the distance
at the end from a float64 reference run with RK4 (symplectic Euler where the
scene has gravitation, which allows no other) at :data:`REFERENCE_FACTOR`
times the ladder's finest substeps: over the network nodes, or the living
bodies where there is no network, RMS and largest, in metres. The time is the
median wall time of a frame after the first (which compiles). A run whose
state went non-finite, or whose living particles are not the reference's, has
an infinite error.

The recommendation is the cheapest (integrator, substeps) whose largest
error is within the tolerance.
"""

import dataclasses
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.build.stability import resolve_substeps
from engine.build.world import World
from engine.errors import EmberError
from engine.sim import precision
from engine.sim.integrate import INTEGRATORS

#: The reference's substeps against the ladder's finest.
REFERENCE_FACTOR = 4
#: The ladder: these multiples of the substeps ``--substeps auto`` takes for symplectic Euler.
LADDER = (0.5, 1.0, 2.0, 4.0)
#: Image size of the worlds (nothing is drawn).
SIZE = (16, 9)


@dataclass
class SceneRun:
    integrator: str
    substeps: int
    rms_error: float  # [m]
    max_error: float  # [m]
    ms_per_frame: float


def ladder(scene) -> list[int]:
    """Substep counts of the sweep, ascending."""
    base = resolve_substeps(scene, "symplectic-euler", "auto").substeps
    return sorted({max(1, round(base * factor)) for factor in LADDER})


def integrators_for(scene) -> list[str]:
    """The integrators the scene can run: symplectic Euler only where it has gravitation."""
    return ["symplectic-euler"] if scene.gravitation is not None else list(INTEGRATORS)


def _state(world) -> tuple[np.ndarray, np.ndarray]:
    """((k, 3) float64 positions [m] of what is compared, the live mask of the pool)."""
    alive = world.pool.live_mask()
    if world.network_stage is not None:
        return world.network_stage.node_positions().astype(np.float64), alive
    return world.pool.position.to_numpy()[alive].astype(np.float64), alive


def run(scene, integrator: str, substeps: int, frames: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(positions at the end, live mask, median ms per frame) of ``frames`` frames."""
    world = World(dataclasses.replace(scene, substeps=substeps), *SIZE, integrator=integrator)
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        world.step()
        times.append(time.perf_counter() - start)
    x, alive = _state(world)
    return x, alive, statistics.median(times[1:] or times) * 1e3


def study(scene, frames: int, start, log=print, integrators=None, ladder_precision: str = "f32"
          ) -> tuple[list[SceneRun], int]:
    """Every allowed integrator at every substep count of the ladder, against the float64 reference.

    ``start(precision)`` starts Taichi (:func:`engine.init`); the ladder runs in
    ``ladder_precision`` (or the precision running when ``start`` is None, then
    the reference too): float32 rounding alone can leave a floor under a stiff
    network's error that no substep count removes (the rope preset's: about
    1 cm after 12 frames), which float64 shows. ``integrators``: only these of the allowed ones.
    Returns the runs and the reference's substeps.
    """
    if not scene.networks and scene.gravitation is None:
        raise EmberError(f"{scene.name} has no spring network and no gravitation: nothing for --preset to measure")
    if frames < 1:
        raise EmberError(f"--frames must be at least 1, got {frames}")
    counts = ladder(scene)
    names = [n for n in integrators_for(scene) if integrators is None or n in integrators]
    reference_integrator = "rk4" if "rk4" in integrators_for(scene) else names[0]
    reference_substeps = REFERENCE_FACTOR * counts[-1]
    if start is not None:
        start("f64")
    log(f"report: {scene.name} reference, {reference_integrator} at {reference_substeps} substeps in "
        f"{precision.current()}")
    reference, reference_alive, _ms = run(scene, reference_integrator, reference_substeps, frames)
    if start is not None:
        start(ladder_precision)
    runs = []
    for name in names:
        for substeps in counts:
            log(f"report: {scene.name}, {name} at {substeps} substeps")
            x, alive, ms = run(scene, name, substeps, frames)
            if x.shape != reference.shape or not np.array_equal(alive, reference_alive) or not np.isfinite(x).all():
                rms = largest = math.inf
            else:
                distance = np.linalg.norm(x - reference, axis=1)
                rms, largest = float(np.sqrt((distance**2).mean())), float(distance.max())
            runs.append(SceneRun(name, substeps, rms, largest, ms))
    return runs, reference_substeps


def recommend(runs: list[SceneRun], tolerance: float) -> SceneRun | None:
    """The cheapest run whose largest error is within ``tolerance`` [m], or None."""
    good = [r for r in runs if r.max_error <= tolerance]
    return min(good, key=lambda r: r.ms_per_frame) if good else None


def parse_tolerance(text: str) -> float:
    """A length such as ``1mm``, ``0.5 cm``, ``2e-3`` or ``0.002m``, in metres."""
    value = str(text).strip().lower().replace(" ", "")
    for unit, scale in (("mm", 1e-3), ("cm", 1e-2), ("um", 1e-6), ("m", 1.0)):
        if value.endswith(unit):
            value, factor = value[: -len(unit)], scale
            break
    else:
        factor = 1.0
    try:
        metres = float(value) * factor
    except ValueError:
        raise EmberError(f"--tolerance must be a length such as 1mm or 0.002, got {text!r}") from None
    if not metres > 0 or not math.isfinite(metres):
        raise EmberError(f"--tolerance must be a positive length, got {text!r}")
    return metres


def write(scene, runs: list[SceneRun], reference_substeps: int, frames: int, tolerance: float, out: Path,
          ladder_precision: str = "f32", source: str | None = None) -> str:
    """``NAME.csv``, ``NAME.png`` and ``NAME.md`` into ``out``; returns the recommendation's line, which
    ends with the ``ember render`` command that chooses it (``source``: the preset or file to render,
    the scene's name if not given)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = ["integrator,substeps,rms_error,max_error,ms_per_frame"]
    rows += [f"{r.integrator},{r.substeps},{r.rms_error:.6g},{r.max_error:.6g},{r.ms_per_frame:.6g}" for r in runs]
    (out / f"{scene.name}.csv").write_text("\n".join(rows) + "\n")
    best = recommend(runs, tolerance)
    smallest = min(r.max_error for r in runs)
    line = (f"{scene.name}: no integrator and substep count of the ladder is within {tolerance * 1e3:g} mm in "
            f"{ladder_precision} (the smallest largest error is {smallest * 1e3:.3g} mm)"
            if best is None else
            f"{scene.name}: {best.integrator} at {best.substeps} substeps a frame is the cheapest within "
            f"{tolerance * 1e3:g} mm in {ladder_precision} ({best.max_error * 1e3:.3g} mm largest, "
            f"{best.ms_per_frame:.3g} ms a frame): ember render {source or scene.name} --integrator "
            f"{best.integrator} --substeps {best.substeps}" + (" --precision f64" if ladder_precision == "f64" else ""))
    table = ["| integrator | substeps | RMS error [m] | largest error [m] | ms / frame |", "|---|---|---|---|---|"]
    table += [f"| {r.integrator} | {r.substeps} | {r.rms_error:.3g} | {r.max_error:.3g} | {r.ms_per_frame:.3g} |"
              for r in runs]
    (out / f"{scene.name}.md").write_text("\n".join(
        [f"# {scene.name}: error against time per frame", "",
         f"{frames} frames at {scene.fps:g} fps from the same start; error at the end against a float64 reference "
         f"at {reference_substeps} substeps a frame (engine.report.scene_study), the ladder in {ladder_precision}.", "",
         *table, "", line, ""]))
    _plot(scene, runs, tolerance, out / f"{scene.name}.png")
    return line


def _plot(scene, runs, tolerance: float, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.4), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    for index, name in enumerate(dict.fromkeys(r.integrator for r in runs)):
        mine = [r for r in runs if r.integrator == name and math.isfinite(r.max_error) and r.max_error > 0]
        if mine:
            axes.loglog([r.ms_per_frame for r in mine], [r.max_error for r in mine], "o-", color=f"C{index}",
                        label=f"{name} (largest)", markersize=4)
            axes.loglog([r.ms_per_frame for r in mine], [r.rms_error for r in mine], "o--", color=f"C{index}",
                        alpha=0.5, markersize=3)
            for r in mine:
                axes.annotate(str(r.substeps), (r.ms_per_frame, r.max_error), fontsize=6,
                              textcoords="offset points", xytext=(3, 3))
    axes.axhline(tolerance, color="grey", linewidth=0.8, linestyle=":")
    axes.set_xlabel("simulation time per frame [ms] (median)")
    axes.set_ylabel("distance from the float64 reference [m]")
    axes.set_title(f"{scene.name}: largest (solid) and RMS (dashed) error; labels: substeps a frame", fontsize=9)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path)
