"""A spring-damper network as data: nodes, springs, triangles, pins and a look.

Cloth, ropes and soft solids are all one thing (seed, "Ropes & Solids"):
particles joined by spring-dampers, with triangles where the surface meets
the air. Build one with :mod:`engine.sim.springs.topology`, or give the arrays
directly to :class:`SpringNetwork` for a network of your own.
"""

import abc
import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim.springs.self_collision import SelfCollision


@checks.suggest_keywords
@dataclass(frozen=True)
class SpringLayer:
    """Constants of one family of springs (structural, shear, bending, ...).

    Attributes:
        stiffness: k_s [N/m].
        damping: k_d [N·s/m], on the closing velocity.
    """

    stiffness: float
    damping: float = 0.0

    def __post_init__(self):
        checks.non_negative("spring stiffness", self.stiffness)
        checks.non_negative("spring damping", self.damping)


class PinPath(abc.ABC):
    """How a pinned node moves: an offset [m] from its starting position over time."""

    @abc.abstractmethod
    def follow_func(self):
        """``follow(t) -> (offset [m], velocity [m/s])``, a ``@ti.func`` of the time t [s]."""


@checks.suggest_keywords
@dataclass(frozen=True)
class Oscillation(PinPath):
    """A pin path: offset(t) = amplitude · sin(2π frequency t + phase) [m]."""

    amplitude: tuple[float, float, float]
    frequency: float
    phase: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "amplitude", checks.vec3("oscillation.amplitude", self.amplitude))
        checks.non_negative("oscillation.frequency", self.frequency)
        checks.finite("oscillation.phase", self.phase)

    def follow_func(self):
        amplitude, omega, phase = self.amplitude, 2.0 * math.pi * self.frequency, self.phase

        @ti.func
        def follow(t: float):
            angle = omega * t + phase
            return ti.math.vec3(amplitude) * ti.sin(angle), ti.math.vec3(amplitude) * (omega * ti.cos(angle))
        return follow


@checks.suggest_keywords
@dataclass(frozen=True)
class Keyframes(PinPath):
    """A pin path through ``offsets`` [m] at ``times`` [s], linear between, held at the ends."""

    times: tuple[float, ...]
    offsets: tuple[tuple[float, float, float], ...]

    def __post_init__(self):
        times = tuple(checks.finite("keyframes.times", t) for t in self.times)
        offsets = tuple(checks.vec3("keyframes.offsets", o) for o in self.offsets)
        if not times or len(times) != len(offsets):
            raise EmberError("keyframes need as many offsets as times, and at least one")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise EmberError("keyframes.times must increase")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "offsets", offsets)

    def follow_func(self):
        times, offsets, count = self.times, self.offsets, len(self.times)
        vec3 = ti.math.vec3

        @ti.func
        def follow(t: float):
            offset = vec3(offsets[0])
            velocity = vec3(0.0)
            if t >= times[count - 1]:
                offset = vec3(offsets[count - 1])
            for k in ti.static(range(count - 1)):  # unrolled: keyframe lists are short
                if times[k] <= t < times[k + 1]:
                    rate = (vec3(offsets[k + 1]) - vec3(offsets[k])) / (times[k + 1] - times[k])
                    offset = vec3(offsets[k]) + rate * (t - times[k])
                    velocity = rate
            return offset, velocity
        return follow


@checks.suggest_keywords
@dataclass(frozen=True)
class Pin:
    """Nodes held in place, or moved along ``path`` (added to their starting positions).

    With ``release`` [s] the nodes are let go at that time and move freely after.
    """

    indices: tuple[int, ...]
    path: PinPath | None = None
    release: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "indices", tuple(int(i) for i in self.indices))
        if self.release is not None:
            checks.non_negative("pin.release", self.release)
        if self.path is not None and not isinstance(self.path, PinPath):
            raise EmberError(f"pin path must be a PinPath such as Oscillation or Keyframes, got {self.path!r}")


def _array(name, value, shape_tail, dtype, count=None):
    array = np.asarray(value, dtype=dtype)
    if array.ndim != 1 + len(shape_tail) or tuple(array.shape[1:]) != shape_tail:
        raise EmberError(f"{name} must have shape (n{', ' if shape_tail else ''}"
                         f"{', '.join(map(str, shape_tail))}), got {array.shape}")
    if count is not None and len(array) != count:
        raise EmberError(f"{name} must have {count} rows, got {len(array)}")
    if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array).all():
        raise EmberError(f"{name} must be finite")
    return array


def _per_item(name, value, count):
    array = np.broadcast_to(np.asarray(value, dtype=np.float64), (count,)).copy()
    if not np.isfinite(array).all():
        raise EmberError(f"{name} must be finite")
    return array


