"""``ember render --workers N``: one sequence cut into chunks rendered on Ray, byte-identical to a serial render.

This process, the driver, simulates the sequence once without rendering.
At the first frame of every chunk (every K frames, :func:`chunk_frames`, or
``--chunk K``) it takes a checkpoint in memory
(:func:`engine.build.checkpoint.to_bytes`), puts it in Ray's object store and
submits the chunk's task at once, so chunks render while the simulation goes
on. A task (:func:`render_chunk`) builds the same world, restores the
checkpoint, renders its frames as :func:`engine.app.frame_loop.render_sequence`
renders any, and returns them as PNG bytes: a restored world continues bit
for bit, so every frame is the serial render's. Workers need no shared disk.

The driver writes each frame atomically into the output folder, as a serial
render does, and after each chunk records the SHA-256 of its frames in
``OUT/split.json`` (:data:`MANIFEST_NAME`). ``--resume`` keeps the frames on
disk whose bytes match it and renders the rest. Ctrl-C cancels the tasks
still out, writes what has come back, prints the summary and exits 130.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import taichi as ti

from engine import outputs
from engine.app import cluster, render_job, resident, runtime
from engine.app.frame_loop import Progress, render_sequence
from engine.app.interrupts import GracefulStop
from engine.build import checkpoint
from engine.errors import EmberError, raise_all
from engine.outputs.encoded import EncodedFrames
from engine.outputs.png import existing_frames, frame_path, remove_frames, remove_partial_files, write_bytes_atomically
from engine.scene.params import scene_digest
from engine.sim.health import EVERY as HEALTH_EVERY
from engine.sim.health import Health
from engine.sim.timing import MedianMeter

#: The split render's record in its output folder: settings, and the SHA-256 of every frame written.
MANIFEST_NAME = "split.json"
#: Chunks per worker when K is chosen: enough that a slow chunk does not leave the others idle at the end.
CHUNKS_PER_WORKER = 4
#: Most bytes of raw frames one chunk holds before it returns them [bytes]; caps K for large frames.
MAX_CHUNK_BYTES = 512 * 2**20
#: Settings a resumed split render must share with the one before.
SETTINGS = ("scene", "width", "height", "seed", "frames", "transparent", "integrator")
#: Options of ``ember render`` a split render cannot honour, each with why.
UNSUPPORTED = {
    "checkpoint_every": "--workers keeps its checkpoints in memory, one per chunk (--chunk K sets their spacing); "
                        "leave out --checkpoint-every",
    "profile": "--profile times the stages of one process's frames; profile a serial render",
    "contact_sheet": "--contact-sheet is drawn by the serial render; render one there, or use ember wedge's sheet",
    "cache": "--cache writes the simulation from one process; run it as a serial render",
    "no_frames": "--no-frames renders nothing to split; run it as a serial render",
}


@dataclass
class SplitJob:
    """A checked split render: the render it splits, and how."""

    render: render_job.RenderJob
    workers: int | None
    address: str | None
    chunk: int  # frames per chunk
    threads: int  # Taichi threads of each task, and of the driver's simulation
    resume: bool = False
    kept: dict = field(default_factory=dict)  # frame file name -> SHA-256 of the frames a resume keeps


def requested(args) -> bool:
    """Whether an ``ember render`` command line asks for workers."""
    return getattr(args, "workers", None) is not None or getattr(args, "ray", None) is not None


def chunk_frames(frames: int, workers: int, width: int, height: int) -> int:
    """K, the frames of a chunk: :data:`CHUNKS_PER_WORKER` chunks a worker, at most :data:`MAX_CHUNK_BYTES` of
    frames (4 bytes a pixel), at least 1."""
    wanted = math.ceil(frames / (CHUNKS_PER_WORKER * workers))
    return max(1, min(wanted, MAX_CHUNK_BYTES // (4 * width * height), frames))


def read_manifest(path: Path) -> dict:
    """The manifest at ``path``; a damaged one is a one-line :class:`EmberError`."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise EmberError(f"{path} cannot be read: {error}") from None


def write_manifest(path: Path, manifest: dict) -> None:
    """Write ``manifest`` as JSON to ``path`` atomically."""
    write_bytes_atomically(path, (json.dumps(manifest, indent=1) + "\n").encode())


