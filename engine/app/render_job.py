"""``ember render`` after parsing: check everything, then build, resume, render and report.

:func:`prepare` gathers every problem with a command line (the options, the
parameter overrides, the output folder, the checkpoint to resume from) and
raises them together, one line each, before Taichi starts or anything is
written. :func:`execute` builds the world, restores the checkpoint or clears
the folder as asked, renders, and returns the exit code.

The output folder policy: a folder that already holds frames (or a
checkpoint) is refused unless ``--overwrite`` (delete them first) or
``--resume`` (continue from the checkpoint, re-rendering the frames after it).

The output format is ``--format``, else the suffix of ``--out``
(``shot.gif``, ``shot.webp``, ``shot.apng``, ``shot.mp4``), else a PNG
sequence. ``--format exr`` is a sequence too, of scene-linear EXR frames
(:mod:`engine.outputs.exr`), with the same folder policy and resume. An
animation is one file: an existing one is replaced only with ``--overwrite``
(atomically, when the new one is complete); it cannot be resumed, so
``--resume`` and ``--checkpoint-every`` are refused for it.
A flipbook atlas (``--format atlas``, :mod:`engine.app.atlas_job`) is one
file too, but keeps its checkpoint and the cells baked so far beside it,
and resumes.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from engine import checks, outputs
from engine.app import atlas_job, resident, runtime
from engine.app.discovery import load_scene
from engine.app.frame_loop import render_sequence
from engine.app.interrupts import GracefulStop
from engine.app.options import check_output_dir, parse_size
from engine.app.profile import kernel_lines, profile_lines
from engine.app.runtime import ARCHES
from engine.build import checkpoint
from engine.build.preflight import check_memory, check_scene_memory
from engine.build.prepare import prepared_scene
from engine.errors import EffectError, EmberError, raise_all
from engine.outputs import exr, pipeline, usd_cache
from engine.outputs.pipeline import require
from engine.outputs.png import existing_frames, frame_index, frame_path, remove_frames, remove_partial_files
from engine.outputs.video import check_available
from engine.render.atlas_layout import AtlasLayout
from engine.scene.params import collect_overrides, scene_digest
from engine.scene.spec import Scene

#: Highest frame rate ``--fps`` accepts [frames/s].
MAX_FPS = 1000.0
#: Image size when ``--size`` is not given (and there is no checkpoint to take it from).
DEFAULT_SIZE = "1280x720"
#: What ``--cache`` writes beside the frames, and the file formats of ``--cache-format`` (the first the default).
CACHES = ("usd",)
CACHE_FORMATS = usd_cache.CACHE_FORMATS


@dataclass
class RenderJob:
    """A checked ``ember render``: what to build and where the frames go."""

    scene: Scene
    frames: int  # length of the whole sequence
    width: int
    height: int
    seed: int | None
    out: Path
    arch: str
    threads: int | None
    progress: bool  # the progress bar (on a terminal)
    checkpoint_every: int | None
    overwrite: bool
    resume_from: Path | None  # the checkpoint to continue from
    integrator: str | None = None
    precision: str = "f32"  # the simulation's float type, "f32" or "f64" (engine.sim.precision)
    quiet: bool = False  # print nothing but errors, and the line of a stop
    format: str = "png"  # a key of engine.outputs.FORMATS
    sheet: Path | None = None  # where the contact sheet goes, if one is asked for
    transparent: bool = False  # RGBA frames without the background
    profile: str | None = None  # a value of engine.app.profile.PROFILES: print the time of each stage
    exr_layers: tuple[str, ...] = ()  # with --format exr: the extra layers (engine.outputs.exr.LAYERS)
    exr_compression: str = exr.DEFAULT_COMPRESSION
    cache: Path | None = None  # the USD cache file, if --cache usd
    images: bool = True  # False: --no-frames, simulate for the cache only
    atlas: AtlasLayout | None = None  # the layout of a --format atlas bake


def requested_fps(args) -> float | None:
    """``--fps`` [frames/s] when given and in (0, :data:`MAX_FPS`], else None (:func:`playback_problems`
    reports one out of range)."""
    return args.fps if args.fps is not None and 0 < args.fps <= MAX_FPS else None


def playback_problems(args) -> list[str]:
    """What is wrong with the options ``render`` and ``preview`` share: frames, fps, seed, arch, threads."""
    problems = []
    if args.frames is not None and args.frames <= 0:
        problems.append(f"frames must be at least 1, got {args.frames}")
    if args.fps is not None and requested_fps(args) is None:
        problems.append(f"fps must be in (0, {MAX_FPS:g}], got {args.fps:g}")
    if args.seed is not None and not checks.is_seed(args.seed):
        problems.append(f"seed must be in [0, 2^{checks.SEED_BITS}), got {args.seed}")
    if args.arch not in ARCHES:
        problems.append(f"unknown arch {args.arch!r}; choose one of {', '.join(ARCHES)}")
    if args.threads is not None and args.threads < 1:
        problems.append(f"threads must be at least 1, got {args.threads}")
    return problems


def _option_problems(args) -> list[str]:
    problems = playback_problems(args)
    if args.checkpoint_every is not None and args.checkpoint_every < 1:
        problems.append(f"checkpoint-every must be at least 1 frame, got {args.checkpoint_every}")
    if args.resume and args.overwrite:
        problems.append("--resume continues the frames in the output folder and --overwrite deletes them; "
                        "choose one")
    return problems


def _folder_problems(out: Path, overwrite: bool, resume: bool) -> list[str]:
    """The output folder policy, as problems (empty: go ahead)."""

    try:
        check_output_dir(out)
    except EmberError as error:
        return [str(error)]
    saved = out / checkpoint.CHECKPOINT_NAME
    if resume:
        if not saved.is_file():
            return [f"nothing to resume in {out}/: it has no {checkpoint.CHECKPOINT_NAME} "
                    "(render with --checkpoint-every K to keep one)"]
        return []
    frames = existing_frames(out)
    if (frames or saved.exists()) and not overwrite:
        held = f"{len(frames)} frame{'s' if len(frames) != 1 else ''}" if frames else "a checkpoint"
        if frames and saved.exists():
            held += " and a checkpoint"
        resume = ", --resume to continue from its checkpoint," if saved.exists() else ""
        return [f"output folder {out}/ already holds {held} from an earlier render; pass --overwrite to replace "
                f"them{resume} or choose another --out"]
    return []


#: The output folder policy of a PNG or EXR sequence, for the commands that share it.
folder_problems = _folder_problems


def _output_choice(args, scene_name: str) -> tuple[str, Path, list[str]]:
    """The format and the output path of a command line, and what is wrong with them."""
    problems = []
    name = getattr(args, "format", None)
    out = Path(args.out) if args.out else None
    suffix = out.suffix.lower() if out is not None else ""
    if name is None:
        name = outputs.SUFFIXES.get(suffix, "png")
        if suffix == ".png":
            problems.append(f"--out {out} ends in .png, but a PNG sequence goes into a folder; name a folder, "
                            "or add --format apng for one animated PNG (or --format atlas for a flipbook texture)")
    spec = outputs.FORMATS[name]
    if out is None:
        out = Path("renders") / (scene_name + spec.tag + (spec.suffix or ""))
    elif suffix in outputs.SUFFIXES and outputs.SUFFIXES[suffix] != name:
        problems.append(f"--out {out} has the suffix of {outputs.SUFFIXES[suffix]}, but --format is {name}")
    elif spec.suffix and not suffix and not out.is_dir():
        out = out.with_name(out.name + spec.suffix)  # --out shots/burst: shots/burst.gif
    return name, out, problems


def _file_problems(name: str, out: Path, overwrite: bool) -> list[str]:
    """The output policy for a format written as one file."""

    if out.is_dir():
        return [f"output {out} is a folder, but --format {name} writes one file; give --out NAME"
                f"{outputs.FORMATS[name].suffix}"]
    try:
        check_output_dir(out.parent)
    except EmberError as error:
        return [str(error)]
    if out.exists() and not overwrite:
        return [f"output file {out} already exists; pass --overwrite to replace it, or choose another --out"]
    if out.exists() and not out.is_file():
        return [f"output {out} exists and is not a file"]
    return []


def _format_problems(args, name: str, frames: int, width: int | None, height: int | None, fps: float,
                     transparent: bool) -> list[str]:
    """What format ``name`` cannot do of what the command line asks."""
    spec = outputs.FORMATS[name]
    problems = []
    if not spec.resumable:
        if args.resume:
            problems.append(f"--resume continues a PNG sequence from its checkpoint; a {name} file is written whole "
                            "at the end, so render it again (with --overwrite)")
        if args.checkpoint_every is not None:
            problems.append(f"--checkpoint-every keeps checkpoints to resume a PNG sequence; --format {name} "
                            "cannot be resumed")
    if transparent and not spec.alpha:
        why = " (GIF has only on-off transparency, which would cut glows to hard edges)" if name == "gif" else ""
        problems.append(f"--transparent needs an alpha channel, which {name} lacks{why}; "
                        "use --format png, webp or apng")
    if name == "gif" and fps > outputs.GIF_MAX_FPS:
        problems.append(f"GIF stores delays in hundredths of a second and players slow delays under 0.02 s, "
                        f"so a GIF plays at most {outputs.GIF_MAX_FPS:g} fps; got {fps:g} (pass --fps "
                        f"{outputs.GIF_MAX_FPS:g} or less, or use --format webp or mp4)")
    if name == "mp4":
        try:
            check_available()
        except EmberError as error:
            problems.append(str(error))
    if name == "exr":
        if not pipeline.available("exr"):
            problems.append(f"--format exr needs the openexr package: {pipeline.INSTALL_HINT}")
        if getattr(args, "contact_sheet", False):
            problems.append("--contact-sheet lays out 8-bit frames; render the sheet from a PNG render of the same "
                            "options (the frames are the same light)")
    else:
        for option in ("exr_layers", "exr_compression"):
            if getattr(args, option, None) is not None:
                problems.append(f"--{option.replace('_', '-')} applies to --format exr, not {name}")
    if spec.holds_frames and width is not None:
        needed = outputs.held_bytes(name, frames, width, height, 4 if transparent else 3)
        if needed > outputs.MAX_HELD_BYTES:
            problems.append(f"--format {name} holds every frame in memory until the end: {frames} frames at "
                            f"{width}x{height} need {needed / 2**30:.1f} GiB, over the "
                            f"{outputs.MAX_HELD_BYTES / 2**30:g} GiB limit; render fewer --frames, a smaller "
                            "--size, or use --format mp4 or png")
        else:
            try:
                check_memory(needed, None, f"holding {frames} frames of {name} at {width}x{height}")
            except EmberError as error:
                problems.append(str(error))
    return problems


def _resume_problems(header: dict, expected: dict, frames: int, out: Path, suffix: str = ".png",
                     frames_on_disk: bool = True) -> list[str]:
    problems = checkpoint.mismatches(header["settings"], expected)
    at = header["frame"]
    if at > frames:
        problems.append(f"the checkpoint is after frame {at - 1}, past the {frames} frames asked for")
    if not frames_on_disk:  # --no-frames, or an atlas (its cells come with the checkpoint)
        return problems
    on_disk = {frame_index(p) for p in existing_frames(out, suffix)}
    missing = [i for i in range(at) if i not in on_disk]
    if missing:
        problems.append(f"cannot resume: {frame_path(out, missing[0], suffix).name} is missing "
                        f"({len(missing)} of the {at} frames before the checkpoint); render again with --overwrite")
    return problems


def _cache_choice(args, name: str, out: Path, header: dict | None, scene_name: str):
    """The cache a command line asks for: (its file or None, whether frames are rendered, problems).

    On ``--resume`` the interrupted render's ``--cache``, ``--cache-format`` and ``--no-frames``
    carry over (its checkpoint holds them), and a resumed cache must exist and reach the checkpoint.
    """
    cache, cache_format = getattr(args, "cache", None), getattr(args, "cache_format", None)
    no_frames = bool(getattr(args, "no_frames", False))
    problems = []
    if header:
        extra = header.get("extra", {})
        if cache and not extra.get("cache"):
            problems.append("the render before the checkpoint kept no cache; resume without --cache")
        if cache_format and extra.get("cache") and cache_format != extra.get("cache_format"):
            problems.append(f"the cache before the checkpoint is {extra.get('cache_format')}; resume without "
                            "--cache-format")
        if no_frames and not extra.get("no_frames"):
            problems.append("the render before the checkpoint rendered frames; resume without --no-frames")
        cache, cache_format = extra.get("cache"), extra.get("cache_format")
        no_frames = bool(extra.get("no_frames", False))
    if cache_format and not cache:
        problems.append("--cache-format chooses the file of --cache; add --cache usd")
    if no_frames:
        if not cache:
            problems.append("--no-frames renders no images and writes only the cache; add --cache usd")
        for flag, given in (("--contact-sheet", getattr(args, "contact_sheet", False)),
                            ("--transparent", getattr(args, "transparent", False))):
            if given:
                problems.append(f"--no-frames renders no images, so {flag} has nothing to draw on; leave one out")
        if name != "png":
            problems.append(f"--no-frames renders no images, so there is no {name} file to write; leave out "
                            "--format and name a folder with --out")
    if not cache:
        return None, not no_frames, problems
    try:
        require("usd", "--cache usd")
    except EmberError as error:
        return None, not no_frames, problems + [str(error)]
    path = usd_cache.cache_path(out, outputs.FORMATS[name].suffix is None, scene_name,
                                cache_format or CACHE_FORMATS[0])
    if header:
        problems += usd_cache.resume_problems(path, scene_name, header["frame"])
    elif path.exists() and not args.overwrite and not args.resume:
        problems.append(f"cache file {path} already exists; pass --overwrite to replace it, or choose another --out")
    return path, not no_frames, problems


def _destination(args, scene_name: str):
    """Where a command line's frames go: (format name, output path, contact sheet path or None,
    the checkpoint header to resume from or None, problems)."""
    problems = []
    name, out, choice = _output_choice(args, scene_name)
    problems += choice
    sequence = outputs.FORMATS[name].suffix is None
    contradictory = args.resume and args.overwrite  # already reported; the folder cannot be judged
    if sequence:
        folder = [] if contradictory else _folder_problems(out, args.overwrite, args.resume)
    else:
        folder = _file_problems(name, out, args.overwrite or args.resume)  # a resumed atlas replaces itself
        if name == "atlas" and not folder and not contradictory:
            folder = atlas_job.destination_problems(out, args.overwrite, args.resume)
    problems += folder
    sheet = outputs.sheet_path(name, out) if getattr(args, "contact_sheet", False) else None
    if sheet is not None and sheet.exists() and not (args.overwrite or args.resume):
        problems.append(f"contact sheet {sheet} already exists; pass --overwrite to replace it, or choose "
                        "another --out")
    header = None
    if args.resume and outputs.FORMATS[name].resumable and not contradictory and not folder:
        try:
            header = checkpoint.read_header(outputs.checkpoint_path(name, out))
        except EmberError as error:
            problems.append(str(error))
    return name, out, sheet, header, problems


def prepare(args) -> RenderJob:
    """Check an ``ember render`` command line; raise every problem found, one line each.

    With ``--resume``, the size, seed, integrator, frame count and
    checkpoint interval not given on the command line are the interrupted
    render's; those given must agree with it (the frame count and interval
    may change).
    """
    problems = _option_problems(args)
    try:
        scene = load_scene(args.preset)
    except EmberError as error:
        if isinstance(error, EffectError):
            raise  # a failing effect file: its own traceback, alone
        raise_all(problems + error.problems)
    name, out, sheet, header, found = _destination(args, scene.name)
    problems += found
    saved = header["settings"] if header else {}
    extra = header.get("extra", {}) if header else {}
    integrator = getattr(args, "integrator", None) or saved.get("integrator")
    overrides = None
    try:
        overrides = collect_overrides(args.config, args.set)
    except EmberError as error:
        problems += error.problems
    scene, found = prepared_scene(scene, overrides, requested_fps(args), getattr(args, "substeps", "auto"),
                                  integrator)
    problems += found

    width = height = None
    size = args.size or (f"{saved['width']}x{saved['height']}" if saved else DEFAULT_SIZE)
    try:
        width, height = parse_size(size)
    except EmberError as error:
        problems.append(str(error))
    seed = args.seed if args.seed is not None else saved.get("seed")
    frames = args.frames or extra.get("frames") or max(1, round(scene.duration * scene.fps))
    checkpoint_every = args.checkpoint_every or extra.get("checkpoint_every")
    transparent = bool(getattr(args, "transparent", False))
    if header:
        if transparent and not extra.get("transparent", False):
            problems.append("the frames before the checkpoint have a background; resume without --transparent")
        transparent = bool(extra.get("transparent", False))
    atlas, found = atlas_job.plan(args, name, out, frames, width, height, scene.fps, scene.name, header)
    problems += found
    transparent = transparent or name == "atlas"  # an atlas is of transparent frames
    problems += _format_problems(args, name, frames, width, height, scene.fps, transparent)
    exr_layers, found = exr.parse_layers(getattr(args, "exr_layers", None))
    problems += found
    if header and name == "exr":
        saved_layers = tuple(extra.get("linear_layers") or ())
        if getattr(args, "exr_layers", None) is not None and exr_layers != saved_layers:
            problems.append(f"the frames before the checkpoint have the layers {','.join(saved_layers) or 'RGBA only'};"
                            " resume without --exr-layers, or with the same")
        exr_layers = saved_layers
    cache, images, found = _cache_choice(args, name, out, header, scene.name)
    problems += found
    if header and width is not None:
        expected = {"scene": scene_digest(scene), "width": width, "height": height,
                    "seed": seed if seed is not None else scene.seed}
        if integrator:
            expected["integrator"] = integrator
        problems += _resume_problems(header, expected, frames, out, ".exr" if name == "exr" else ".png",
                                     images and outputs.FORMATS[name].suffix is None)
    if width is not None and args.arch == "cpu":
        try:
            check_scene_memory(scene, width, height, "cpu", integrator)
        except EmberError as error:
            problems.append(str(error))
    raise_all(problems)
    return RenderJob(scene=scene, frames=frames, width=width, height=height, seed=seed, out=out,
                     arch=args.arch, threads=args.threads, progress=not args.quiet, quiet=args.quiet,
                     checkpoint_every=checkpoint_every, overwrite=args.overwrite,
                     resume_from=outputs.checkpoint_path(name, out) if args.resume else None, integrator=integrator,
                     precision=getattr(args, "precision", "f32"),
                     format=name, sheet=sheet, transparent=transparent, profile=getattr(args, "profile", None),
                     exr_layers=exr_layers,
                     exr_compression=getattr(args, "exr_compression", None) or exr.DEFAULT_COMPRESSION,
                     cache=cache, images=images, atlas=atlas)


def prepare_or_problems(args) -> tuple[RenderJob | None, list[str]]:
    """:func:`prepare`, with the problems returned rather than raised (a failing effect file still
    raises), for commands that check many command lines before any work (wedges, split renders)."""
    try:
        return prepare(args), []
    except EffectError:
        raise
    except EmberError as error:
        return None, error.problems


def _preload_sheet(sheet, out: Path, before: int) -> None:
    """Fill a resumed sequence's contact sheet with its chosen frames already on disk."""
    for index in sheet.wanted:
        if index < before:
            with Image.open(frame_path(out, index)) as image:
                sheet.preload(index, np.asarray(image))


