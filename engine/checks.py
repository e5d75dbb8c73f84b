"""Validation helpers for specs: each raises :class:`EmberError` in one line."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import numbers
import os
import sys
from typing import Any, Iterable

from engine.errors import EmberError, UnknownParameter

#: Seeds are unsigned 32-bit integers (the counter-based hash of engine.sim.rng
#: takes a uint32): [0, 2^SEED_BITS).
SEED_BITS = 32
MAX_SEED = 2**SEED_BITS - 1


def finite(name: str, value: Any) -> float:
    """A finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise EmberError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise EmberError(f"{name} must be finite, got {value!r}")
    return float(value)


def positive(name: str, value: Any) -> float:
    """A finite number > 0."""
    value = finite(name, value)
    if value <= 0:
        raise EmberError(f"{name} must be > 0, got {value:g}")
    return value


def non_negative(name: str, value: Any) -> float:
    """A finite number >= 0."""
    value = finite(name, value)
    if value < 0:
        raise EmberError(f"{name} must be >= 0, got {value:g}")
    return value


def unit_interval(name: str, value: Any) -> float:
    """A number in [0, 1] (elasticity, friction)."""
    value = finite(name, value)
    if not 0.0 <= value <= 1.0:
        raise EmberError(f"{name} must be in [0, 1], got {value:g}")
    return value


def count(name: str, value: Any, minimum: int = 0, maximum: int | None = None) -> int:
    """An integer >= ``minimum`` (and <= ``maximum``)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise EmberError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise EmberError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise EmberError(f"{name} must be <= {maximum}, got {value}")
    return value


def names(name: str, value: Any, what: str) -> tuple[str, ...]:
    """A tuple of strings (``what``: what they name, for the message); one bare string is refused."""
    try:
        items = tuple(value) if not isinstance(value, str) else None
    except TypeError:
        items = None
    if items is None or not all(isinstance(n, str) for n in items):
        raise EmberError(f"{name} must be {what} names, got {value!r}")
    return items


def is_seed(value: Any) -> bool:
    """Whether ``value`` is an integer in [0, :data:`MAX_SEED`] (a bool is not)."""
    return not isinstance(value, bool) and isinstance(value, numbers.Integral) and 0 <= value <= MAX_SEED


def boolean(name: str, value: Any) -> bool:
    """``True`` or ``False``, nothing merely truthy."""
    if not isinstance(value, bool):
        raise EmberError(f"{name} must be true or false, got {value!r}")
    return value


def vec3(name: str, value: Any) -> tuple[float, float, float]:
    """Three finite numbers."""
    try:
        items = tuple(value)
    except TypeError:
        raise EmberError(f"{name} must be three numbers, got {value!r}") from None
    if len(items) != 3:
        raise EmberError(f"{name} must be three numbers, got {len(items)}")
    return tuple(finite(f"{name}[{i}]", v) for i, v in enumerate(items))


def unit_vec3(name: str, value: Any) -> tuple[float, float, float]:
    """A non-zero 3-vector, returned normalised."""
    x, y, z = vec3(name, value)
    length = math.sqrt(x * x + y * y + z * z)
    if length < 1e-12:
        raise EmberError(f"{name} must not be the zero vector")
    return (x / length, y / length, z / length)


def scalar_or_vec3(name: str, value: Any) -> float | tuple[float, float, float]:
    """A number or three numbers."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return finite(name, value)
    return vec3(name, value)


def dimension(value: float | tuple) -> int:
    """1 for a number, 3 for a 3-vector."""
    return 1 if isinstance(value, float) else 3


#: Module names effect files run under: the presets, and a user's file (engine.app.discovery).
EFFECT_MODULES = ("effects.", "ember_user_effect_")


def made_in_effect() -> str:
    """Where the effect file being run makes the spec under construction: ``"rain.py, line 12"``,
    or ``""`` where no effect's code is making it (the engine rebuilding one, a user's script)."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_globals.get("__name__", "").startswith(EFFECT_MODULES):
            return f"{os.path.basename(frame.f_code.co_filename)}, line {frame.f_lineno}"
        frame = frame.f_back
    return ""


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the candidate nearest to ``word``, or ``""``."""
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {match[0]!r}?" if match else ""


def suggest_keywords(cls=None, *, elsewhere=()):
    """Class decorator for a spec dataclass: an unknown keyword argument raises
    :class:`UnknownParameter` naming the nearest field, not a bare ``TypeError``.

    ``elsewhere``: ``(field, classes)`` pairs, the specs that go into one of this class's fields; a
    keyword that is none of this class's but is one of theirs is pointed there instead
    (``@suggest_keywords(elsewhere=(("look", LOOKS),))``: ``look=Sprite(intensity=...)``).
    """
    if cls is None:
        return functools.partial(suggest_keywords, elsewhere=elsewhere)
    init = cls.__init__
    names = [f.name for f in dataclasses.fields(cls) if f.init]

    def home(key: str) -> str:
        for field, classes in elsewhere:
            for other in classes:
                if key in {f.name for f in dataclasses.fields(other) if f.init}:
                    return f"; it belongs to the {field}: {field}={other.__name__}({key}=...)"
        return did_you_mean(key, names)

    @functools.wraps(init)
    def checked_init(self, *args, **kwargs):
        for key in kwargs:
            if key not in names:
                raise UnknownParameter(f"{cls.__name__} has no parameter {key!r}{home(key)}")
        init(self, *args, **kwargs)

    cls.__init__ = checked_init
    return cls