def kept_frames(directory: Path, recorded: dict) -> dict:
    """The frames of ``recorded`` (file name -> SHA-256) on disk in ``directory`` with exactly those bytes."""
    kept = {}
    for name, digest in recorded.items():
        path = directory / name
        if path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == digest:
            kept[name] = digest
    return kept


def _settings(job: render_job.RenderJob) -> dict:
    return {"scene": scene_digest(job.scene), "width": job.width, "height": job.height,
            "seed": job.seed if job.seed is not None else job.scene.seed, "frames": job.frames,
            "transparent": job.transparent, "integrator": job.integrator,
            "precision": job.precision}


def _base_render(args, **changes):
    """``render_job.prepare`` of the command line with ``changes``, and its problems."""
    base = argparse.Namespace(**{**vars(args), "resume": False, "overwrite": True, **changes})
    return render_job.prepare_or_problems(base)


def prepare(args) -> SplitJob:
    """Check an ``ember render --workers N`` (or ``--ray``) command line; raise every problem, one line each.

    The scene, size, seed, frames and output folder are checked as ``ember
    render`` checks them; with ``--resume`` the size, seed and frame count not
    given are the earlier split render's, and those given must agree.
    """
    address = cluster.cluster_address(args.ray)
    problems = cluster.option_problems(args.workers, args.ray, "--workers" if args.ray is None else "--ray")
    if args.chunk is not None and args.chunk < 1:
        problems.append(f"chunk must be at least 1 frame, got {args.chunk}")
    if args.resume and args.overwrite:
        problems.append("--resume continues the frames in the output folder and --overwrite deletes them; choose one")
    problems += [why for option, why in UNSUPPORTED.items() if getattr(args, option, None)]
    job, found = _base_render(args)
    problems += found
    manifest = None
    if job is not None and args.resume:
        path = job.out / MANIFEST_NAME
        if not path.is_file():
            problems.append(f"nothing to resume in {job.out}/: it has no {MANIFEST_NAME} (a render with --workers "
                            "keeps one)")
        else:
            try:
                manifest = read_manifest(path)
            except EmberError as error:
                problems += error.problems
        if manifest is not None:
            saved = manifest.get("settings", {})
            fill = {"frames": args.frames or saved.get("frames"), "seed": args.seed if args.seed is not None else
                    saved.get("seed"), "size": args.size or f"{saved.get('width')}x{saved.get('height')}"}
            job, found = _base_render(args, **fill)
            problems += found
            if job is not None:
                now = _settings(job)
                problems += [f"the split render in {job.out}/ was made with other scene parameters (preset, --set "
                             "or --config differ)" if key == "scene" else
                             f"the split render in {job.out}/ was made with {key} {saved.get(key)}, not {now[key]}"
                             for key in SETTINGS if saved.get(key) != now[key]]
    if job is not None:
        if job.format != "png":
            problems.append(f"--workers renders a PNG sequence into a folder, not {job.format}; leave out --format "
                            "and name a folder with --out")
        elif not args.resume and not args.overwrite:
            problems += render_job.folder_problems(job.out, False, False)
            if not problems and (job.out / MANIFEST_NAME).exists():
                problems.append(f"output folder {job.out}/ already holds a {MANIFEST_NAME} from an earlier render; "
                                "pass --overwrite to replace it, --resume to continue it, or choose another --out")
    raise_all(problems)
    workers = args.workers or (None if address else 1)
    threads = args.threads or (cluster.local_threads(workers, None) if not address else 1)
    chunk = args.chunk or (manifest or {}).get("chunk") or chunk_frames(job.frames, workers or os.cpu_count() or 1,
                                                                        job.width, job.height)
    kept = kept_frames(job.out, manifest.get("sha256", {})) if manifest else {}
    return SplitJob(render=job, workers=workers, address=address, chunk=chunk, threads=threads,
                    resume=bool(args.resume), kept=kept)


