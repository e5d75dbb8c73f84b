"""``ember wedge``: every combination of a few parameter values rendered, recorded and laid out side by side.

``--vary KEY=V1,V2,...`` takes values in the syntax of ``--set`` (commas
inside brackets or a spec's parentheses belong to the value:
``gravity=(0,-3,0),(0,-9.8,0)``), or a range of whole numbers ``A..B``
(``seed=1..8``). Each combination is a variant: an ``ember render`` of the
preset with those values as ``--set`` after the command line's own
(:func:`engine.app.render_job.prepare` checks it, so its frames are byte for
byte that render's), into ``OUT/NAME/`` (or ``OUT/NAME.gif`` with
``--format``), its name made of its values (``rate=5_seed=3``). Every value
is checked on its own, then every variant, before anything is rendered.

``OUT/wedge.json`` records each variant: its overrides, seed, frame count,
timings, health line and the SHA-256 of every file it wrote; it is written
after each variant, once its files are whole. ``--resume`` keeps the
variants whose files match it. ``OUT/wedge_sheet.png`` lays the variants
out at the ``--sheet-frames`` (:mod:`engine.outputs.wedge_sheet`).

With one worker and no ``--ray`` the variants render in turn in this
process; otherwise each is a Ray task (:mod:`engine.app.cluster`) that renders
into a folder of its own worker and returns the files' bytes, which this
process writes.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import re
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, ImageSequence

from engine import outputs
from engine.app import cluster, render_job
from engine.app.discovery import load_scene
from engine.app.frame_loop import Progress
from engine.app.interrupts import GracefulStop
from engine.app.split_render import read_manifest, write_manifest
from engine.errors import EffectError, EmberError, raise_all
from engine.outputs.png import existing_frames, write_bytes_atomically
from engine.outputs.wedge_sheet import WEDGE_TILE_WIDTH, compose_wedge, tile_of
from engine.scene.params import apply_overrides, collect_overrides, parse_assignment, scene_digest

#: The wedge's record and its sheet, in its folder.
MANIFEST_NAME, SHEET_NAME = "wedge.json", "wedge_sheet.png"
#: Most variants one wedge renders.
MAX_VARIANTS = 4096
#: Formats a variant may be written as (the file ones, one file each; png: a folder of frames).
FORMATS = ("png", "gif", "webp", "apng", "mp4")
#: Frames on the sheet when ``--sheet-frames`` is not given: at a third, two thirds and the end.
DEFAULT_SHEET_FRAMES = 3
#: Settings a kept variant must share with the variant asked for.
KEPT_SETTINGS = ("scene", "width", "height", "frames", "format", "transparent", "seed")


@dataclass(frozen=True)
class Variant:
    """One combination: its values (key -> value text, in the order of ``--vary``), name and render."""

    values: dict
    name: str
    job: render_job.RenderJob

    @property
    def seed(self) -> int:
        return self.job.seed if self.job.seed is not None else self.job.scene.seed

    def settings(self) -> dict:
        j = self.job
        return {"scene": scene_digest(j.scene), "width": j.width, "height": j.height, "frames": j.frames,
                "format": j.format, "transparent": j.transparent, "seed": self.seed}


@dataclass
class WedgeJob:
    """A checked ``ember wedge``."""

    preset: str
    varied: list  # [(key, [value text, ...])]
    variants: list  # [Variant] in grid order: the first key slowest
    out: Path
    sheet_frames: list
    fps: float
    workers: int
    address: str | None
    threads: int | None
    progress: bool  # the progress bar and the lines that say what runs and how it went (not --quiet)
    base: list  # the command line's own --set / --config overrides, as "key=value" text
    kept: dict = field(default_factory=dict)  # variant name -> its manifest entry, for those --resume keeps
    previous: dict | None = None  # the manifest before this run

    @property
    def on_ray(self) -> bool:
        return self.workers > 1 or self.address is not None


# --- the values -----------------------------------------------------------------------------------------------


def split_values(text: str) -> list[str]:
    """``"(0,-3,0),(0,-9.8,0)"`` -> ``["(0,-3,0)", "(0,-9.8,0)"]``: commas outside brackets and quotes."""
    values, depth, quote, current = [], 0, "", []
    for char in text:
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "([{":
            depth += 1
        elif char in ")]}":
            depth -= 1
        elif char == "," and depth == 0:
            values.append("".join(current).strip())
            current = []
            continue
        current.append(char)
    values.append("".join(current).strip())
    return values


def parse_vary(text: str) -> tuple[str, list[str]]:
    """``"seed=1..3"`` -> ``("seed", ["1", "2", "3"])``; a one-line :class:`EmberError` for a malformed one."""
    assignment = parse_assignment(text, "--vary")
    values = split_values(assignment.value)
    if len(values) == 1 and (found := re.fullmatch(r"\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*", values[0])):
        low, high = int(found[1]), int(found[2])
        if high < low:
            raise EmberError(f"--vary {assignment.key}: the range {low}..{high} is empty (write the low end first)")
        values = [str(v) for v in range(low, high + 1)]
    if any(not v for v in values):
        raise EmberError(f"--vary {assignment.key}: an empty value in {assignment.value!r}")
    if len(set(values)) != len(values):
        raise EmberError(f"--vary {assignment.key}: a value is given twice in {assignment.value!r}")
    return assignment.key, values


def _slug(value: str) -> str:
    slug = re.sub(r"[^A-Za-z0-9.+-]+", "_", value).strip("_")
    return slug or "_"


def variant_name(values: dict, short: dict) -> str:
    """``rate=5_seed=3``: each varied key (``short``: the name it goes by) and its value, file-name safe."""
    return "_".join(f"{short[key]}={_slug(value)}" for key, value in values.items())


def _short_names(keys: list[str]) -> dict:
    """Each key's last part where that is unambiguous among ``keys``, else the whole dotted key."""
    last = [key.rsplit(".", 1)[-1] for key in keys]
    return {key: part if last.count(part) == 1 else key for key, part in zip(keys, last)}


