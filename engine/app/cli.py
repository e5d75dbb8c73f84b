"""``ember``: argument parsing and error reporting only.

Every problem with the user's input is an :class:`EmberError`, printed as one
``error: ...`` line with exit code 2, checked before anything is written.
"""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points
from importlib.util import find_spec
from pathlib import Path

from engine.app import preview, render_job, runtime, split_render, wedge
from engine.app.discovery import describe, load_module, load_scene, preset_names, use_search_dirs
from engine.app.options import check_output_dir
from engine.app.profile import PROFILES
from engine.app.runtime import ARCHES
from engine.app.skeleton import write_skeleton
from engine.build.world import build
from engine.errors import EmberError
from engine.outputs import exr
from engine.outputs.atlas import DEFAULT_MAX_SIDE
from engine.render.atlas_layout import ALPHA_MODES, DEFAULT_PADDING
from engine.report import scene_study, write_report
from engine.report.write import PRECISIONS as PRECISION_ORDER
from engine.scene.params import apply_overrides, collect_overrides, listing
from engine.sim.integrate import DEFAULT_INTEGRATOR, INTEGRATORS
from engine.sim.pool import BOOKKEEPING_BYTES, CATALOG, HISTORY_POINT
from engine.sim.precision import PRECISIONS

#: Entry-point group of commands that other packages add (``ember bench``).
COMMANDS_GROUP = "ember.commands"


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in the engine's one-line form."""

    def error(self, message: str):
        raise EmberError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ember", description="Render particle-effect presets to image sequences.")
    parser.add_argument("--verbose", action="store_true",
                        help="also print Taichi's start-up and log lines (which backend it starts on)")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_list(commands)
    _add_new(commands)
    _add_show(commands)
    _add_report(commands)
    _add_render(commands)
    _add_wedge(commands)
    _add_preview(commands)
    for command in sorted(entry_points(group=COMMANDS_GROUP), key=lambda point: point.name):
        command.load()(commands)  # a plug-in adds its parser and sets its handler
    return parser


def _add_list(commands) -> None:
    parser = commands.add_parser("list", help="list the presets")
    parser.set_defaults(handler=_list)
    _add_effects_option(parser)


def _add_new(commands) -> None:
    parser = commands.add_parser("new", help="write a skeleton effect module NAME.py to start from")
    parser.set_defaults(handler=_new)
    parser.add_argument("name", help="the effect's name, a Python identifier")
    parser.add_argument("--dir", default=".", help="folder to write NAME.py into (default: the current folder)")


def _add_show(commands) -> None:
    parser = commands.add_parser("show", help="a preset's parameters, the stages it compiles and the attributes "
                                              "it allocates")
    parser.set_defaults(handler=_show)
    parser.add_argument("preset")
    _add_effects_option(parser)
    parser.add_argument("--arch", default="cpu")
    _add_override_options(parser)


def _add_report(commands) -> None:
    parser = commands.add_parser("report", help="integrators' error against run time, and their stability; "
                                 "the gravitation tree's force error against its time")
    parser.set_defaults(handler=_report)
    parser.add_argument("--out", default="renders/report", help="output folder (default renders/report)")
    parser.add_argument("--quick", action="store_true",
                        help="fewer repeats, shorter drift runs, gravitation up to 1e4 bodies (about two minutes)")
    parser.add_argument("--precision", choices=list(PRECISIONS),
                        help="sweep in this precision only (default: f64, then f32); with --preset, the "
                             "ladder's precision (default f32)")
    parser.add_argument("--preset", metavar="NAME",
                        help="instead: error against time per frame for this scene's networks and gravitation, "
                             "each integrator at a ladder of substeps, against a float64 reference")
    parser.add_argument("--frames", type=int, default=24, help="with --preset: frames to run (default 24)")
    parser.add_argument("--tolerance", default="1mm",
                        help="with --preset: the error the recommendation keeps within (default 1mm)")
    parser.add_argument("--threads", type=int, help="CPU threads (default: all cores)")