def _recorders(job: RenderJob, world, sequence: bool) -> tuple[list, dict]:
    """The cache to record into (none without ``--cache``), and what a checkpoint keeps of it."""
    if job.cache is None:
        return [], {}
    if job.resume_from is None and sequence and job.overwrite:
        job.cache.unlink(missing_ok=True)  # deleted with the frames it went with
    recorder = usd_cache.UsdCache(job.cache, resume_at=world.frame if job.resume_from is not None else None)
    return [recorder], {"cache": "usd", "cache_format": job.cache.suffix[1:], "no_frames": not job.images}


def execute(job: RenderJob) -> int:
    """Build, resume or clear, render and report; the exit code (130 or 143 when a signal stopped it)."""
    with GracefulStop() as stop:
        summary = render(job, stop, announce=not job.quiet)
    if not job.quiet:
        for line in summary.lines():
            print(line)
    elif summary.stopped:
        print(next(line for line in summary.lines() if line.startswith("stopped")), file=sys.stderr)
    if summary.profile is not None:
        lines = profile_lines(summary.profile, summary.handling_ms)
        if job.profile == "kernels":
            lines += kernel_lines()
        print("\n".join(lines), file=sys.stderr)
    return stop.exit_code if summary.stopped else 0


def render(job: RenderJob, stop=None, recorders=(), announce: bool = True):
    """Start Taichi, build, resume or clear, and render ``job``; its :class:`engine.app.frame_loop.RenderSummary`.

    Args:
        stop: asked after every frame whether to stop (:class:`GracefulStop`), or ``None``.
        recorders: more recorders for :func:`render_sequence` beside the job's cache.
        announce: print the line that says what is rendered where.
    """
    backend = runtime.init(job.arch, threads=job.threads, kernel_profiler=job.profile == "kernels",
                           precision=job.precision)
    options = {"integrator": job.integrator} if job.integrator else {}
    if job.cache is not None:
        options["attributes"] = usd_cache.NEEDED_ATTRIBUTES
    world, _built = resident.world_for(job.scene, job.width, job.height, seed=job.seed,
                                       depth_layer="Z" in job.exr_layers, **options)
    out = job.out
    sequence = outputs.FORMATS[job.format].suffix is None
    what = f"into {out}/" if sequence else f"into {out}"
    say = print if announce else (lambda *_: None)
    if job.resume_from is not None:
        checkpoint.restore(world, job.resume_from)
        if sequence:
            remove_frames(out, first=world.frame)  # re-rendered, identically, from the checkpoint
        say(f"resuming {job.scene.name} at frame {world.frame} of {job.frames} at {job.width}x{job.height} "
            f"on {backend} in {out}{'/' if sequence else ''}")
    else:
        if sequence and job.overwrite and out.is_dir():
            remove_frames(out)
            (out / checkpoint.CHECKPOINT_NAME).unlink(missing_ok=True)
            (out / outputs.SHEET_NAME).unlink(missing_ok=True)
        elif sequence and out.is_dir():
            remove_partial_files(out)
        elif job.atlas is not None and job.overwrite:
            atlas_job.remove_progress(out)
        kind = "" if sequence else f" as {job.format}"
        preroll = f", after a {job.scene.preroll:g} s pre-roll" if world.preroll_frames else ""
        say(f"rendering {job.scene.name}: {job.frames} frames at {job.width}x{job.height} on {backend} "
            f"{what}{kind}{preroll}")
    cache_recorders, recorded = _recorders(job, world, sequence)
    main = None
    if job.atlas is not None:
        main = atlas_job.open_sink(job.atlas, out, world.frame, job.checkpoint_every)
    elif job.images:
        main = outputs.open_output(job.format, out, job.scene.fps, job.width, job.height, job.frames - world.frame,
                                   job.exr_compression)
    sheet = None
    if job.sheet is not None:
        sheet = outputs.ContactSheet(job.sheet, job.frames, job.scene.fps)
        if world.frame:
            _preload_sheet(sheet, out, world.frame)
    try:
        return render_sequence(world, job.frames - world.frame, out if sequence else None,
                               progress=job.progress, checkpoint_every=job.checkpoint_every, stop=stop,
                               output=outputs.Outputs(main, sheet), transparent=job.transparent,
                               profile=job.profile, recorders=[*cache_recorders, *recorders], images=job.images,
                               checkpoint_extra=recorded,
                               checkpoint_path=outputs.checkpoint_path(job.format, out),
                               linear_layers=job.exr_layers if job.format == "exr" else None)
    except OSError as error:
        raise EmberError(f"cannot write frames to {out}: {error.strerror or error}") from None