def sheet_frame_numbers(text: str | None, frames: int) -> tuple[list[int], list[str]]:
    """The frames of the sheet: ``--sheet-frames 0,12,23`` (``-1`` the last), else a third, two thirds, the end."""
    if text is None:
        count = min(DEFAULT_SHEET_FRAMES, frames)
        return sorted({max(0, round(frames * (k + 1) / count) - 1) for k in range(count)}), []
    numbers = []
    for part in text.split(","):
        part = part.strip()
        if not re.fullmatch(r"-?\d+", part):
            return [], [f"--sheet-frames takes frame numbers separated by commas (e.g. 0,12,23; -1 is the last), "
                        f"got {text!r}"]
        number = int(part) + (frames if int(part) < 0 else 0)
        if not 0 <= number < frames:
            return [], [f"--sheet-frames: frame {part} is outside the {frames} frames rendered"]
        numbers.append(number)
    return sorted(set(numbers)), []


# --- checking -------------------------------------------------------------------------------------------------


def _render_args(args, out: Path, sets: list[str], **changes) -> argparse.Namespace:
    """The ``ember render`` command line of one variant."""
    values = {"preset": args.preset, "frames": args.frames, "fps": args.fps, "seed": args.seed, "arch": args.arch,
              "threads": args.threads, "size": args.size, "config": args.config, "set": sets,
              "substeps": args.substeps, "integrator": args.integrator, "out": str(out), "format": args.format,
              "transparent": args.transparent, "quiet": True, "overwrite": True, "resume": False,
              "checkpoint_every": None, "contact_sheet": False}
    values.update(changes)
    return argparse.Namespace(**values)


def _prepare_render(namespace) -> tuple[render_job.RenderJob | None, list[str]]:
    return render_job.prepare_or_problems(namespace)