def _add_playback_options(parser, default_size: str) -> None:
    """The options ``render`` and ``preview`` share."""
    parser.add_argument("preset", help="a preset name (see `ember list`) or a path to an effect .py file")
    parser.add_argument("--size", help=f"WIDTHxHEIGHT in pixels (default {default_size})")
    parser.add_argument("--seed", type=int, help="random seed (default: the preset's)")
    parser.add_argument("--fps", type=float, help="frames per second (default: the preset's)")
    parser.add_argument("--arch", default="auto", help=f"{', '.join(ARCHES)} (default auto)")
    parser.add_argument("--threads", type=int, help="CPU threads (default: all cores)")
    parser.add_argument("--precision", choices=list(PRECISIONS), default="f32",
                        help="float type of the simulation: f32 (default) or f64")
    parser.add_argument("--substeps", default="auto",
                        help="substeps per frame, or auto (default): enough for the stiffest spring's stability bound")
    parser.add_argument("--integrator", choices=list(INTEGRATORS), metavar="NAME",
                        help=f"time integrator: {', '.join(INTEGRATORS)} (default: the preset's, "
                             f"{DEFAULT_INTEGRATOR})")
    parser.add_argument("--preroll", action=_SetParameter, parameter="preroll", metavar="SECONDS",
                        help="simulate this long before the first frame, unseen (the same as --set preroll=SECONDS)")
    _add_override_options(parser)
    _add_effects_option(parser)


class _SetParameter(argparse.Action):
    """An option that is a ``--set PARAMETER=VALUE`` under its own name (``--preroll 2``)."""

    def __init__(self, option_strings, dest, parameter: str, **kwargs):
        super().__init__(option_strings, "set", **kwargs)
        self.parameter = parameter

    def __call__(self, parser, namespace, value, option_string=None):
        namespace.set = [*(namespace.set or []), f"{self.parameter}={value}"]


def _add_render(commands) -> None:
    parser = commands.add_parser("render", help="render a preset to PNG frames")
    parser.set_defaults(handler=_render)
    _add_playback_options(parser, render_job.DEFAULT_SIZE)
    parser.add_argument("--frames", type=int, help="number of frames (default: the preset's duration)")
    parser.add_argument("--out", help="output folder of a PNG sequence (default renders/PRESET), or the file of an "
                                      "animation (default renders/PRESET.gif, .webp, .apng or .mp4)")
    parser.add_argument("--format", choices=["png", "exr", "gif", "webp", "apng", "mp4", "atlas"],
                        help="png (a folder of frames, the default), exr (a folder of scene-linear OpenEXR frames), "
                             "gif, webp, apng or mp4, without it taken from the suffix of --out; atlas: a flipbook "
                             "texture (renders/PRESET_atlas.png and .json)")
    parser.add_argument("--exr-layers", metavar="LAYERS",
                        help="with --format exr, extra layers beside RGBA, comma-separated: Z (view depth in metres) "
                             "and bloom (the glow as its own layer, left out of RGBA)")
    parser.add_argument("--exr-compression", choices=list(exr.COMPRESSIONS),
                        help=f"with --format exr (default {exr.DEFAULT_COMPRESSION}, lossless)")
    parser.add_argument("--contact-sheet", action="store_true",
                        help="also write a contact sheet of 12 evenly spaced frames "
                             "(OUT/contact_sheet.png, or NAME.sheet.png beside NAME.gif)")
    parser.add_argument("--transparent", action="store_true",
                        help="RGBA frames with the background left out, for compositing (png, webp, apng)")
    parser.add_argument("--quiet", action="store_true",
                        help="print nothing but errors (and, if a signal stops it, the line that says so)")
    parser.add_argument("--profile", nargs="?", const=PROFILES[0], choices=PROFILES,
                        help="at the end, print to stderr the median time of each stage of a frame and its share "
                             "(the first frame, which compiles, apart); --profile=kernels adds Taichi's kernel "
                             "profiler's table")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the frames (and checkpoint) an earlier render left in the output folder")
    parser.add_argument("--checkpoint-every", type=int, metavar="K",
                        help="save the simulation state every K frames (OUT/checkpoint.npz)")
    parser.add_argument("--resume", action="store_true",
                        help="continue from the checkpoint in the output folder, with the same options")
    _add_cache_options(parser)
    _add_atlas_options(parser)
    _add_worker_options(parser)
    parser.add_argument("--chunk", type=int, metavar="K",
                        help="with --workers: frames of each chunk (default: about four chunks a worker)")


