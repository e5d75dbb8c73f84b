"""Checkpoints: the whole simulation state of a :class:`World` in one file, and back.

The state of a world is what :meth:`World.state` returns, the fields each
simulation stage declares as carrying from one frame to the next (the pool:
every attribute, the slot states, the free stack and its top, the counters;
and the seed), plus the clock: ``time`` [s], ``frame`` and ``peak_alive``.
Nothing is found by walking the world's attributes, so a new stage's scratch
never slips into a checkpoint, and render stages, which keep nothing between
frames, are never saved.

Nothing else carries over from frame to frame. Random draws are a hash of
(seed, serial, stream), so the only generator state is the pool's SERIAL
counter; rate emission and trails count floor(rate · t) from the time and the
ages, so emitter clocks are the time itself. Restoring a checkpoint into a
world built from the same scene, size and seed therefore continues it bit for
bit.

A checkpoint is a NumPy ``.npz`` file: one array per state field, under its
state name (``pool.position``, ``pool.trail_emitted[0]``), plus a JSON header
with the format version, the clock, the settings the world was built with and
the layout of every field. It is written to a temporary name, flushed to disk
and renamed, so a checkpoint on disk is always whole. A checkpoint of another
format version, or whose fields are not exactly the world's state, is refused
in one line. :func:`to_bytes` and :func:`restore_bytes` give the same
``.npz`` as bytes in memory, for a checkpoint sent to another process or
machine (``ember render --workers``) rather than kept on disk.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import taichi as ti

from engine.errors import EmberError, raise_all
from engine.scene.params import scene_digest
from engine.sim import precision

#: The file name ``ember render --checkpoint-every`` writes into the output folder.
CHECKPOINT_NAME = "checkpoint.npz"

#: Bumped whenever what a checkpoint holds or how it is laid out changes.
#: 2: only the declared state (:meth:`World.state`), no per-frame scratch.
FORMAT_VERSION = 2

#: Settings a world is built with that a checkpoint must match.
SETTINGS = ("scene", "width", "height", "seed", "integrator", "precision")

#: Names of missing or extra fields listed in a refusal before "and N more".
LISTED_NAMES = 3

_HEADER = "__header__"
_FIELD_PREFIX = "field:"


def world_settings(world) -> dict:
    """What ``world`` was built from: its scene's digest, image size, seed, integrator and float
    precision (``"f32"`` or ``"f64"``: a state of one cannot continue in the other)."""
    return {
        "scene": scene_digest(world.scene),
        "width": int(world.width),
        "height": int(world.height),
        "seed": int(world.seed[None]),
        "integrator": world.integrator.name,
        "precision": precision.current(),
    }


def _write(world, handle, extra: dict | None) -> None:
    """Write ``world``'s state as an ``.npz`` into the open binary ``handle``."""
    arrays = {}
    layout = {}
    for name, field in world.state().items():
        array = field.to_numpy()
        arrays[_FIELD_PREFIX + name] = array
        layout[name] = [array.dtype.str, list(array.shape)]
    header = {
        "format": FORMAT_VERSION,
        "time": float(world.time).hex(),
        "frame": int(world.frame),
        "peak_alive": int(world.peak_alive),
        "settings": world_settings(world),
        "layout": layout,
        "extra": extra or {},
    }
    arrays[_HEADER] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(handle, **arrays)


def save(world, path: str | Path, extra: dict | None = None) -> Path:
    """Write ``world``'s state to ``path`` atomically; ``extra`` is kept in the header.

    Returns the path written.
    """
    path = Path(path)
    write_durably(path, lambda handle: _write(world, handle, extra))
    return path


