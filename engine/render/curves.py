"""Curves: a value keyed against a particle's normalised age, or its age, speed or height.

Artists shape a particle's colour, opacity and size over its life with a few
keys, as in the gradient and curve editors of Unity's VFX Graph or Unreal's
Niagara. A :class:`Curve` holds scalar keys, a :class:`Gradient` colour keys;
both are data in effect modules. ``interpolation`` is ``"linear"`` (straight
segments) or ``"smooth"`` (a monotone cubic through the keys: Fritsch and
Carlson 1980, "Monotone piecewise cubic interpolation", so it never
overshoots a key and an opacity keyed in [0, 1] stays in it).

A curve's ``over`` names what its keys are keyed on (:data:`INPUTS`): the
normalised age ``"life"`` (keys in [0, 1], the default), the age in seconds
``"age"``, the speed ``"speed"`` [m/s] or the height ``"height"`` (world y,
[m]); beyond its first and last key a curve holds their values.

At build time a curve is baked into :data:`TABLE_SIZE` + 1 samples from its
first key to its last ([0, 1] over life); kernels read the table with linear
interpolation (the renderer's :class:`engine.render.looks` consumers).
:meth:`Curve.evaluate` is the same function on the host, for tests and plots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine import checks
from engine.errors import EmberError

#: Samples per baked curve, minus one. 256 segments put a smooth curve within
#: 2e-5 of its cubic (error ~ h² f''/8 with h = 1/256) and a linear one exact
#: except within 1/256 of a key.
TABLE_SIZE = 256

INTERPOLATIONS = ("linear", "smooth")
#: What a curve may be keyed on, with the unit of its keys.
INPUTS = {"life": "normalised age, 0 to 1", "age": "s", "speed": "m/s", "height": "m, world y"}


def _keys(owner: str, keys, dim: int, over: str = "life") -> tuple:
    if isinstance(keys, (int, float)):
        keys = ((0.0, keys),)
    try:
        pairs = [(float(t), v) for t, v in keys]
    except (TypeError, ValueError):
        raise EmberError(f"{owner} keys must be (age, value) pairs, got {keys!r}") from None
    if not pairs:
        raise EmberError(f"{owner} needs at least one key")
    out = []
    for t, value in pairs:
        if over == "life":
            checks.unit_interval(f"{owner} key age", t)
        else:
            checks.finite(f"{owner} key {over}", t)
        if dim == 1:
            out.append((t, checks.finite(f"{owner} key value", value)))
        else:
            out.append((t, checks.vec3(f"{owner} key value", value)))
    ages = [t for t, _ in out]
    if any(b <= a for a, b in zip(ages, ages[1:])):
        raise EmberError(f"{owner} key ages must increase strictly, got {ages}")
    return tuple(out)


def _span(keys: tuple, over: str) -> tuple[float, float]:
    if over == "life":
        return 0.0, 1.0
    first, last = keys[0][0], keys[-1][0]
    return (first, last) if last > first else (first, first + 1.0)  # one key: a constant anyway


def _monotone_slopes(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson tangents (1980, steps 1-3) at the keys, for one channel."""
    h = np.diff(t)
    delta = np.diff(y) / h
    m = np.empty_like(y)
    m[0], m[-1] = delta[0], delta[-1]
    m[1:-1] = 0.5 * (delta[:-1] + delta[1:])
    # Step 2: flat at a key where the data turns (or is flat on either side).
    for k in range(1, len(y) - 1):
        if delta[k - 1] * delta[k] <= 0.0:
            m[k] = 0.0
    for k in range(len(delta)):
        if delta[k] == 0.0:
            m[k] = m[k + 1] = 0.0
            continue
        a, b = m[k] / delta[k], m[k + 1] / delta[k]  # both >= 0 after step 2
        s = a * a + b * b
        if s > 9.0:  # step 3: keep (a, b) inside the circle of radius 3
            tau = 3.0 / np.sqrt(s)
            m[k], m[k + 1] = tau * a * delta[k], tau * b * delta[k]
    return m


def _evaluate(keys: tuple, interpolation: str, age: np.ndarray) -> np.ndarray:
    """Values at ``age`` (n,), in the keys' units: (n,) or (n, 3); constant beyond the end keys."""
    t = np.array([k for k, _ in keys], dtype=np.float64)
    y = np.array([v for _, v in keys], dtype=np.float64).reshape(len(keys), -1)
    a = np.asarray(age, dtype=np.float64)
    if len(keys) == 1:
        out = np.repeat(y, len(a), axis=0)
    elif interpolation == "linear":
        out = np.stack([np.interp(a, t, y[:, c]) for c in range(y.shape[1])], axis=1)
    else:
        out = np.empty((len(a), y.shape[1]))
        segment = np.clip(np.searchsorted(t, a, side="right") - 1, 0, len(t) - 2)
        h = t[segment + 1] - t[segment]
        s = np.clip((a - t[segment]) / h, 0.0, 1.0)
        # Cubic Hermite basis (the standard h00, h10, h01, h11).
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        for c in range(y.shape[1]):
            m = _monotone_slopes(t, y[:, c])
            out[:, c] = (h00 * y[segment, c] + h10 * h * m[segment] + h01 * y[segment + 1, c]
                         + h11 * h * m[segment + 1])
        out = np.where((a < t[0])[:, None], y[0], out)
        out = np.where((a > t[-1])[:, None], y[-1], out)
    return out[:, 0] if y.shape[1] == 1 else out