def _add_worker_options(parser) -> None:
    """``--workers`` and ``--ray`` (engine.app.cluster), shared by ``render`` and ``wedge``."""
    parser.add_argument("--workers", type=int, metavar="N",
                        help="render on N worker processes of a local Ray (loopback only, no dashboard; needs "
                             "pip install 'ember[cluster]')")
    parser.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                        help="join the Ray cluster at ADDRESS (default $RAY_ADDRESS) instead; Ray's network is "
                             "trusted, so keep the cluster on a private network")


def _add_wedge(commands) -> None:
    parser = commands.add_parser("wedge", help="render every combination of --vary values, with a manifest and a "
                                               "sheet of them side by side")
    parser.set_defaults(handler=_wedge)
    _add_playback_options(parser, render_job.DEFAULT_SIZE)
    parser.add_argument("--vary", action="append", required=True, metavar="KEY=V1,V2,...",
                        help="a parameter and its values, as --set takes them (repeatable; A..B: whole numbers "
                             "A to B, e.g. seed=1..8; a vector in brackets: gravity=(0,-3,0),(0,-9.8,0))")
    parser.add_argument("--frames", type=int, help="frames of each variant (default: the preset's duration)")
    parser.add_argument("--out", help="output folder (default renders/PRESET_wedge): a folder or file per variant, "
                                      "wedge.json and wedge_sheet.png")
    parser.add_argument("--format", choices=list(wedge.FORMATS),
                        help="png (a folder of frames per variant, the default), or one gif, webp, apng or mp4 "
                             "file per variant")
    parser.add_argument("--transparent", action="store_true", help="RGBA frames without the background")
    parser.add_argument("--sheet-frames", metavar="F1,F2,...",
                        help="frames on the wedge sheet (-1: the last; default: at a third, two thirds and the end)")
    parser.add_argument("--quiet", action="store_true",
                        help="print nothing but errors (and, if a signal stops it, the line that says so)")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier wedge in the output folder")
    parser.add_argument("--resume", action="store_true",
                        help="keep the variants already rendered whose files match wedge.json; render the rest")
    _add_worker_options(parser)


def _add_cache_options(parser) -> None:
    parser.add_argument("--cache", choices=list(render_job.CACHES),
                        help="also write the simulation, every frame, for other tools: usd writes one USD stage "
                             "(OUT/PRESET.usdc, or shot.usdc beside shot.gif) of particles as points, networks "
                             "as meshes and curves, props and the camera (needs pip install 'ember[pipeline]')")
    parser.add_argument("--cache-format", choices=list(render_job.CACHE_FORMATS),
                        help="usdc (binary, the default) or usda (text) for --cache usd")
    parser.add_argument("--no-frames", action="store_true",
                        help="render no images: only simulate and write the --cache")


def _add_atlas_options(parser) -> None:
    """The options of ``--format atlas`` (engine.app.atlas_job); each is refused with any other format."""
    parser.add_argument("--atlas-frames", type=int, metavar="K",
                        help="keep every K-th frame in the atlas (default 1: all); it plays at fps / K")
    parser.add_argument("--atlas-grid", metavar="CxR",
                        help="columns x rows of cells (default: the smallest near-square grid that holds the frames)")
    parser.add_argument("--atlas-cell", metavar="WxH",
                        help="pixels of a frame in its cell (default: the render's size, shrunk so the atlas "
                             f"is at most {DEFAULT_MAX_SIDE} px on each side)")
    parser.add_argument("--atlas-alpha", choices=list(ALPHA_MODES),
                        help="straight (default; as PNGs store it and alpha-blended particle materials expect) "
                             "or premultiplied (in linear light; for premultiplied or additive blending)")
    parser.add_argument("--atlas-padding", type=int, metavar="P",
                        help=f"clear pixels on each side of every cell, so mipmaps do not bleed (default "
                             f"{DEFAULT_PADDING}: clean down to mip level 3, a cell / 8)")


def _add_preview(commands) -> None:
    parser = commands.add_parser("preview", help="play a preset in a window, in real time")
    parser.set_defaults(handler=_preview)
    _add_playback_options(parser, preview.DEFAULT_SIZE)
    parser.add_argument("--frames", type=int, help="frames before it starts over (default: the preset's duration)")


def _add_effects_option(parser) -> None:
    parser.add_argument("--effects", action="append", metavar="DIR", default=[],
                        help="also find effects in DIR (repeatable; searched before $EMBER_EFFECTS_PATH)")