def write_durably(path: Path, write) -> None:
    """Write a file whole or not at all: ``write(handle)`` fills ``path.tmp``, which is flushed to the
    disk and renamed to ``path``; on any failure the temporary file is removed."""
    temporary = path.with_name(path.name + ".tmp")
    try:
        with open(temporary, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def to_bytes(world, extra: dict | None = None) -> bytes:
    """``world``'s state as the bytes of the ``.npz`` file :func:`save` would write."""
    buffer = io.BytesIO()
    _write(world, buffer, extra)
    return buffer.getvalue()


def read_header(path: str | Path) -> dict:
    """The header of the checkpoint at ``path`` (clock, settings, layout), without its arrays."""
    path = Path(path)
    if not path.is_file():
        raise EmberError(f"no checkpoint at {path}")
    return _header(path, path)


def _header(source, label) -> dict:
    """The checked header of the checkpoint in ``source`` (a path or a file object), named ``label`` in errors."""
    try:
        with np.load(source, allow_pickle=False) as data:
            header = json.loads(bytes(data[_HEADER]).decode())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as error:
        raise EmberError(f"checkpoint {label} cannot be read: {str(error).splitlines()[0] or type(error).__name__}") \
            from None
    if header.get("format") != FORMAT_VERSION:
        raise EmberError(f"{label}: format version {header.get('format', 'unknown')}, this engine reads version "
                         f"{FORMAT_VERSION}; render again without --resume")
    return header


def mismatches(saved: dict, expected: dict) -> list[str]:
    """One line for each of ``expected``'s settings that ``saved`` differs in."""
    problems = []
    for key in SETTINGS:
        if key in expected and key in saved and saved[key] != expected[key]:
            if key == "scene":
                problems.append("the checkpoint was made from other scene parameters (preset, --set or --config "
                                "differ)")
            else:
                problems.append(f"the checkpoint was made with {key} {saved[key]}, not {expected[key]}")
    return problems


def restore(world, path: str | Path) -> dict:
    """Load the checkpoint at ``path`` into ``world``, built from the same scene, size and seed.

    Every problem (other settings, another field layout) is reported before
    anything is written. Returns the header.
    """
    path = Path(path)
    header = read_header(path)
    return _restore(world, header, lambda: open(path, "rb"), path)


def restore_bytes(world, data: bytes, label: str = "in memory") -> dict:
    """Load a checkpoint made by :func:`to_bytes` into ``world``, as :func:`restore` does; the header."""
    header = _header(io.BytesIO(data), label)
    return _restore(world, header, lambda: io.BytesIO(data), label)


def _restore(world, header: dict, reopen, path) -> dict:
    raise_all(mismatches(header["settings"], world_settings(world)))
    fields = world.state()
    layout = header["layout"]
    problems = _name_problems(path, set(layout), set(fields))
    for name, field in fields.items():
        if name in layout:
            shape, dtype = tuple(field.shape) + _element_shape(field), _numpy_dtype(field)
            if tuple(layout[name][1]) != shape or np.dtype(layout[name][0]) != dtype:
                problems.append(f"checkpoint field {name!r} is {layout[name][0]} {tuple(layout[name][1])}, "
                                f"this build has {dtype.str} {shape}")
    raise_all(problems)
    with reopen() as handle, np.load(handle, allow_pickle=False) as data:
        arrays = {name: data[_FIELD_PREFIX + name] for name in fields}
    for name, field in fields.items():  # the arrays themselves, not only the header, must fit
        shape, dtype = tuple(field.shape) + _element_shape(field), _numpy_dtype(field)
        if arrays[name].shape != shape or arrays[name].dtype != dtype:
            problems.append(f"checkpoint field {name!r} is {arrays[name].dtype.str} {arrays[name].shape}, "
                            f"this build has {dtype.str} {shape}")
    raise_all(problems)
    for name, field in fields.items():
        field.from_numpy(arrays[name])
    world.time = float.fromhex(header["time"])
    world.frame = int(header["frame"])
    world.peak_alive = int(header["peak_alive"])
    return header


def _name_problems(path: Path, saved: set, expected: set) -> list[str]:
    """One line if the checkpoint's field names are not exactly the world's state names."""
    missing, extra = sorted(expected - saved), sorted(saved - expected)
    if not missing and not extra:
        return []
    parts = ([f"lacks {_listed(missing)}"] if missing else []) + ([f"holds {_listed(extra)}"] if extra else [])
    return [f"{path}: the checkpoint {' and '.join(parts)}, unlike this build's state; render again without "
            "--resume"]


def _listed(names: list[str]) -> str:
    shown = ", ".join(names[:LISTED_NAMES])
    return shown + (f" and {len(names) - LISTED_NAMES} more" if len(names) > LISTED_NAMES else "")


def _element_shape(field) -> tuple:
    if isinstance(field, ti.MatrixField):
        return (field.n,) if field.ndim == 1 else (field.n, field.m)
    return ()


def _numpy_dtype(field) -> np.dtype:
    return np.dtype(ti.lang.util.to_numpy_type(field.dtype))