@checks.suggest_keywords
@dataclass(frozen=True, eq=False)
class SpringNetwork:
    """Particles of ``kind`` joined by spring-dampers (seed, "Springs", "Dampers").

    Arrays are in insertion order; node i of the network is reported back as
    row i. Scalars broadcast.

    Attributes:
        positions: (n, 3) initial positions [m].
        springs: (m, 2) node index pairs.
        stiffness, damping: (m,) k_s [N/m] and k_d [N·s/m].
        rest_lengths: (m,) [m]; ``None`` takes the initial distances.
        masses: (n,) [kg].
        velocities: (n, 3) [m/s], zero if ``None``.
        triangles: (t, 3) node indices: the surface that feels the air and is drawn.
        uvs: (n, 2) texture coordinates for the look's pattern.
        drag_coefficient: c_d of the triangles against the air (0: none).
        segments: (s, 2) node pairs drawn as tubes (ropes); default the springs.
        pins: held or scripted nodes.
        look: how the network is drawn (:mod:`engine.render.looks`).
        self_collision: :class:`SelfCollision` to keep its nodes a thickness
            apart where the sheet folds onto itself (``None``: off, nothing
            compiled or allocated for it).
    """

    kind: str
    positions: np.ndarray
    springs: np.ndarray
    stiffness: object = 100.0
    damping: object = 0.0
    rest_lengths: object = None
    masses: object = 0.01
    velocities: object = None
    triangles: object = None
    uvs: object = None
    drag_coefficient: float = 0.0
    segments: object = None
    pins: tuple[Pin, ...] = ()
    look: object = None
    name: str = "network"
    self_collision: SelfCollision | None = None

    def __post_init__(self):
        positions = _array(f"{self.name}.positions", self.positions, (3,), np.float64)
        n = len(positions)
        if n == 0:
            raise EmberError(f"{self.name} has no nodes")
        springs = _array(f"{self.name}.springs", np.asarray(self.springs).reshape(-1, 2), (2,), np.int64)
        self._check_indices("springs", springs, n)
        if (springs[:, 0] == springs[:, 1]).any():
            raise EmberError(f"{self.name}.springs joins a node to itself")
        m = len(springs)
        stiffness = _per_item(f"{self.name}.stiffness", self.stiffness, m)
        damping = _per_item(f"{self.name}.damping", self.damping, m)
        if self.rest_lengths is None:
            rest = np.linalg.norm(positions[springs[:, 0]] - positions[springs[:, 1]], axis=1)
        else:
            rest = _per_item(f"{self.name}.rest_lengths", self.rest_lengths, m)
        for label, values in (("stiffness", stiffness), ("damping", damping), ("rest_lengths", rest)):
            if (values < 0).any():
                raise EmberError(f"{self.name}.{label} must be >= 0")
        masses = _per_item(f"{self.name}.masses", self.masses, n)
        if (masses <= 0).any():
            raise EmberError(f"{self.name}.masses must be > 0")
        velocities = np.zeros((n, 3)) if self.velocities is None else _array(
            f"{self.name}.velocities", self.velocities, (3,), np.float64, n)
        triangles = np.zeros((0, 3), np.int64) if self.triangles is None else _array(
            f"{self.name}.triangles", self.triangles, (3,), np.int64)
        self._check_indices("triangles", triangles, n)
        uvs = np.zeros((n, 2)) if self.uvs is None else _array(f"{self.name}.uvs", self.uvs, (2,), np.float64, n)
        segments = springs if self.segments is None else _array(f"{self.name}.segments", self.segments, (2,), np.int64)
        self._check_indices("segments", segments, n)
        checks.non_negative(f"{self.name}.drag_coefficient", self.drag_coefficient)
        if self.self_collision is not None and not isinstance(self.self_collision, SelfCollision):
            raise EmberError(f"{self.name}.self_collision must be a SelfCollision, got {self.self_collision!r}")
        pins = tuple(self.pins)
        for pin in pins:
            if not isinstance(pin, Pin):
                raise EmberError(f"{self.name}.pins must hold Pin values, got {pin!r}")
            if any(i < 0 or i >= n for i in pin.indices):
                raise EmberError(f"{self.name}: a pin index is outside 0..{n - 1}")
        for name, value in (("positions", positions), ("springs", springs), ("stiffness", stiffness),
                            ("damping", damping), ("rest_lengths", rest), ("masses", masses),
                            ("velocities", velocities), ("triangles", triangles), ("uvs", uvs),
                            ("segments", segments), ("pins", pins)):
            object.__setattr__(self, name, value)

    def _check_indices(self, label, indices, n):
        if indices.size and (indices.min() < 0 or indices.max() >= n):
            raise EmberError(f"{self.name}.{label} index outside 0..{n - 1}")

    @property
    def node_count(self) -> int:
        return len(self.positions)

    @property
    def stiffest_frequency(self) -> float:
        """max √(k / m_min) over the springs [rad/s]: the scale of the explicit stability limit."""
        if not len(self.springs):
            return 0.0
        m = np.minimum(self.masses[self.springs[:, 0]], self.masses[self.springs[:, 1]])
        return float(np.sqrt(self.stiffness / m).max())

    def stretch(self, positions: np.ndarray) -> float:
        """Largest relative extension max((|r1 − r2| − l) / l, 0) over the springs (compression is not stretch)."""
        return float(np.maximum(self.strain(positions), 0.0).max(initial=0.0))

    def strain(self, positions: np.ndarray) -> np.ndarray:
        """(m,) relative stretch (|r1 − r2| − l) / l of every spring with l > 0."""
        keep = self.rest_lengths > 0
        ends = self.springs[keep]
        length = np.linalg.norm(positions[ends[:, 0]] - positions[ends[:, 1]], axis=1)
        return length / self.rest_lengths[keep] - 1.0


def concatenate_layers(*layers) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Join (pairs, SpringLayer) families into springs, stiffness and damping arrays."""
    pairs = [np.asarray(p, np.int64).reshape(-1, 2) for p, layer in layers if layer is not None]
    stiffness = [np.full(len(p), layer.stiffness) for p, layer in layers if layer is not None]
    damping = [np.full(len(p), layer.damping) for p, layer in layers if layer is not None]
    return np.concatenate(pairs), np.concatenate(stiffness), np.concatenate(damping)


__all__ = ["Keyframes", "Oscillation", "Pin", "PinPath", "SelfCollision", "SpringLayer", "SpringNetwork",
           "concatenate_layers"]