def prepare(args) -> WedgeJob:
    """Check an ``ember wedge`` command line; raise every problem, one line each, before anything is rendered.

    The options every variant shares are checked once; then each ``--vary``
    value alone (``error: --vary rate=-1: ...``), then each variant.
    """
    problems = []
    workers = args.workers if args.workers is not None else 1
    if workers > 1 or args.ray is not None:
        problems += cluster.option_problems(args.workers, args.ray, "ember wedge with more than one worker"
                                            if args.ray is None else "--ray")
    elif workers < 1:
        problems.append(f"workers must be at least 1, got {workers}")
    if args.resume and args.overwrite:
        problems.append("--resume keeps the variants already rendered and --overwrite deletes them; choose one")
    varied = []
    for text in args.vary:
        try:
            key, values = parse_vary(text)
        except EmberError as error:
            problems += error.problems
            continue
        if any(key == k for k, _ in varied):
            problems.append(f"--vary {key} is given twice; list all its values in one --vary")
        varied.append((key, values))
    try:
        scene = load_scene(args.preset)
    except EmberError as error:
        if isinstance(error, EffectError):
            raise
        raise_all(problems + error.problems)
    base_sets = list(args.set or [])
    try:
        base_overrides = collect_overrides(args.config, base_sets)
    except EmberError as error:
        raise_all(problems + error.problems)
    for key, _ in varied:
        if any(o.key == key for o in base_overrides):
            problems.append(f"{key} is both given (--set or --config) and varied (--vary); leave one out")
        if key == "seed" and args.seed is not None:
            problems.append("--seed fixes the seed of every variant, and --vary seed varies it; leave one out")
    out = Path(args.out) if args.out else Path("renders") / f"{scene.name}_wedge"
    previous = None
    if out.exists() and not out.is_dir():
        problems.append(f"output {out} exists and is not a folder")
    elif args.resume:
        if not (out / MANIFEST_NAME).is_file():
            problems.append(f"nothing to resume in {out}/: it has no {MANIFEST_NAME}")
        else:
            try:
                previous = read_manifest(out / MANIFEST_NAME)
            except EmberError as error:
                problems += error.problems
    elif out.is_dir() and any(out.iterdir()) and not args.overwrite:
        problems.append(f"output folder {out}/ is not empty; pass --overwrite to replace an earlier wedge, --resume "
                        "to continue it, or choose another --out")
    changes = {}
    if previous:  # what the command line leaves out is the earlier wedge's
        changes = {k: v for k, v in (("frames", args.frames or previous.get("frames")),
                                     ("size", args.size or previous.get("size"))) if v is not None}
    suffix = outputs.FORMATS[args.format or "png"].suffix or ""
    base, found = _prepare_render(_render_args(args, out / "base", base_sets, **changes))
    if found:  # a problem every variant shares: said once
        raise_all(problems + found)
    for key, values in varied:  # each value alone, so a bad one is named once
        for value in values:
            try:
                apply_overrides(scene, [*base_overrides, parse_assignment(f"{key}={value}", "--vary")])
            except EmberError as error:
                problems += [f"--vary {key}={value}: {line}" for line in error.problems]
    count = int(np.prod([len(v) for _, v in varied])) if varied else 0
    if count > MAX_VARIANTS:
        problems.append(f"--vary makes {count} variants, over the {MAX_VARIANTS} one wedge renders; vary fewer values")
    frames_at, found = sheet_frame_numbers(args.sheet_frames, base.frames)
    problems += found
    raise_all(problems)
    short = _short_names([k for k, _ in varied])
    variants, names = [], set()
    for combination in itertools.product(*[values for _, values in varied]):
        values = dict(zip([k for k, _ in varied], combination))
        name = variant_name(values, short)
        while name in names:  # two values with one file-name form
            name += "~"
        names.add(name)
        sets = base_sets + [f"{k}={v}" for k, v in values.items()]
        job, found = _prepare_render(_render_args(args, out / (name + suffix), sets, **changes))
        problems += [f"variant {name}: {line}" for line in found]
        if job is not None:
            variants.append(Variant(values, name, job))
    raise_all(problems)
    kept = {}
    if previous:
        entries = {entry["name"]: entry for entry in previous.get("variants", [])}
        for variant in variants:
            entry = entries.get(variant.name)
            if entry and entry.get("complete") and all(entry.get(k) == v for k, v in variant.settings().items()) \
                    and files_match(out, entry):
                kept[variant.name] = entry
    address = cluster.cluster_address(args.ray) if args.ray is not None or workers > 1 else None
    if address:
        threads = args.threads or 1
    elif workers > 1:
        threads = cluster.local_threads(workers, args.threads)
    else:
        threads = args.threads
    return WedgeJob(preset=scene.name, varied=varied, variants=variants, out=out, sheet_frames=frames_at,
                    fps=base.scene.fps, workers=workers, address=address, threads=threads, progress=not args.quiet,
                    base=base_sets, kept=kept, previous=previous)