class _Keyed:
    """What a :class:`Curve` and a :class:`Gradient` share: their keys read on the host and baked."""

    keys: tuple
    interpolation: str
    over: str

    def _check(self, owner: str, dim: int) -> None:
        """Check ``over`` and ``interpolation`` and normalise the keys (``dim`` numbers a value)."""
        if self.over not in INPUTS:
            raise EmberError(f"{owner}.over must be one of {', '.join(INPUTS)}, got {self.over!r}"
                             f"{checks.did_you_mean(str(self.over), INPUTS)}")
        object.__setattr__(self, "keys", _keys(owner, self.keys, dim, self.over))
        if self.interpolation not in INTERPOLATIONS:
            raise EmberError(f"{owner}.interpolation must be one of {', '.join(INTERPOLATIONS)}, "
                             f"got {self.interpolation!r}")

    def evaluate(self, at) -> np.ndarray:
        """Values at inputs ``at`` (n,) in the keys' units: (n,) float64 for a curve, (n, 3) for a gradient."""
        return _evaluate(self.keys, self.interpolation, np.atleast_1d(at))

    def table(self) -> np.ndarray:
        """:data:`TABLE_SIZE` + 1 float32 samples over :attr:`span`: (257,) or (257, 3)."""
        return self.evaluate(np.linspace(*self.span, TABLE_SIZE + 1)).astype(np.float32)

    @property
    def span(self) -> tuple[float, float]:
        """The input range its table samples: [0, 1] over life, else from the first key to the last."""
        return _span(self.keys, self.over)

    @property
    def varies(self) -> bool:
        """Whether it takes more than one value (a single key or equal keys: a constant)."""
        return len({v for _, v in self.keys}) > 1


@checks.suggest_keywords
@dataclass(frozen=True)
class Curve(_Keyed):
    """A scalar over normalised age: ``keys`` = ((age, value), ...), ages in [0, 1]; or over the
    age [s], speed [m/s] or height [m] with ``over`` (:data:`INPUTS`).

    Before the first key and after the last the value holds. A single number
    is a constant curve.
    """

    keys: tuple = ((0.0, 1.0), (1.0, 1.0))
    interpolation: str = "smooth"
    over: str = "life"

    def __post_init__(self):
        self._check("Curve", 1)

    @property
    def lowest(self) -> float:
        """The smallest value the curve takes (monotone cubics stay within their keys)."""
        return min(v for _, v in self.keys)


@checks.suggest_keywords
@dataclass(frozen=True)
class Gradient(_Keyed):
    """A linear-RGB colour over normalised age: ``keys`` = ((age, (r, g, b)), ...); or over the age,
    speed or height with ``over``, as a :class:`Curve`.

    Multiplies the particle's own colour (leave that white to take the
    gradient's colours as they are). Values may exceed 1 (HDR).
    """

    keys: tuple = ((0.0, (1.0, 1.0, 1.0)), (1.0, (1.0, 1.0, 1.0)))
    interpolation: str = "smooth"
    over: str = "life"

    def __post_init__(self):
        self._check("Gradient", 3)
        if any(min(v) < 0.0 for _, v in self.keys):
            raise EmberError("Gradient colours must not be negative")


@checks.suggest_keywords
@dataclass(frozen=True)
class Noise:
    """A smooth random wobble of a look's value, its own for each particle: the value times
    ``1 + amplitude · n(frequency · age)``, never below 0 (flickering embers, pulsing glows).

    n is value noise in [−1, 1]: a random number per particle at each whole multiple of
    1 / ``frequency`` seconds of its age, eased between them (smoothstep), so the wobble
    changes at about ``frequency`` [Hz] and no faster than 3 · amplitude · frequency per
    second. The draws are a hash of the particle's slot, the knot and ``seed``: the same in
    every run, on every backend, whatever the thread count.
    """

    amplitude: float = 0.3
    frequency: float = 4.0
    seed: int = 0

    def __post_init__(self):
        checks.non_negative("Noise.amplitude", self.amplitude)
        checks.positive("Noise.frequency", self.frequency)
        checks.count("Noise.seed", self.seed, maximum=checks.MAX_SEED)
