"""``ember render`` after parsing: check everything, then build, resume, render and report.

:func:`prepare` gathers every problem with a command line (the options, the
parameter overrides, the output folder, the checkpoint to resume from) and
raises them together, one line each, before Taichi starts or anything is
written. :func:`execute` builds the world, restores the checkpoint or clears
the folder as asked, renders, and returns the exit code.

The output folder policy: a folder that already holds frames (or a
checkpoint) is refused unless ``--overwrite`` (delete them first) or
``--resume`` (continue from the checkpoint, re-rendering the frames after it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from . import checkpoint
from .limits import resolve_substeps
from .errors import EffectError, EmberError, raise_all
from .render.output import existing_frames, frame_index, frame_path, remove_frames, remove_partial_files
from .spec import Scene

#: Highest frame rate ``--fps`` accepts [frames/s].
MAX_FPS = 1000.0
#: Image size when ``--size`` is not given (and there is no checkpoint to take it from).
DEFAULT_SIZE = "1280x720"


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
    progress: bool
    checkpoint_every: int | None
    overwrite: bool
    resume_from: Path | None  # the checkpoint to continue from
    integrator: str | None = None


def _option_problems(args) -> list[str]:
    from .runtime import ARCHES

    problems = []
    if args.frames is not None and args.frames <= 0:
        problems.append(f"frames must be at least 1, got {args.frames}")
    if args.fps is not None and not (0 < args.fps <= MAX_FPS):
        problems.append(f"fps must be in (0, {MAX_FPS:g}], got {args.fps:g}")
    if args.seed is not None and not (0 <= args.seed < 2**32):
        problems.append(f"seed must be in [0, 2^32), got {args.seed}")
    if args.arch not in ARCHES:
        problems.append(f"unknown arch {args.arch!r}; choose one of {', '.join(ARCHES)}")
    if args.threads is not None and args.threads < 1:
        problems.append(f"threads must be at least 1, got {args.threads}")
    if args.checkpoint_every is not None and args.checkpoint_every < 1:
        problems.append(f"checkpoint-every must be at least 1 frame, got {args.checkpoint_every}")
    if args.resume and args.overwrite:
        problems.append("--resume continues the frames in the output folder and --overwrite deletes them; "
                        "choose one")
    return problems


def _folder_problems(out: Path, overwrite: bool, resume: bool) -> list[str]:
    """The output folder policy, as problems (empty: go ahead)."""
    from .cli import check_output_dir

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
        return [f"output folder {out}/ already holds {held} from an earlier render; pass --overwrite to replace "
                "them, --resume to continue from its checkpoint, or choose another --out"]
    return []


def _resume_problems(header: dict, expected: dict, frames: int, out: Path) -> list[str]:
    problems = checkpoint.mismatches(header["settings"], expected)
    at = header["frame"]
    if at > frames:
        problems.append(f"the checkpoint is after frame {at - 1}, past the {frames} frames asked for")
    on_disk = {frame_index(p) for p in existing_frames(out)}
    missing = [i for i in range(at) if i not in on_disk]
    if missing:
        problems.append(f"cannot resume: {frame_path(out, missing[0]).name} is missing "
                        f"({len(missing)} of the {at} frames before the checkpoint); render again with --overwrite")
    return problems


def prepare(args) -> RenderJob:
    """Check an ``ember render`` command line; raise every problem found, one line each.

    With ``--resume``, the size, seed, integrator, frame count and
    checkpoint interval not given on the command line are the interrupted
    render's; those given must agree with it (the frame count and interval
    may change).
    """
    from .cli import parse_size
    from .discovery import load_scene
    from .params import apply_overrides, collect_overrides, scene_digest
    from .preflight import check_memory

    problems = _option_problems(args)
    try:
        scene = load_scene(args.preset)
    except EmberError as error:
        if isinstance(error, EffectError):
            raise  # a failing effect file: its own traceback, alone
        raise_all(problems + error.problems)
    try:
        scene = apply_overrides(scene, collect_overrides(args.config, args.set))
    except EmberError as error:
        problems += error.problems
    if args.fps is not None and 0 < args.fps <= MAX_FPS:
        try:
            scene = dataclasses.replace(scene, fps=args.fps)
        except EmberError as error:
            problems.append(str(error))
    out = Path(args.out) if args.out else Path("renders") / scene.name
    contradictory = args.resume and args.overwrite  # already reported; the folder cannot be judged
    folder = [] if contradictory else _folder_problems(out, args.overwrite, args.resume)
    problems += folder
    header = None
    if args.resume and not contradictory and not folder:
        try:
            header = checkpoint.read_header(out / checkpoint.CHECKPOINT_NAME)
        except EmberError as error:
            problems.append(str(error))
    saved = header["settings"] if header else {}
    extra = header.get("extra", {}) if header else {}

    width = height = None
    size = args.size or (f"{saved['width']}x{saved['height']}" if saved else DEFAULT_SIZE)
    try:
        width, height = parse_size(size)
    except EmberError as error:
        problems.append(str(error))
    seed = args.seed if args.seed is not None else saved.get("seed")
    frames = args.frames or extra.get("frames") or max(1, round(scene.duration * scene.fps))
    checkpoint_every = args.checkpoint_every or extra.get("checkpoint_every")
    integrator = getattr(args, "integrator", None) or saved.get("integrator")
    try:
        scene = resolve_substeps(scene, integrator or "symplectic-euler", getattr(args, "substeps", "auto"))
    except EmberError as error:
        problems.append(str(error))
    if header and width is not None:
        expected = {"scene": scene_digest(scene), "width": width, "height": height,
                    "seed": seed if seed is not None else scene.seed}
        if integrator:
            expected["integrator"] = integrator
        problems += _resume_problems(header, expected, frames, out)
    if width is not None and args.arch == "cpu":
        from .build import estimate_bytes

        try:
            check_memory(estimate_bytes(scene, width, height), "cpu", f"scene {scene.name!r} at {width}x{height}")
        except EmberError as error:
            problems.append(str(error))
    raise_all(problems)
    return RenderJob(scene=scene, frames=frames, width=width, height=height, seed=seed, out=out,
                     arch=args.arch, threads=args.threads, progress=not args.quiet,
                     checkpoint_every=checkpoint_every, overwrite=args.overwrite,
                     resume_from=out / checkpoint.CHECKPOINT_NAME if args.resume else None, integrator=integrator)


def execute(job: RenderJob) -> int:
    """Build, resume or clear, render and report; the exit code (130 or 143 when a signal stopped it)."""
    from . import runtime
    from .build import build
    from .interrupts import GracefulStop
    from .run import render_sequence

    backend = runtime.init(job.arch, threads=job.threads)
    options = {"integrator": job.integrator} if job.integrator else {}
    world = build(job.scene, job.width, job.height, seed=job.seed, **options)
    out = job.out
    if job.resume_from is not None:
        checkpoint.restore(world, job.resume_from)
        remove_frames(out, first=world.frame)  # re-rendered, identically, from the checkpoint
        print(f"resuming {job.scene.name} at frame {world.frame} of {job.frames} at {job.width}x{job.height} "
              f"on {backend} in {out}/")
    else:
        if job.overwrite and out.is_dir():
            remove_frames(out)
            (out / checkpoint.CHECKPOINT_NAME).unlink(missing_ok=True)
        elif out.is_dir():
            remove_partial_files(out)
        print(f"rendering {job.scene.name}: {job.frames} frames at {job.width}x{job.height} on {backend} "
              f"into {out}/")
    with GracefulStop() as stop:
        try:
            summary = render_sequence(world, job.frames - world.frame, out, progress=job.progress,
                                      checkpoint_every=job.checkpoint_every, stop=stop)
        except OSError as error:
            raise EmberError(f"cannot write frames to {out}: {error.strerror or error}") from None
    for line in summary.lines():
        print(line)
    return stop.exit_code if summary.stopped else 0
