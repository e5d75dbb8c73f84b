"""Scene parameters by dotted name: list them, override them, fingerprint a scene.

Every value in a scene has a name:

=========================  ===================================================
``capacity``, ``fps``, ...  the scene's own fields (``substeps``, ``duration``,
                            ``gravity``, ``exposure``, ``seed``, ``background``)
``air.density``             fields of its parts (``air.wind``, ``camera.fov``,
                            ``light.direction``, ``bounds.low``, ``floor.tile``)
``kinds.NAME.FIELD``        ``kinds.spark.mass``, ``kinds.spark.drag.area``,
                            ``kinds.spark.look.intensity``
``emitters.NAME.FIELD``     ``emitters.launcher.rate``; an emitter without a
                            name by its index, ``emitters.0.rate``
``colliders.NAME.FIELD``    ``colliders.ground.elasticity`` (or by index), and
                            likewise ``networks``, ``forces``, ``props``
``...on_death.0.count``     a spawn rule, trail or burst by its index
=========================  ===================================================

A distribution is one parameter (``kinds.spark.lifespan = Uniform(1.4, 2.4)``)
and its own fields are parameters too (``kinds.spark.lifespan.high``).

Values are written as on the command line: ``3``, ``0.5``, ``1e-4``, ``inf``,
``true``, ``none``, vectors as ``0,-3,0``, and specs as calls of the public
classes of :mod:`engine` (``Uniform(1, 2)``, ``InCone((0, 1, 0), 10)``). The
text is read with :mod:`ast`, never evaluated (:mod:`engine.scene.values`). Names of kinds, emitters and
the scene cannot be overridden: they are how the rest of the scene refers to
them.

Overrides are applied as one rebuild of the scene, so every spec they touch
validates again (:meth:`__post_init__`), with all changes in place together.
"""

from __future__ import annotations

import dataclasses
import hashlib
import numbers
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

from engine import checks
from engine.errors import EmberError, EmberErrors, UnknownParameter
from engine.scene.spec import Scene
from engine.scene.values import format_value, is_spec, parse_value, short_text
from engine.sim.distributions import DISTRIBUTIONS, Constant
from engine.sim.forces import Gravity

#: Fields that address things rather than describe them; never overridden.
NAME_FIELDS = ("name", "description")

#: Units of parameters, by ``Class.field`` or, failing that, by field name.
UNITS: dict[str, str] = {
    "capacity": "particles", "fps": "frames/s", "substeps": "per frame", "duration": "s", "preroll": "s",
    "gravity": "m/s²", "acceleration": "m/s²", "exposure": "× light", "seed": "",
    "background": "linear RGB", "background_top": "linear RGB",
    "density": "kg/m³", "wind": "m/s", "gust": "× wind", "gust_period": "s", "gust_length": "m",
    "lifespan": "s", "mass": "kg", "color": "linear RGB", "size": "m", "rotation": "rad", "spin": "rad/s",
    "coefficient": "c_d", "area": "m²", "intensity": "× colour", "fade": "exponent",
    "flash": "of life", "shrink": "of radius",
    "velocity": "m/s", "rate": "1/s", "Emitter.start": "s", "Emitter.stop": "s", "Burst.time": "s",
    "count": "particles", "inherit": "× parent velocity",
    "position": "m", "positions": "m", "normal": "unit", "start": "m", "end": "m", "center": "m",
    "radius": "m", "vertices": "m", "half_angle": "deg", "axis": "unit",
    "point": "m", "elasticity": "0..1", "friction": "μ, 0..1", "margin": "m", "low": "m", "high": "m",
    "look_at": "m", "up": "unit", "fov": "deg",
    "direction": "unit", "Light.intensity": "×", "ambient": "0..1", "height": "m", "tile": "m", "extent": "m",
    "stiffness": "N/m", "damping": "N·s/m", "rest_lengths": "m", "masses": "kg", "velocities": "m/s",
    "drag_coefficient": "c_d", "amplitude": "m", "frequency": "Hz", "phase": "rad", "times": "s",
    "offsets": "m", "release": "s", "strength": "m³/s²", "softening": "m",
    "Stripes.count": "bands", "squares": "per uv unit",
    "soft": "m", "Bloom.threshold": "linear light", "Bloom.strength": "× light above", "Bloom.radius": "× height",
    "Orbit.radius": "m", "Orbit.height": "m", "Orbit.period": "s", "Orbit.phase": "deg",
    "Flipbook.fps": "frames/s", "Flipbook.padding": "px", "thickness": "m",
    "Vortex.strength": "m/s as air, m/s² as force", "CurlNoise.strength": "m/s as air, m/s² as force",
    "CurlNoise.scale": "m", "CurlNoise.speed": "m/s", "Vortex.inflow": "m/s as air, m/s² as force",
    "Vortex.updraft": "m/s as air, m/s² as force", "Vortex.flare": "m per m of height",
    "Vortex.inflow_depth": "m", "Gravitation.constant": "m³/(kg·s²)", "Gravitation.opening_angle": "size / distance",
    "OrbitingDisk.gm": "m³/s²",
    "OrbitingDisk.inner": "m",
    "MeshProp.scale": "× file units", "yaw": "deg", "resolution": "cells", "Heightfield.heights": "m",
    "base": "m",
}


