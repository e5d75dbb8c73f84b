"""The whole benchmark: every series, the presets, compile times, the table and the JSON.

:func:`run` returns one dict (written as JSON by ``ember bench --json``);
:func:`table` turns it into the Markdown the command prints;
:func:`run_series` measures the ballistic, cloth and splatting series alone.
"""

from __future__ import annotations

import datetime
import os
import platform
import time
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine.app.profile import top_stages
from engine.outputs.png import DEFLATE

from . import ballistic, cloth, compile_times, first_frame, presets, splatting
from .measure import Effort, copy_bandwidth, scaling_exponent


@dataclass(frozen=True)
class Plan:
    """What one run measures."""

    ballistic_sizes: tuple
    cloth_sides: tuple
    splat_sizes: tuple
    effort: Effort
    width: int
    height: int
    preset_size: tuple
    preset_frames: int
    fireworks_frames: int
    fireworks_warmup: int
    written_frames: int
    compile_names: tuple
    bandwidth_mb: int
    first_frame_size: str
    timed_presets: tuple | None  # None: every preset
    fireworks_size: tuple


FULL = Plan(ballistic_sizes=(10_000, 100_000, 1_000_000), cloth_sides=(32, 64, 128),
            splat_sizes=(10_000, 100_000, 1_000_000), effort=Effort(3, 9, budget_s=1.5), width=1280, height=720,
            preset_size=(1280, 720), preset_frames=60, fireworks_frames=30, fireworks_warmup=400,
            written_frames=60, compile_names=("ballistic", "cloth", "splatting", "fireworks", "fountain"),
            bandwidth_mb=400, first_frame_size="1280x720", timed_presets=None, fireworks_size=(1280, 720))
QUICK = Plan(ballistic_sizes=(10_000, 100_000), cloth_sides=(32, 64), splat_sizes=(10_000, 100_000),
             effort=Effort(1, 3, budget_s=0.5), width=640, height=360, preset_size=(320, 180), preset_frames=6,
             fireworks_frames=4, fireworks_warmup=20, written_frames=6, compile_names=("ballistic",),
             bandwidth_mb=100, first_frame_size="320x180", timed_presets=("fireworks",),
             fireworks_size=(320, 180))

#: The engine against its counterparts, side by side in one run: (series, smallest
#: size, largest size, row key, minimum ratio, what it says). Sizes as
#: :func:`size_label` counts them (cloth: nodes a side).
PEER_TARGETS = (
    ("ballistic", 10_000, 10_000, "speedup_vs_taichi", 1 / 1.5, "within 1.5x of plain Taichi"),
    ("ballistic", 100_000, None, "speedup_vs_taichi", 1.0, ">= plain Taichi"),
    ("ballistic", 100_000, 100_000, "speedup_vs_numpy", 1.0, ">= 1x expert NumPy"),
    ("ballistic", 1_000_000, None, "speedup_vs_numpy", 2.0, ">= 2x expert NumPy"),
    ("cloth", 64, None, "speedup_vs_numpy", 2.0, ">= 2x expert NumPy"),
    ("cloth", 64, None, "speedup_vs_taichi", 1.0, ">= plain Taichi"),
    ("splatting", 100_000, None, "speedup_vs_numpy", 2.0, ">= 2x expert NumPy"),
    ("splatting", 100_000, None, "speedup_vs_taichi", 1.0, ">= plain Taichi"),
)


def machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(), "taichi": ".".join(map(str, ti.__version__)),
            "numpy": np.__version__, "arch": ti.lang.impl.current_cfg().arch.name,
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}


def run_series(plan: Plan, bandwidth: float, log=print) -> dict:
    """The ballistic, cloth and splatting series of ``plan``, each size beside its
    counterparts; ``bandwidth`` [bytes/s] sets the ballistic bound."""
    series = {}
    for name, module, sizes in (("ballistic", ballistic, plan.ballistic_sizes), ("cloth", cloth, plan.cloth_sides),
                                ("splatting", splatting, plan.splat_sizes)):
        rows = []
        for size in sizes:
            log(f"{name} {size}")
            rows.append(module.run(size, plan.effort, plan.width, plan.height))
        key = "splat_ms" if name == "splatting" else "simulate_ms"
        series[name] = {"rows": rows, "scaling_exponent": scaling_exponent([r["n"] for r in rows],
                                                                          [r[key] for r in rows]),
                        "timed": key}
    for row in series["ballistic"]["rows"]:
        bound_ms = 1e3 * row["n"] * row["bytes_moved_per_particle_step"] / bandwidth
        row["bandwidth_bound_ms"] = bound_ms
        row["bandwidth_fraction"] = bound_ms / row["update_ms"]
        row["gb_s"] = row["n"] * row["bytes_moved_per_particle_step"] / (1e-3 * row["update_ms"]) / 1e9
    return series