def files_match(out: Path, entry: dict) -> bool:
    """Whether every file a manifest entry lists is on disk with its recorded SHA-256."""
    where = out / entry["path"]
    folder = where if entry.get("format", "png") == "png" else where.parent
    files = entry.get("sha256", {})
    return bool(files) and all((folder / name).is_file() and
                               hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest
                               for name, digest in files.items())


# --- rendering ------------------------------------------------------------------------------------------------


def _summary_fields(summary) -> dict:
    return {"frames": summary.first + summary.frames, "complete": not summary.stopped,
            "simulate_ms": round(summary.simulate_ms.median(), 3), "render_ms": round(summary.render_ms.median(), 3),
            "first_frame_seconds": round(summary.first_frame_seconds, 3),
            "health": summary.health.line(summary.stats.get("nonfinite", 0)).split(None, 1)[-1],
            "peak_alive": summary.stats.get("peak_alive", 0), "spawned": summary.stats.get("spawned", 0)}


def render_variant(job: render_job.RenderJob, threads: int | None) -> dict:
    """The task of one variant on a worker: render it into a folder of this worker's, and return its files.

    Returns ``{"files": {name: bytes}, ...}`` with the fields of the variant's manifest entry.
    """
    clock = cluster.TaskClock()
    with tempfile.TemporaryDirectory(prefix="ember-wedge-") as folder:
        local = dataclasses.replace(job, out=Path(folder) / job.out.name, threads=threads, progress=False)
        summary = render_job.render(local, recorders=cluster.FaultPoint.from_environment(), announce=False)
        paths = sorted(p for p in local.out.iterdir() if p.is_file()) if local.out.is_dir() else [local.out]
        files = {p.name: p.read_bytes() for p in paths}
    return clock.costs(files=files, startup_seconds=summary.first_frame_seconds, **_summary_fields(summary))


def _entry(variant: Variant, job: WedgeJob, result: dict, hashes: dict) -> dict:
    return {"name": variant.name, "path": variant.job.out.relative_to(job.out).as_posix(),
            "overrides": dict(variant.values), **variant.settings(),
            **{k: v for k, v in result.items() if k not in ("files", "frames", "wall_seconds", "cpu_seconds")},
            "frames": result["frames"], "seconds": round(result["wall_seconds"], 3),
            "cpu_seconds": round(result["cpu_seconds"], 3), "sha256": hashes}


def _write_files(variant: Variant, files: dict) -> dict:
    """Write a variant's files where they belong, each whole; their SHA-256 by name."""
    target = variant.job.out
    folder = target if variant.job.format == "png" else target.parent
    folder.mkdir(parents=True, exist_ok=True)
    hashes = {}
    for name, data in files.items():
        write_bytes_atomically(folder / name, data)
        hashes[name] = hashlib.sha256(data).hexdigest()
    return hashes


def _clear(job: WedgeJob) -> None:
    """Remove what this wedge will write again, and with ``--overwrite`` what the earlier wedge wrote."""
    paths = {v.job.out for v in job.variants if v.name not in job.kept}
    if job.previous is None and (job.out / MANIFEST_NAME).is_file():
        try:
            paths |= {job.out / e["path"] for e in read_manifest(job.out / MANIFEST_NAME).get("variants", [])}
        except EmberError:
            pass  # a damaged manifest: the variants of this wedge are still cleared
    for path in paths:
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
    (job.out / SHEET_NAME).unlink(missing_ok=True)