@dataclass(frozen=True)
class Parameter:
    """One named value of a scene, as ``ember show`` lists it."""

    name: str
    value: Any
    unit: str


@dataclass(frozen=True)
class Override:
    """``key = value`` from ``origin`` (``"--set"``, a config file's name, or ``"override"``).

    ``value`` is text to parse, or a Python value used as it is.
    """

    key: str
    value: Any
    origin: str = "override"

    @property
    def label(self) -> str:
        shown = self.value if isinstance(self.value, str) else format_value(self.value)
        if len(shown) > 60:
            shown = shown[:57] + "..."
        if not shown.isprintable():
            shown = repr(shown)
        return f"{self.origin} {self.key}={shown}"


# --- walking a scene ----------------------------------------------------------


def _is_collection(value) -> bool:
    return isinstance(value, tuple) and len(value) > 0 and all(is_spec(v) for v in value)


def _fields(spec) -> list[str]:
    return [f.name for f in dataclasses.fields(spec) if f.init and f.name not in NAME_FIELDS]


def _element_keys(collection) -> list[str]:
    """How each element is addressed: its name when that is unique and usable, else its index."""
    names = [getattr(v, "name", "") for v in collection]
    keys = []
    for index, name in enumerate(names):
        usable = isinstance(name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name or "")
        keys.append(name if usable and names.count(name) == 1 else str(index))
    return keys


def _find_element(collection, key: str) -> int | None:
    keys = _element_keys(collection)
    if key in keys:
        return keys.index(key)
    if key.isdigit() and int(key) < len(collection):
        return int(key)
    return None


def _unit(owner, field_name: str) -> str:
    return UNITS.get(f"{type(owner).__name__}.{field_name}", UNITS.get(field_name, ""))


def _walk(value, name: str, unit: str) -> Iterator[tuple[str, Any, str, bool]]:
    """Yield ``(name, value, unit, shown)`` for ``value`` and everything below it.

    ``shown`` marks what ``ember show`` lists: plain values and whole
    distributions; the rest (specs, collections, a distribution's fields) can
    be addressed but are not listed on their own.
    """
    if isinstance(value, Constant) and not value.shared:
        yield name, value.value, unit, True
        yield from _walk_spec_fields(value, name, unit, shown=False)
    elif isinstance(value, DISTRIBUTIONS):
        yield name, value, unit, True
        yield from _walk_spec_fields(value, name, unit, shown=False)
    elif isinstance(value, Gravity):
        yield name, value.acceleration, unit or UNITS["gravity"], True
        yield from _walk_spec_fields(value, name, unit, shown=False)
    elif is_spec(value) and not _fields(value):
        yield name, value, unit, True  # Hidden(), OnSphere(): the choice is the value
    elif is_spec(value):
        if name:
            yield name, value, unit, False
        yield from _walk_spec_fields(value, name, None, shown=True)
    elif _is_collection(value):
        yield name, value, unit, False
        for key, element in zip(_element_keys(value), value):
            yield from _walk(element, f"{name}.{key}", unit)
    elif isinstance(value, dict) and value:
        yield name, value, unit, False
        for key in value:
            yield from _walk(value[key], f"{name}.{key}", unit)
    else:
        yield name, value, unit, True


def _walk_spec_fields(spec, name: str, unit: str | None, shown: bool):
    for field_name in _fields(spec):
        child = getattr(spec, field_name)
        child_name = f"{name}.{field_name}" if name else field_name
        child_unit = unit if unit is not None else _unit(spec, field_name)
        for entry in _walk(child, child_name, child_unit):
            yield entry if shown else (entry[0], entry[1], entry[2], False)


def parameters(scene: Scene) -> list[Parameter]:
    """Every parameter ``ember show`` lists: the scene's own values, then its
    parts (air, camera, ...), then its collections (kinds, emitters, ...).

    Empty collections are left out of the list (they can still be set).
    """
    def rank(parameter: Parameter) -> int:
        head = getattr(scene, parameter.name.split(".")[0])
        if "." not in parameter.name:
            return 0
        return 2 if isinstance(head, tuple) else 1

    listed = [Parameter(n, v, u) for n, v, u, shown in _walk(scene, "", None)
              if shown and not (isinstance(v, (tuple, dict)) and not v and _holds_specs(scene, n))]
    return sorted(listed, key=rank)