def run(quick: bool = False, log=print) -> dict:
    """Measure everything; ``engine.init`` must have run. ``log`` gets a line per step."""
    plan = QUICK if quick else FULL
    started = time.perf_counter()
    say = log
    log = lambda line: say(f"[{time.perf_counter() - started:6.1f} s] {line}")  # noqa: E731
    result = {"quick": quick, "machine": machine()}
    log(f"copy bandwidth ({plan.bandwidth_mb} MB)")
    bandwidth = copy_bandwidth(plan.bandwidth_mb)
    result["copy_bandwidth_gb_s"] = bandwidth / 1e9
    series = run_series(plan, bandwidth, log)
    result["series"] = series
    log("presets")
    result["presets"] = presets.run_presets(*plan.preset_size, plan.preset_frames, skip=3 if not quick else 2,
                                            timed=plan.timed_presets)
    log("fireworks, 50k live")
    result["fireworks_50k"] = presets.run_fireworks_50k(*plan.fireworks_size, plan.fireworks_frames,
                                                        plan.fireworks_warmup, plan.written_frames)
    log("compile times (fresh processes)")
    result["compile"] = compile_times.measure(list(plan.compile_names), plan.width, plan.height)
    result["deflate"] = DEFLATE
    for name, s in series.items():
        s["compile"] = result["compile"].get(name)
    for name, p in result["presets"].items():
        p["compile"] = result["compile"].get(name)
    log("first PNG on disk")
    result["first_png"] = first_frame.measure("fireworks", plan.first_frame_size, fresh_cache=not quick)
    result["agreement_ok"] = all(r[key]["ok"] for s in series.values() for r in s["rows"]
                                 for key in ("agreement", "taichi_agreement"))
    result["targets"] = targets(result)
    return result


def size_label(name: str, row: dict) -> str:
    """``64²`` for a cloth, ``1e5`` for the others."""
    if name == "cloth":
        return f"{row['side']}²"
    exponent = int(round(np.log10(row["n"])))
    return f"1e{exponent}" if row["n"] == 10**exponent else str(row["n"])


def targets(result: dict) -> list[dict]:
    """Each target of the frame budget with its measured figure and whether it is met."""
    out = []
    for name, smallest, largest, key, minimum, says in PEER_TARGETS:
        for r in result["series"][name]["rows"]:
            size = r["side"] if name == "cloth" else r["n"]
            if size >= smallest and (largest is None or size <= largest):
                out.append({"target": f"{name} {size_label(name, r)}: {says}", "measured": r[key],
                            "met": r[key] >= minimum})
    for r in result["series"]["ballistic"]["rows"]:
        if r["n"] >= 1_000_000:
            ratio = r["simulate_ms"] / r["bandwidth_bound_ms"]  # the whole frame, lifecycle included
            out.append({"target": "ballistic 1e6: whole frame within 2x of the bandwidth bound", "measured": ratio,
                        "met": ratio <= 2.0})
    timed = {name: p for name, p in result["presets"].items() if p.get("fps")}
    fps = {name: p["fps"] for name, p in timed.items()}
    if len(fps) > 1:
        slowest = min(fps, key=fps.get)
        size = f"{timed[slowest]['width']}x{timed[slowest]['height']}"
        out.append({"target": f"every preset >= 30 fps at {size} (slowest: {slowest})",
                    "measured": fps[slowest], "met": fps[slowest] >= 30.0})
        median = float(np.median(list(fps.values())))
        out.append({"target": "the median preset >= 60 fps", "measured": median, "met": median >= 60.0})
    fw = result["fireworks_50k"]
    out.append({"target": f"fireworks {fw['width']}x{fw['height']}, >= 50k live: simulate + render <= 16 ms",
                "measured": fw["sim_plus_render_ms"], "live": fw["live"],
                "met": fw["sim_plus_render_ms"] <= 16.0 and fw["live"] >= presets.LIVE_TARGET})
    out.append({"target": "ember render writes >= 30 frames/s at that size", "measured": fw["written_fps"],
                "met": fw["written_fps"] >= 30.0})
    first = result["first_png"]
    out.append({"target": f"first PNG on disk <= 3 s with a warm cache ({first['size']})",
                "measured": first["warm_cache_s"], "met": bool(first["warm_cache_s"] <= 3.0)})
    return out


def profile_table(presets: dict) -> list[str]:
    """The three stages of each timed preset with the largest shares (the JSON holds every stage), as Markdown."""
    timed = {name: p["profile"] for name, p in presets.items() if "profile" in p}
    if not timed:
        return []
    lines = ["", "| preset | frame ms | costliest stages: median ms (share of the frames' time) |", "|---|---|---|"]
    for name, profile in timed.items():
        stages = " · ".join(f"{s['name']} {s['median_ms']:.2f} ({100 * s['share']:.0f} %)"
                            for s in top_stages(profile))
        lines.append(f"| {name} | {profile['frame_ms']:.2f} | {stages} |")
    return lines