def plan_chunks(missing: list[int], chunk: int) -> list[tuple[int, int]]:
    """``(first frame, frames)`` of the chunks that render ``missing`` (sorted frame numbers): each run of
    consecutive frames cut into pieces of at most ``chunk``."""
    chunks, start, previous = [], None, None
    for index in missing:
        if start is None or index != previous + 1 or index - start == chunk:
            if start is not None:
                chunks.append((start, previous + 1 - start))
            start = index
        previous = index
    if start is not None:
        chunks.append((start, previous + 1 - start))
    return chunks


def _world_for(scene, settings: dict, threads: int, arch: str):
    """A world built from ``scene`` and ``settings`` in this process (the resident one when it fits:
    a worker builds for its first chunk of a render only), and whether it was built for this call."""
    runtime.init(arch, threads=threads, precision=settings.get("precision", "f32"))
    options = {"integrator": settings["integrator"]} if settings["integrator"] else {}
    return resident.world_for(scene, settings["width"], settings["height"], seed=settings["seed"], **options)


def render_chunk(scene, settings: dict, state: bytes, frames: int, threads: int, arch: str) -> dict:
    """The task of one chunk: restore ``state`` into a world built from ``scene`` and render ``frames`` frames.

    A worker keeps its world for its next chunk of the same render, so only its
    first chunk builds and compiles (or loads the kernels from Taichi's cache).

    Returns ``{"first", "frames": {index: PNG bytes}, "render_ms", "wall_seconds", "cpu_seconds",
    "startup_seconds", "built"}``: the start-up is what comes before the second frame (Taichi's start
    and the build when ``built``, the restore, the first frame with its compiling).
    """
    clock = cluster.TaskClock()
    world, built = _world_for(scene, settings, threads, arch)
    checkpoint.restore_bytes(world, state, "of the chunk")
    first = world.frame
    encoded = EncodedFrames()
    summary = render_sequence(world, frames, None, progress=False, output=encoded,
                              transparent=settings["transparent"], recorders=cluster.FaultPoint.from_environment())
    startup = time.perf_counter() - clock.wall - (summary.wall_seconds - summary.first_frame_seconds)
    return clock.costs(first=first, frames=encoded.frames, render_ms=summary.render_ms.median(),
                       startup_seconds=startup, built=built)


@dataclass
class _Tally:
    """What the driver has written so far."""

    written: int = 0
    chunks: int = 0
    render_ms: list = field(default_factory=list)  # each chunk's median [ms]