def _holds_specs(scene: Scene, name: str) -> bool:
    """Whether the empty value at ``name`` is a collection of specs (spawn rules, colliders),
    known by its field's name, rather than an empty value of its own."""
    return name.rsplit(".", 1)[-1] in _COLLECTION_FIELDS


#: Fields that hold collections of specs.
_COLLECTION_FIELDS = {"kinds", "emitters", "colliders", "forces", "networks", "props", "bursts", "on_death",
                      "on_contact", "trails", "pins", "attributes"}


def names(scene: Scene) -> list[str]:
    """Every name an override may use (including specs and a distribution's fields)."""
    return [n for n, _v, _u, _shown in _walk(scene, "", None)]


# --- overriding -------------------------------------------------------------


def parse_assignment(text: str, origin: str = "--set") -> Override:
    """``"emitters.rocket.rate=5"`` -> ``Override("emitters.rocket.rate", "5", origin)``."""
    if not isinstance(text, str) or "=" not in text:
        raise EmberError(f"{origin} expects KEY=VALUE, e.g. gravity=0,-3,0; got {short_text(str(text))}")
    key, value = text.split("=", 1)
    return Override(_check_key(key.strip(), origin), value, origin)


def _check_key(key: str, origin: str) -> str:
    if not re.fullmatch(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*", key):
        raise EmberError(f"{origin}: {short_text(key)} is not a parameter name (dotted words, "
                         "e.g. kinds.spark.mass)")
    return key


def _lookup(scene: Scene, key: str):
    """The current value at ``key``; :class:`UnknownParameter` with a suggestion if there is none."""
    value = scene
    parts = key.split(".")
    for depth, part in enumerate(parts):
        if is_spec(value) and part in NAME_FIELDS and part in {f.name for f in dataclasses.fields(value)}:
            raise EmberError(f"{key} cannot be overridden: names are how the scene refers to its parts")
        if is_spec(value) and part in _fields(value):
            value = getattr(value, part)
        elif isinstance(value, tuple) and _find_element(value, part) is not None:
            value = value[_find_element(value, part)]
        elif isinstance(value, dict) and part in value:
            value = value[part]
        else:
            known = names(scene)
            hint = checks.did_you_mean(key, known)
            if not hint and depth > 0:
                parent = ".".join(parts[:depth])
                hint = f"; {parent} has no {part!r}"
            raise UnknownParameter(f"unknown parameter {key!r}{hint}")
    return value


def value_at(scene: Scene, key: str):
    """The value of parameter ``key`` in ``scene`` (:class:`UnknownParameter` if there is none)."""
    return _lookup(scene, _check_key(key, "parameter"))


def _coerce(raw, current):
    """Text becomes a value, except where the parameter itself is text."""
    if isinstance(raw, str) and not isinstance(current, str):
        try:
            return parse_value(raw)
        except EmberError:
            # A bare word for a number: the advice to quote text cannot help here.
            if raw.strip().isidentifier() and isinstance(current, numbers.Real) and not isinstance(current, bool):
                raise EmberError(f"takes a number (now {format_value(current)}), got {short_text(raw)}") from None
            raise
    return _from_config(raw)


def _from_config(value):
    if isinstance(value, list):
        return tuple(_from_config(v) for v in value)
    return value


def _rebuild(value, items: list[tuple[list[str], Any]]):
    """``value`` with each ``(path, new)`` of ``items`` put in place, every touched spec rebuilt once."""
    whole = [new for path, new in items if not path]
    if whole:
        value = whole[-1]
    nested = [(path, new) for path, new in items if path]
    if not nested:
        return value
    groups: dict[str, list] = {}
    for path, new in nested:
        groups.setdefault(path[0], []).append((path[1:], new))
    if is_spec(value):
        changes = {}
        for head, sub in groups.items():
            if head not in _fields(value):
                raise EmberError(f"{type(value).__name__} has no field {head!r}")
            changes[head] = _rebuild(getattr(value, head), sub)
        return dataclasses.replace(value, **changes)
    if isinstance(value, tuple):
        elements = list(value)
        for head, sub in groups.items():
            index = _find_element(value, head)
            if index is None:
                raise EmberError(f"no element {head!r} in a collection of {len(value)}")
            elements[index] = _rebuild(elements[index], sub)
        return tuple(elements)
    if isinstance(value, dict):
        entries = dict(value)
        for head, sub in groups.items():
            if head not in entries:
                raise EmberError(f"no entry {head!r}")
            entries[head] = _rebuild(entries[head], sub)
        return entries
    raise EmberError(f"{format_value(value)[:40]} has no fields to set")


def _rebuild_checked(scene: Scene, items) -> Scene:
    try:
        return _rebuild(scene, items)
    except EmberError:
        raise
    except (TypeError, ValueError, ArithmeticError, IndexError, KeyError, AttributeError) as error:
        raise EmberError(str(error).splitlines()[0] if str(error) else type(error).__name__) from None


def apply_overrides(scene: Scene, overrides: Iterable[Override] | Mapping[str, Any]) -> Scene:
    """A new scene with ``overrides`` applied and validated.

    Each override is checked on its own first, so every bad one is reported
    (one line each, in an :class:`EmberErrors`); then all are applied together.
    A mapping is read as ``{key: value}`` from the Python API.
    """
    if isinstance(overrides, Mapping):
        overrides = [Override(_check_key(str(k), "override"), v, "override") for k, v in overrides.items()]
    overrides = list(overrides)
    problems, items = [], []
    for override in overrides:
        try:
            value = _coerce(override.value, _lookup(scene, override.key))
            item = (override.key.split("."), value)
            _rebuild_checked(scene, [item])
            items.append(item)
        except UnknownParameter as error:
            problems.append(UnknownParameter(f"{override.origin}: {error}"))
        except EmberError as error:
            problems.append(EmberError(f"{override.label}: {error}"))
    if len(problems) == 1:
        raise problems[0]
    if problems:
        raise EmberErrors([str(p) for p in problems])
    if not items:
        return scene
    try:
        return _rebuild_checked(scene, items)
    except EmberError as error:
        raise EmberError(f"{', '.join(o.label for o in overrides)} together: {error}") from None


def load_config(path: str | Path) -> list[Override]:
    """The overrides in a TOML file: tables nest names (``[emitters.launcher]`` then ``rate = 5``)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise EmberError(f"no config file at {path}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise EmberError(f"cannot read config {path}: {getattr(error, 'strerror', None) or error}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise EmberError(f"{path.name}: not valid TOML: {str(error).splitlines()[0]}") from None
    return [Override(key, value, path.name) for key, value in _flatten(data)]


def _flatten(table: dict, prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in table.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            yield from _flatten(value, name)
        else:
            yield name, value


# --- fingerprint -------------------------------------------------------------


def scene_digest(scene: Scene) -> str:
    """A SHA-256 of every value in ``scene``: equal digests, equal scenes."""
    digest = hashlib.sha256()
    _feed(digest, scene)
    return digest.hexdigest()


def _feed(digest, value) -> None:
    if is_spec(value):
        digest.update(f"<{type(value).__name__}".encode())
        for f in dataclasses.fields(value):
            digest.update(f.name.encode())
            _feed(digest, getattr(value, f.name))
        digest.update(b">")
    elif isinstance(value, (tuple, list)):
        digest.update(f"[{len(value)}".encode())
        for item in value:
            _feed(digest, item)
    elif isinstance(value, dict):
        digest.update(f"{{{len(value)}".encode())
        for key in sorted(value, key=str):
            digest.update(str(key).encode())
            _feed(digest, value[key])
    elif isinstance(value, np.ndarray):
        digest.update(f"a{value.dtype.str}{value.shape}".encode())
        digest.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, float):
        digest.update(f"f{value.hex()}".encode())
    else:
        digest.update(f"{type(value).__name__}:{value!r}".encode())


def collect_overrides(config: str | Path | None, assignments: Iterable[str] | None) -> list[Override]:
    """The overrides of a command line: the ``--config`` file's first, then each ``--set``.

    Every malformed one is reported (an :class:`EmberErrors`, one line each).
    """
    overrides, problems = [], []
    if config is not None:
        try:
            overrides += load_config(config)
        except EmberError as error:
            problems += error.problems
    for text in assignments or ():
        try:
            overrides.append(parse_assignment(text))
        except EmberError as error:
            problems += error.problems
    if problems:
        raise EmberErrors(problems)
    return overrides


def listing(scene: Scene, preset: Scene | None = None) -> list[str]:
    """``ember show``'s lines: each parameter's name, value and unit, aligned.

    With ``preset`` (the scene before overrides), an overridden value also
    shows the preset's.
    """
    before = {p.name: format_value(p.value, 6) for p in parameters(preset)} if preset is not None else {}
    rows = []
    for parameter in parameters(scene):
        value = format_value(parameter.value, 6)
        if parameter.name in before and before[parameter.name] != value:
            value += f"  (preset: {before[parameter.name]})"
        rows.append((parameter.name, value, parameter.unit))
    name_width = max((len(r[0]) for r in rows), default=0)
    value_width = min(max((len(r[1]) for r in rows), default=0), 36)
    return [f"{n:<{name_width}}  {v:<{value_width}}  {u}".rstrip() for n, v, u in rows]