def table(result: dict) -> str:
    """The Markdown tables ``ember bench`` prints."""
    m = result["machine"]
    lines = [f"Machine: {m['cpus']} CPUs ({m['processor']}), {m['platform']}, Python {m['python']}, "
             f"Taichi {m['taichi']} ({m['arch']}), NumPy {m['numpy']}; {m['date']}"
             + (" (--quick)" if result["quick"] else ""),
             f"Copy bandwidth: {result['copy_bandwidth_gb_s']:.1f} GB/s (read + write)", ""]
    compile_s = result["compile"]
    lines += ["| series | N | simulate ms | render ms | NumPy ms | Taichi ms | × NumPy | × Taichi | particle-steps/s "
              "| bytes/particle | agrees (max error NumPy, Taichi) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in result["series"].items():
        for r in s["rows"]:
            sim = f"{r['splat_ms']:.2f} (splat)" if name == "splatting" else f"{r['simulate_ms']:.2f}"
            steps = f"{r['sprites_per_s']:.3g} sprites/s" if name == "splatting" else f"{r['particle_steps_per_s']:.3g}"
            label = size_label(name, r)
            a, t = r["agreement"], r["taichi_agreement"]
            lines.append(f"| {name} | {label} | {sim} | {r['render_ms']:.2f} | {r['numpy_ms']:.2f} | "
                         f"{r['taichi_ms']:.2f} | {r['speedup_vs_numpy']:.1f} | {r['speedup_vs_taichi']:.2f} | "
                         f"{steps} | "
                         f"{r['bytes_per_particle']} | {'yes' if a['ok'] and t['ok'] else 'NO'} "
                         f"({a['max_error']:.1e}, {t['max_error']:.1e} ≤ {a['tolerance']:.0e}) |")
    lines += ["", "× NumPy, × Taichi: the engine's speed over expert NumPy and over one plain Taichi kernel doing "
              "the same arithmetic (above 1: the engine is faster), the three timed in turn in this run; the "
              "engine's time is its whole frame (`world.step()`, lifecycle included), the splat kernel for splatting.",
              "", "| series | time ∝ N^p | compile cold s | compile warm s |", "|---|---|---|---|"]
    for name, s in result["series"].items():
        c = compile_s.get(name)
        cold = f"{c['cold_s']:.2f}" if c else "–"
        warm = f"{c['warm_s']:.2f}" if c else "–"
        lines.append(f"| {name} | {s['scaling_exponent']:.2f} | {cold} | {warm} |")
    lines += ["", "| ballistic N | update ms | bandwidth bound ms | GB/s | share of copy bandwidth |",
              "|---|---|---|---|---|"]
    for r in result["series"]["ballistic"]["rows"]:
        lines.append(f"| {size_label('ballistic', r)} | {r['update_ms']:.2f} | {r['bandwidth_bound_ms']:.2f} | "
                     f"{r['gb_s']:.1f} | {100 * r['bandwidth_fraction']:.0f} % |")
    lines += ["", "| preset | size | fps | simulate ms | render ms | peak live | bytes/particle | pool MiB "
              "| compile cold s | warm s |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, p in result["presets"].items():
        if "error" in p:
            lines.append(f"| {name} | {p['width']}x{p['height']} | error: {p['error']} | | | | | | | |")
            continue
        if "fps" not in p:
            lines.append(f"| {name} | {p['width']}x{p['height']} | (planned, not timed) | | | | "
                         f"{p['bytes_per_particle']} | {p['pool_mib']:.1f} | | |")
            continue
        c = compile_s.get(name)
        cold = f"{c['cold_s']:.2f}" if c else "–"
        warm = f"{c['warm_s']:.2f}" if c else "–"
        lines.append(f"| {name} | {p['width']}x{p['height']} | {p['fps']:.0f} | {p['simulate_ms']:.2f} | "
                     f"{p['render_ms']:.2f} | {p['peak_live']} | {p['bytes_per_particle']} | {p['pool_mib']:.1f} | "
                     f"{cold} | {warm} |")
    fw = result["fireworks_50k"]
    lines.append(f"| fireworks, 50k variant | {fw['width']}x{fw['height']} | {fw['fps']:.0f} | "
                 f"{fw['simulate_ms']:.2f} | {fw['render_ms']:.2f} | {fw['peak_live']} | {fw['bytes_per_particle']} | "
                 f"{fw['pool_mib']:.1f} | – | – |")
    lines += profile_table(result["presets"])
    lines += ["", "| target | measured | met |", "|---|---|---|"]
    for t in result["targets"]:
        lines.append(f"| {t['target']} | {t['measured']:.2f} | {'yes' if t['met'] else 'no'} |")
    first = result["first_png"]
    lines.append("")
    lines.append(f"`ember render` writes {fw['written_fps']:.1f} frames/s with PNG encoding overlapped "
                 f"({fw['written_frames']} frames, {fw['written_live']} live at the end); first PNG on disk after "
                 f"{first['warm_cache_s']:.2f} s with a warm cache"
                 + (f", {first['cold_cache_s']:.2f} s cold" if first["cold_cache_s"] is not None else
                    " (the user's cache, as this machine left it)")
                 + f" ({first['size']}). Startup (import + ti.init) {compile_s['startup']['warm_s']:.2f} s.")
    return "\n".join(lines)