def _new(args) -> int:
    path = write_skeleton(args.name, args.dir)
    print(f"wrote {path}; render it with `ember render {path}`, or by name with "
          f"`ember render {args.name} --effects {path.parent}`")
    return 0


def _add_override_options(parser) -> None:
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="override a parameter, e.g. gravity=0,-3,0 or emitters.launcher.rate=5 "
                             "(repeatable; see `ember show PRESET`)")
    parser.add_argument("--config", metavar="FILE.toml", help="override parameters from a TOML file")


def _list(args) -> int:
    names = preset_names()
    width = max(map(len, names), default=0)
    for name in names:
        print(f"{name:<{width}}  {describe(load_module(name))}")
    return 0


def _show(args) -> int:
    preset = load_scene(args.preset)
    scene = apply_overrides(preset, collect_overrides(args.config, args.set))
    runtime.init(args.arch)
    world = build(scene, 64, 36)
    print(f"{scene.name}: {scene.description}")
    print(f"capacity {scene.capacity} particles, {scene.fps:g} fps x {scene.substeps} substeps "
          f"(dt = {scene.dt * 1e3:.3f} ms)")
    print("\nstages compiled:")
    for stage in world.stages():
        print(f"  {stage}")
    print("\nattributes allocated (bytes per particle):")
    pool = world.pool
    for name, attribute in pool.attributes.items():
        print(f"  {name:<18} {attribute.bytes:3d}  {attribute.unit:<11} {attribute.purpose}")
    trail = CATALOG["trail_emitted"]
    for index in range(len(pool.trail_emitted)):
        print(f"  {'trail_emitted' + str(index):<18} {trail.bytes:3d}  {trail.unit:<11} children its trail has emitted")
    for name, attribute in pool.custom_attributes.items():
        print(f"  {name:<18} {attribute.bytes:3d}  {'':<11} {attribute.purpose}")
    if pool.has_history:
        point = HISTORY_POINT
        print(f"  {'history':<18} {point.bytes * pool.history_length:3d}  {point.unit:<11} "
              f"positions at the starts of the last {pool.history_length} frames (ribbons)")
    print(f"  {'state, free list':<18} {BOOKKEEPING_BYTES:3d}")
    print(f"  total {pool.bytes_per_particle} bytes per particle, "
          f"{pool.bytes_per_particle * scene.capacity / 2**20:.1f} MiB for the pool")
    print("\nparameters (override with --set KEY=VALUE or --config FILE.toml):")
    for line in listing(scene, preset):
        print(f"  {line}")
    return 0


def _report(args) -> int:
    if find_spec("matplotlib") is None:
        raise EmberError("ember report draws its plots with matplotlib: pip install 'ember[report]'")
    out = Path(args.out)
    check_output_dir(out)
    precisions = (args.precision,) if args.precision else PRECISION_ORDER

    def start(precision: str) -> None:
        runtime.init("cpu", threads=args.threads, precision=precision)

    if args.preset:
        tolerance = scene_study.parse_tolerance(args.tolerance)
        scene = load_scene(args.preset)
        ladder = args.precision or "f32"
        runs, reference = scene_study.study(scene, args.frames, start, log=lambda line: print(line, file=sys.stderr),
                                            ladder_precision=ladder)
        print(scene_study.write(scene, runs, reference, args.frames, tolerance, out, ladder, source=args.preset))
        return 0

    write_report(out, quick=args.quick, log=lambda line: print(line, file=sys.stderr), start=start,
                 precisions=precisions)
    print(f"wrote {out / 'runs.csv'}, {out / 'summary.md'} and the work-precision plots")
    return 0


def _render(args) -> int:
    if split_render.requested(args):
        return split_render.execute(split_render.prepare(args))
    return render_job.execute(render_job.prepare(args))


def _wedge(args) -> int:
    return wedge.execute(wedge.prepare(args))


def _preview(args) -> int:
    return preview.run(preview.prepare(args))


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ember`` console script; returns the exit code."""
    try:
        args = _parser().parse_args(argv)
        runtime.set_verbose(args.verbose)
        if getattr(args, "effects", None):
            use_search_dirs(args.effects)
        return args.handler(args)
    except EmberError as error:
        if getattr(error, "details", ""):
            print(error.details, file=sys.stderr)
        for line in error.problems:
            print(f"error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