def execute(job: WedgeJob) -> int:
    """Render the variants not kept, write the manifest after each and the sheet at the end; the exit code."""
    start, driver_cpu = time.perf_counter(), time.process_time()
    _clear(job)
    job.out.mkdir(parents=True, exist_ok=True)
    todo = [v for v in job.variants if v.name not in job.kept]
    first = job.variants[0].job
    frames_total = sum(v.job.frames for v in todo)
    if job.progress:  # not --quiet
        print(f"wedge of {job.preset}: {len(job.variants)} variants of {first.frames} frames at "
              f"{first.width}x{first.height} into {job.out}/"
              + (f", {len(job.kept)} kept from before" if job.kept else "")
              + (f", on {job.workers} workers" if job.on_ray else ", in turn in this process"))
    entries = dict(job.kept)
    manifest = _manifest(job, entries)
    write_manifest(job.out / MANIFEST_NAME, manifest)
    bar = Progress(frames_total) if job.progress and todo else None
    done_frames, costs, stopped, where = 0, cluster.Costs(), None, "this process, one variant at a time"

    def finish(variant: Variant, result: dict, hashes: dict) -> None:
        nonlocal done_frames
        entries[variant.name] = _entry(variant, job, result, hashes)
        write_manifest(job.out / MANIFEST_NAME, _manifest(job, entries))
        costs.add(result)
        done_frames += variant.job.frames
        if bar:
            bar.update(done_frames, detail=f"{len(entries) - len(job.kept)}/{len(todo)} variants")

    if job.on_ray:
        with cluster.Cluster(job.workers, job.address, job.threads or 1) as ray_cluster, GracefulStop() as stop:
            pending = {ray_cluster.submit(render_variant, v.job, ray_cluster.threads): v for v in todo}
            while pending and not stop.requested:
                for ref in ray_cluster.finished(list(pending)):
                    if stop.requested:
                        break  # what has not been written is cancelled with the rest
                    variant = pending.pop(ref)
                    result = ray_cluster.result(ref)
                    finish(variant, result, _write_files(variant, result.pop("files")))
            if stop.requested:
                ray_cluster.cancel(list(pending))
                stopped = stop
            where = ray_cluster.describe()
    else:
        with GracefulStop() as stop:
            for variant in todo:
                clock = cluster.TaskClock()
                summary = render_job.render(dataclasses.replace(variant.job, threads=job.threads), stop,
                                            announce=False)
                result = clock.costs(startup_seconds=summary.first_frame_seconds, **_summary_fields(summary))
                if summary.stopped:
                    stopped = stop
                    break
                finish(variant, result, _hashes_on_disk(variant))
    if bar:
        bar.close()
    sheet = _write_sheet(job, entries)
    wall = time.perf_counter() - start
    manifest = _manifest(job, entries, wall)
    write_manifest(job.out / MANIFEST_NAME, manifest)
    rendered = len(entries) - len(job.kept)
    driver_cpu = time.process_time() - driver_cpu - (0.0 if job.on_ray else costs.cpu_seconds)
    lines = [f"variants      {rendered} rendered" + (f", {len(job.kept)} kept" if job.kept else "")
             + f" of {len(job.variants)}, {done_frames} frames in {wall:.2f} s",
             *costs.lines(wall, where, driver_cpu)]
    unhealthy = [v.name for v in job.variants if v.name in entries and _unhealthy(entries[v.name]["health"])]
    if unhealthy:
        lines.append(f"health        not ok: {', '.join(unhealthy)} (see {MANIFEST_NAME})")
    if stopped is not None:
        lines.append(f"stopped       by {stopped.signal_name or 'a stop request'}; {len(job.variants) - len(entries)} "
                     "variants not rendered, every file on disk is complete; continue with --resume")
    lines.append(f"output        {job.out}/{MANIFEST_NAME}" + (f" and {sheet.name}" if sheet else ""))
    if job.progress:  # not --quiet
        print("\n".join(lines))
    elif stopped is not None:
        print(next(line for line in lines if line.startswith("stopped")), file=sys.stderr)
    return stopped.exit_code if stopped is not None else 0


