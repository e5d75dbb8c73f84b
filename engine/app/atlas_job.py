"""``ember render --format atlas`` after parsing: the atlas a command line asks for, its files, its resume.

:func:`plan` turns the ``--atlas-*`` options into an
:class:`~engine.render.atlas_layout.AtlasLayout` (or the problems with
them, one line each, for :func:`engine.app.render_job.prepare` to raise with
the others); :func:`destination_problems` applies the output policy to the
files a bake keeps beside the atlas (its checkpoint and the cells gathered
so far); :func:`open_sink` makes the output, filled with the cells a resumed
bake already has.
"""

from __future__ import annotations

from pathlib import Path

from engine.build.preflight import check_memory
from engine.errors import EmberError
from engine.outputs.atlas import (
    FlipbookAtlas,
    cells_path,
    checkpoint_path,
    chosen_frames,
    load_cells,
    plan_layout,
    read_cells_layout,
)
from engine.render.atlas_layout import DEFAULT_PADDING, AtlasLayout

#: The atlas options by their ``args`` name.
OPTIONS = {"atlas_frames": "--atlas-frames", "atlas_grid": "--atlas-grid", "atlas_cell": "--atlas-cell",
           "atlas_alpha": "--atlas-alpha", "atlas_padding": "--atlas-padding"}


def given(args) -> dict:
    """The atlas options on the command line, by ``args`` name."""
    return {name: getattr(args, name) for name in OPTIONS if getattr(args, name, None) is not None}


def parse_pair(option: str, text: str, example: str) -> tuple[int, int]:
    """``"4x3"`` -> (4, 3), both at least 1; one-line :class:`EmberError` naming ``option`` otherwise."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() for p in parts) or min(int(p) for p in parts) < 1:
        raise EmberError(f"{option} must look like {example}, both at least 1; got {text!r}")
    return int(parts[0]), int(parts[1])


def destination_problems(out: Path, overwrite: bool, resume: bool) -> list[str]:
    """The policy for what an unfinished bake left beside ``out``: refused unless resumed or overwritten."""
    saved, cells = checkpoint_path(out), cells_path(out)
    if resume:
        if not saved.is_file():
            return [f"nothing to resume for {out}: there is no {saved.name} beside it (bake with "
                    "--checkpoint-every K to keep one)"]
        if not cells.is_file():
            return [f"cannot resume {out}: {cells.name}, the cells baked before the checkpoint, is missing; "
                    "render again with --overwrite"]
        return []
    left = [p.name for p in (saved, cells) if p.exists()]
    if left and not overwrite:
        return [f"{' and '.join(left)} beside {out} hold an unfinished bake; pass --resume to finish it, "
                "--overwrite to start again, or choose another --out"]
    return []


def plan(args, name: str, out: Path, frames: int, width: int | None, height: int | None, fps: float,
         scene: str, header: dict | None) -> tuple[AtlasLayout | None, list[str]]:
    """The layout a command line asks for and its problems; ``None`` for any format but atlas.

    ``header`` is the checkpoint's when resuming: the layout is then the
    one saved with the cells, the options given must agree with it, and
    every cell before the checkpoint must be there.
    """
    options = given(args)
    if name != "atlas":
        if not options:
            return None, []
        verb = "is an option" if len(options) == 1 else "are options"
        return None, [f"{', '.join(OPTIONS[o] for o in options)} {verb} of --format atlas, and the format is {name}"]
    problems = []
    if getattr(args, "contact_sheet", False):
        problems.append("--contact-sheet is for animations and sequences; an atlas is a sheet of its frames "
                        "already, so leave it out")
    grid = _pair(options, "atlas_grid", "COLUMNSxROWS, e.g. 4x4", problems)
    cell = _pair(options, "atlas_cell", "WIDTHxHEIGHT in pixels, e.g. 256x256", problems)
    if header is not None:
        return _resumed(out, options, grid, cell, frames, header, problems)
    if width is None or problems:
        return None, problems
    layout, found = plan_layout(frames, width, height, fps, every=options.get("atlas_frames", 1), grid=grid,
                                cell=cell, padding=options.get("atlas_padding", DEFAULT_PADDING),
                                alpha=options.get("atlas_alpha", "straight"), scene=scene)
    if layout is not None:
        try:  # the cells, and the atlas composed of them for the PNG encoder: 4 bytes a pixel each
            check_memory(2 * 4 * layout.width * layout.height, None,
                         f"holding a {layout.width}x{layout.height} atlas")
        except EmberError as error:
            found.append(str(error))
    return layout, problems + found


def _pair(options: dict, name: str, example: str, problems: list[str]) -> tuple[int, int] | None:
    """Option ``name`` parsed as a pair when given and well formed, else None (a problem added if malformed)."""
    if name not in options:
        return None
    try:
        return parse_pair(OPTIONS[name], options[name], example)
    except EmberError as error:
        problems.append(str(error))
        return None


def _resumed(out: Path, options: dict, grid, cell, frames: int, header: dict, problems: list[str]):
    """The layout of the bake being resumed, and the problems with resuming it."""
    try:
        layout = read_cells_layout(cells_path(out))
        before = load_cells(cells_path(out), header["frame"])
    except EmberError as error:
        return None, problems + [str(error)]
    saved = {"atlas_frames": layout.every, "atlas_grid": (layout.columns, layout.rows),
             "atlas_cell": (layout.cell_width, layout.cell_height), "atlas_padding": layout.padding,
             "atlas_alpha": layout.alpha}
    asked = {**options, "atlas_grid": grid, "atlas_cell": cell}
    for option, value in asked.items():
        if option in options and value is not None and value != saved[option]:
            shown = "x".join(map(str, saved[option])) if isinstance(saved[option], tuple) else saved[option]
            problems.append(f"the bake being resumed has {OPTIONS[option]} {shown}; resume without "
                            f"{OPTIONS[option]} or render again with --overwrite")
    if chosen_frames(frames, layout.every) != layout.source_frames:
        problems.append(f"the bake being resumed keeps {layout.frames} frames up to frame {layout.source_frames[-1]}, "
                        f"which --frames {frames} changes; resume without --frames")
    missing = [f for f in layout.source_frames if f < header["frame"] and f not in before]
    if missing:
        problems.append(f"cannot resume: {cells_path(out).name} lacks the cell of frame {missing[0]} "
                        f"({len(missing)} before the checkpoint); render again with --overwrite")
    return layout, problems


def remove_progress(out: Path) -> None:
    """Delete the checkpoint and cells an earlier bake to ``out`` kept (``--overwrite``)."""
    checkpoint_path(out).unlink(missing_ok=True)
    cells_path(out).unlink(missing_ok=True)


def open_sink(layout: AtlasLayout, out: Path, first: int, checkpoint_every: int | None) -> FlipbookAtlas:
    """The atlas output of a bake starting at frame ``first``, holding the saved cells before it."""
    cells = load_cells(cells_path(out), first) if first else {}
    return FlipbookAtlas(out, layout, cells_path(out) if checkpoint_every else None, cells)