def execute(job: SplitJob) -> int:
    """Simulate, hand the chunks to the workers, write their frames; the exit code (130 after Ctrl-C)."""
    r = job.render
    out = r.out
    start = time.perf_counter()
    driver_cpu = time.process_time()
    manifest_path = out / MANIFEST_NAME
    if job.resume:
        for path in existing_frames(out):
            if path.name not in job.kept:
                path.unlink()
    elif out.is_dir():
        remove_frames(out)
        for name in (checkpoint.CHECKPOINT_NAME, outputs.SHEET_NAME, MANIFEST_NAME):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    remove_partial_files(out)
    settings = _settings(r)
    manifest = {"preset": r.scene.name, "settings": settings, "chunk": job.chunk, "sha256": dict(job.kept),
                "chunks": []}
    missing = [i for i in range(r.frames) if frame_path(out, i).name not in job.kept]
    chunks = plan_chunks(missing, job.chunk)
    backend = runtime.init(r.arch, threads=job.threads, precision=r.precision)
    options = {"integrator": r.integrator} if r.integrator else {}
    world, _built = resident.world_for(r.scene, r.width, r.height, seed=r.seed, **options)
    verb = f"resuming {r.scene.name}: {len(missing)} of" if job.resume else f"rendering {r.scene.name}:"
    if not r.quiet:
        print(f"{verb} {r.frames} frames at {r.width}x{r.height} on {backend} into {out}/, {len(chunks)} chunks "
              f"of up to {job.chunk} frames on workers")
    write_manifest(manifest_path, manifest)
    tally, health, simulate_ms = _Tally(), Health(), MedianMeter()
    costs = cluster.Costs()
    bar = Progress(len(missing)) if r.progress else None
    stopped = ""
    with cluster.Cluster(job.workers, job.address, job.threads) as ray_cluster, GracefulStop() as stop:
        pending: dict = {}

        def collect(timeout: float) -> None:
            for ref in ray_cluster.finished(list(pending), timeout):
                if stop.requested:
                    break  # what has not been written is cancelled with the rest
                pending.pop(ref)
                result = ray_cluster.result(ref)
                _write_chunk(out, result, manifest, costs, tally)
                write_manifest(manifest_path, manifest)  # after the frames: it never lists a frame not on disk
                if bar:
                    bar.update(tally.written, detail=f"{tally.chunks}/{len(chunks)} chunks")

        queue = list(chunks)
        for index in range(r.frames + 1):  # the whole sequence: the health and counts are the serial render's
            while queue and queue[0][0] == world.frame:
                first, count = queue.pop(0)
                state = ray_cluster.put(checkpoint.to_bytes(world))
                pending[ray_cluster.submit(render_chunk, r.scene, settings, state, count, job.threads, r.arch)] = \
                    (first, count)
            if index == r.frames or stop.requested:
                break
            t0 = time.perf_counter()
            world.step()
            ti.sync()
            simulate_ms.add(1e3 * (time.perf_counter() - t0))
            if index % HEALTH_EVERY == 0:
                health.sample(world)
            collect(0)
        health.sample(world)
        while pending and not stop.requested:
            collect(cluster.POLL_SECONDS)
        if stop.requested:
            ray_cluster.cancel(list(pending))
            stopped = stop.signal_name or "a stop request"
        where = ray_cluster.describe()
    if bar:
        bar.close()
    wall = time.perf_counter() - start
    stats = world.stats()
    lines = [f"frames        {tally.written} in {wall:.2f} s ({tally.written / max(wall, 1e-9):.1f} fps), "
             f"{tally.chunks} chunks of up to {job.chunk}"
             + (f"; {len(job.kept)} kept from before" if job.kept else ""),
             f"per frame     simulate {simulate_ms.median():.2f} ms (the driver's pass, no rendering), render "
             f"{_median(tally.render_ms):.2f} ms (median of the chunks' medians)",
             _startup_line(manifest["chunks"]),
             f"particles     peak {stats['peak_alive']} live, {stats['spawned']} spawned, "
             f"{stats['dropped']} dropped spawns" + ("" if not stopped else " (simulated so far)"),
             health.line(stats["nonfinite"]),
             *costs.lines(wall, where, time.process_time() - driver_cpu)]
    if stopped:
        lines.append(f"stopped       by {stopped}; {tally.written} frames written, each whole; continue with --resume")
    lines.append(f"output        {out}/: {len(manifest['sha256'])} of {r.frames} frames, recorded in "
                 f"{manifest_path.name}")
    for line in lines if not r.quiet else [line for line in lines if line.startswith("stopped")]:
        print(line, file=sys.stderr if r.quiet else sys.stdout)
    return (128 + int(stop.received)) if stopped else 0


def _write_chunk(out: Path, result: dict, manifest: dict, costs: cluster.Costs, tally: _Tally) -> None:
    """Write a finished chunk's frames into ``out`` and note them in ``manifest``."""
    hashes = {}
    for index, data in sorted(result["frames"].items()):
        path = frame_path(out, index)
        write_bytes_atomically(path, data)
        hashes[path.name] = hashlib.sha256(data).hexdigest()
    manifest["sha256"].update(hashes)
    manifest["chunks"].append({"first": result["first"], "frames": len(hashes),
                               "seconds": round(result["wall_seconds"], 3),
                               "cpu_seconds": round(result["cpu_seconds"], 3),
                               "startup_seconds": round(result["startup_seconds"], 3), "built": result["built"]})
    costs.add(result)
    tally.written += len(hashes)
    tally.chunks += 1
    tally.render_ms.append(result["render_ms"])


def _startup_line(chunks: list) -> str:
    """The chunks' start-up: with a build (a worker's first chunk) and without (its world kept), medians."""
    built = [c["startup_seconds"] for c in chunks if c["built"]]
    kept = [c["startup_seconds"] for c in chunks if not c["built"]]
    line = f"chunk start   {_median(built):.2f} s to build, restore and compile ({len(built)} chunks)"
    return line + (f", {_median(kept):.3f} s to restore into a kept world ({len(kept)})" if kept else "")


def _median(values: list) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2] if ordered else 0.0