def _unhealthy(health: str) -> bool:
    """Whether a variant's health line reports trouble: a runaway network or non-finite particles."""
    return "RUNAWAY" in health or health.rsplit(",", 1)[-1].strip() != "0 non-finite"


def _hashes_on_disk(variant: Variant) -> dict:
    out = variant.job.out
    paths = existing_frames(out, ".png") if variant.job.format == "png" else [out]
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def _manifest(job: WedgeJob, entries: dict, wall: float | None = None) -> dict:
    first = job.variants[0].job
    return {"preset": job.preset, "frames": first.frames, "size": f"{first.width}x{first.height}", "fps": job.fps,
            "format": first.format, "set": job.base, "varied": [{"key": k, "values": v} for k, v in job.varied],
            "sheet_frames": job.sheet_frames, "wall_seconds": None if wall is None else round(wall, 3),
            "variants": [entries[v.name] for v in job.variants if v.name in entries]}


# --- the sheet ------------------------------------------------------------------------------------------------


def grid(varied: list) -> tuple[list[str], list[str], list[dict]]:
    """Row headings, column headings and, for each row, the values it fixes (the second key is the columns)."""
    keys = [k for k, _ in varied]
    short = _short_names(keys)
    columns = [f"{short[keys[1]]}={v}" for v in varied[1][1]] if len(keys) > 1 else [""]
    row_keys = [keys[0]] + keys[2:]
    rows, fixed = [], []
    for combination in itertools.product(*[dict(varied)[k] for k in row_keys]):
        values = dict(zip(row_keys, combination))
        rows.append("  ".join(f"{short[k]}={v}" for k, v in values.items()))
        fixed.append(values)
    return rows, columns, fixed


def _frames_of(variant: Variant, wanted: list[int]) -> dict:
    """The tiles of frames ``wanted`` of a rendered variant, read from its files."""
    out, tiles = variant.job.out, {}
    if variant.job.format == "png":
        for index in wanted:
            path = out / f"frame_{index:04d}.png"
            if path.is_file():
                with Image.open(path) as image:
                    tiles[index] = tile_of(np.asarray(image))
    elif variant.job.format != "mp4" and out.is_file():
        with Image.open(out) as animation:
            for index, frame in enumerate(ImageSequence.Iterator(animation)):
                if index in wanted:
                    tiles[index] = tile_of(np.asarray(frame.convert("RGBA" if variant.job.transparent else "RGB")))
    return tiles


def _write_sheet(job: WedgeJob, entries: dict) -> Path | None:
    """``OUT/wedge_sheet.png`` of the variants rendered (mp4 variants cannot be read back and show empty)."""
    if not entries:
        return None
    rows, columns, fixed = grid(job.varied)
    keys = [k for k, _ in job.varied]
    first = job.variants[0].job
    width = min(first.width, WEDGE_TILE_WIDTH)
    size = (width, max(1, round(first.height * width / first.width)))
    cells = {}
    for variant in job.variants:
        if variant.name not in entries:
            continue
        row = fixed.index({k: variant.values[k] for k in [keys[0]] + keys[2:]})
        column = job.varied[1][1].index(variant.values[keys[1]]) if len(keys) > 1 else 0
        cells[(row, column)] = _frames_of(variant, job.sheet_frames)
    title = f"{job.preset}: {len(job.variants)} variants, {first.frames} frames at {first.width}x{first.height}"
    if job.base:
        title += "; " + " ".join(job.base)
    path = job.out / SHEET_NAME
    partial = path.with_name(path.name + ".tmp")
    compose_wedge(cells, rows, columns, job.sheet_frames, job.fps, title, size).save(partial, format="PNG")
    partial.replace(path)
    return path

