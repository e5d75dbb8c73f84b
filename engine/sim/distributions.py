"""Creation-rule distributions: how a new particle's attributes are drawn.

The seed's creation rules store "mean and variance, or min and max" of each
attribute. Each class here is a frozen spec (plain data, validated when it is
made) with a :meth:`sampler` that compiles it into a Taichi function of the
particle's random keys. Scalars and 3-vectors share the classes: the value's
shape decides.

Sampler signatures (all keys ``u32``; see :mod:`engine.sim.rng`)::

    scalar: sample(seed, own_key, event_key) -> f32
    vector: sample(seed, own_key, event_key, normal: vec3) -> vec3

``own_key`` is the particle's spawn serial; ``event_key`` is shared by all
particles born in one event (one burst, one parent's death). A distribution
with ``shared=True`` draws from ``event_key``, so a whole firework burst gets
one colour.
"""


import math
from dataclasses import dataclass, field

import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim.rng import StreamAllocator, standard_normal, uniform01

vec3 = ti.math.vec3


def _pick_key(shared: bool):
    if shared:
        @ti.func
        def key(own: ti.u32, event: ti.u32) -> ti.u32:
            return event
    else:
        @ti.func
        def key(own: ti.u32, event: ti.u32) -> ti.u32:
            return own
    return key


def _check_dim(name: str, dist, dim: int) -> None:
    if dist.dim != dim:
        want = "a number" if dim == 1 else "three numbers"
        raise EmberError(f"{name} must be {want}, got {dist!r}")


@checks.suggest_keywords
@dataclass(frozen=True)
class Constant:
    """Always ``value`` (a number or three numbers)."""

    value: float | tuple[float, float, float]
    shared: bool = False

    def __post_init__(self):
        object.__setattr__(self, "value", checks.scalar_or_vec3("Constant.value", self.value))
        checks.boolean("Constant.shared", self.shared)

    @property
    def dim(self) -> int:
        return checks.dimension(self.value)

    def lowest(self) -> float:
        """The smallest value drawn."""
        return self.value

    def sampler(self, dim: int, streams: StreamAllocator, name: str = "value"):
        _check_dim(name, self, dim)
        value = self.value
        if dim == 1:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32) -> float:
                return value
        else:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
                return vec3(value)
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Uniform:
    """Uniform on [low, high], per component for vectors."""

    low: float | tuple[float, float, float]
    high: float | tuple[float, float, float]
    shared: bool = False

    def __post_init__(self):
        low = checks.scalar_or_vec3("Uniform.low", self.low)
        high = checks.scalar_or_vec3("Uniform.high", self.high)
        if checks.dimension(low) != checks.dimension(high):
            raise EmberError("Uniform.low and Uniform.high must have the same shape")
        lows, highs = (low,) if isinstance(low, float) else low, (high,) if isinstance(high, float) else high
        if any(a > b for a, b in zip(lows, highs)):
            raise EmberError(f"Uniform.low must not exceed Uniform.high, got {low} > {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        checks.boolean("Uniform.shared", self.shared)

    @property
    def dim(self) -> int:
        return checks.dimension(self.low)

    def lowest(self) -> float:
        """The smallest value drawn."""
        return self.low

    def sampler(self, dim: int, streams: StreamAllocator, name: str = "value"):
        _check_dim(name, self, dim)
        first = streams.take(dim)
        key_of = _pick_key(self.shared)
        low, high = self.low, self.high
        if dim == 1:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32) -> float:
                u = uniform01(seed, key_of(own, event), ti.u32(first))
                return low + (high - low) * u
        else:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
                k = key_of(own, event)
                u = vec3(uniform01(seed, k, ti.u32(first)),
                         uniform01(seed, k, ti.u32(first + 1)),
                         uniform01(seed, k, ti.u32(first + 2)))
                return vec3(low) + (vec3(high) - vec3(low)) * u
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Gaussian:
    """Normal with ``mean`` and standard deviation ``sd`` (per component)."""

    mean: float | tuple[float, float, float]
    sd: float | tuple[float, float, float]
    shared: bool = False

    def __post_init__(self):
        mean = checks.scalar_or_vec3("Gaussian.mean", self.mean)
        sd = checks.scalar_or_vec3("Gaussian.sd", self.sd)
        if isinstance(mean, tuple) and isinstance(sd, float):
            sd = (sd, sd, sd)
        if checks.dimension(mean) != checks.dimension(sd):
            raise EmberError("Gaussian.sd must be a number or match Gaussian.mean's shape")
        for s in (sd,) if isinstance(sd, float) else sd:
            checks.non_negative("Gaussian.sd", s)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "sd", sd)
        checks.boolean("Gaussian.shared", self.shared)

    @property
    def dim(self) -> int:
        return checks.dimension(self.mean)

    def lowest(self) -> float:
        """The mean: a Gaussian reaches below any bound, so a positive quantity
        is judged by its mean, and the creation rule clamps each draw at its
        physical floor (mass 1e-12 kg, size and lifespan 0)."""
        return self.mean

    def sampler(self, dim: int, streams: StreamAllocator, name: str = "value"):
        _check_dim(name, self, dim)
        first = streams.take(2 * dim)
        key_of = _pick_key(self.shared)
        mean, sd = self.mean, self.sd
        if dim == 1:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32) -> float:
                return mean + sd * standard_normal(seed, key_of(own, event), ti.u32(first))
        else:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
                k = key_of(own, event)
                z = vec3(standard_normal(seed, k, ti.u32(first)),
                         standard_normal(seed, k, ti.u32(first + 2)),
                         standard_normal(seed, k, ti.u32(first + 4)))
                return vec3(mean) + vec3(sd) * z
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Choice:
    """One of ``options`` (numbers or 3-vectors), with optional ``weights``.

    ``Choice(PALETTE, shared=True)`` gives every particle of one burst the same
    colour.
    """

    options: tuple
    weights: tuple[float, ...] | None = None
    shared: bool = False

    def __post_init__(self):
        try:
            options = tuple(checks.scalar_or_vec3(f"Choice.options[{i}]", o) for i, o in enumerate(self.options))
        except TypeError:
            raise EmberError(f"Choice.options must be a list of values, got {self.options!r}") from None
        if not options:
            raise EmberError("Choice.options must not be empty")
        if len({checks.dimension(o) for o in options}) != 1:
            raise EmberError("Choice.options must all have the same shape")
        weights = self.weights
        if weights is not None:
            try:
                weights = tuple(checks.non_negative("Choice.weights", w) for w in weights)
            except TypeError:
                raise EmberError(f"Choice.weights must be a list of numbers, got {weights!r}") from None
            if len(weights) != len(options) or sum(weights) <= 0:
                raise EmberError("Choice.weights must match the options and not all be zero")
        object.__setattr__(self, "options", options)
        object.__setattr__(self, "weights", weights)
        checks.boolean("Choice.shared", self.shared)

    @property
    def dim(self) -> int:
        return checks.dimension(self.options[0])

    def lowest(self) -> float:
        """The smallest value drawn."""
        return min(self.options)

    def sampler(self, dim: int, streams: StreamAllocator, name: str = "value"):
        _check_dim(name, self, dim)
        first = streams.take(1)
        key_of = _pick_key(self.shared)
        weights = self.weights or (1.0,) * len(self.options)
        total = sum(weights)
        # Upper edges of each option's share of [0, 1); the last is 1 exactly.
        edges = tuple(sum(weights[: i + 1]) / total for i in range(len(weights) - 1)) + (1.0,)
        options = self.options
        count = len(options)

        @ti.func
        def index(seed: ti.u32, own: ti.u32, event: ti.u32) -> ti.i32:
            u = uniform01(seed, key_of(own, event), ti.u32(first))
            chosen = count - 1
            for c in ti.static(range(count - 1, -1, -1)):
                if u < edges[c]:
                    chosen = c
            return chosen

        if dim == 1:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32) -> float:
                c = index(seed, own, event)
                out = 0.0
                for k in ti.static(range(count)):
                    if c == k:
                        out = options[k]
                return out
        else:
            @ti.func
            def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
                c = index(seed, own, event)
                out = vec3(0.0)
                for k in ti.static(range(count)):
                    if c == k:
                        out = vec3(options[k])
                return out
        return sample


# --- directions: unit vectors, scaled by a speed in Directional ------------


@ti.func
def orthonormal_basis(n: vec3):
    """Two unit vectors completing ``n`` to a right-handed frame.

    Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017,
    Listing 3: branchless and exact for every unit ``n``.
    """
    sign = 1.0 if n.z >= 0.0 else -1.0
    a = -1.0 / (sign + n.z)
    b = n.x * n.y * a
    t = vec3(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x)
    s = vec3(b, sign + n.y * n.y * a, -n.y)
    return t, s


def basis_of(axis) -> tuple[tuple, tuple]:
    """:func:`orthonormal_basis` evaluated in Python, for axes known at build time."""
    x, y, z = axis
    sign = 1.0 if z >= 0.0 else -1.0
    a = -1.0 / (sign + z)
    b = x * y * a
    return (1.0 + sign * x * x * a, sign * b, -sign * x), (b, sign + y * y * a, -y)


@ti.func
def cap_direction_in_frame(axis: vec3, t: vec3, s: vec3, cos_max: float, u: float, w: float) -> vec3:
    """Uniform direction on the spherical cap of half-angle acos(cos_max) around ``axis``.

    ``t`` and ``s`` complete ``axis`` to an orthonormal frame. Uniform in
    cos(theta) is uniform by solid angle.
    """
    cos_t = 1.0 - u * (1.0 - cos_max)
    sin_t = ti.sqrt(ti.max(0.0, 1.0 - cos_t * cos_t))
    phi = 2.0 * math.pi * w
    return axis * cos_t + (t * ti.cos(phi) + s * ti.sin(phi)) * sin_t


@ti.func
def _cap_direction(axis: vec3, cos_max: float, u: float, w: float) -> vec3:
    """As :func:`cap_direction_in_frame`, for an axis known only at run time."""
    t, s = orthonormal_basis(axis)
    return cap_direction_in_frame(axis, t, s, cos_max, u, w)


@checks.suggest_keywords
@dataclass(frozen=True)
class OnSphere:
    """Uniform directions over the whole sphere (an isotropic burst)."""

    def direction_sampler(self, streams: StreamAllocator, key_of):
        first = streams.take(2)

        @ti.func
        def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
            k = key_of(own, event)
            return cap_direction_in_frame(vec3(0.0, 0.0, 1.0), vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0), -1.0,
                                          uniform01(seed, k, ti.u32(first)), uniform01(seed, k, ti.u32(first + 1)))
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class InCone:
    """Uniform directions within ``half_angle`` degrees of ``axis``."""

    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    half_angle: float = 15.0

    def __post_init__(self):
        object.__setattr__(self, "axis", checks.unit_vec3("InCone.axis", self.axis))
        angle = checks.non_negative("InCone.half_angle", self.half_angle)
        if angle > 180.0:
            raise EmberError(f"InCone.half_angle must be at most 180 degrees, got {angle:g}")
        object.__setattr__(self, "half_angle", angle)

    def direction_sampler(self, streams: StreamAllocator, key_of):
        first = streams.take(2)
        axis, cos_max = self.axis, math.cos(math.radians(self.half_angle))
        t, s = basis_of(axis)

        @ti.func
        def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
            k = key_of(own, event)
            return cap_direction_in_frame(vec3(axis), vec3(t), vec3(s), cos_max,
                                          uniform01(seed, k, ti.u32(first)), uniform01(seed, k, ti.u32(first + 1)))
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class AlongNormal:
    """The emitter shape's surface normal, spread by up to ``half_angle`` degrees.

    The seed: "create particles at a random location on a triangle and give
    them an initial velocity in the direction of the normal".
    """

    half_angle: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "half_angle", checks.non_negative("AlongNormal.half_angle", self.half_angle))

    def direction_sampler(self, streams: StreamAllocator, key_of):
        first = streams.take(2)
        cos_max = math.cos(math.radians(min(self.half_angle, 180.0)))

        @ti.func
        def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
            k = key_of(own, event)
            return _cap_direction(normal, cos_max,
                                  uniform01(seed, k, ti.u32(first)), uniform01(seed, k, ti.u32(first + 1)))
        return sample


@checks.suggest_keywords
@dataclass(frozen=True)
class Directional:
    """A vector ``speed * direction``: a direction distribution times a speed.

    ``Directional(InCone((0, 1, 0), 10), Uniform(8, 10))`` is a jet going up.
    """

    direction: OnSphere | InCone | AlongNormal = field(default_factory=OnSphere)
    speed: Constant | Uniform | Gaussian | Choice = field(default_factory=lambda: Constant(1.0))
    shared: bool = False

    def __post_init__(self):
        if not isinstance(self.direction, (OnSphere, InCone, AlongNormal)):
            raise EmberError(f"Directional.direction must be OnSphere, InCone or AlongNormal, got {self.direction!r}")
        object.__setattr__(self, "speed", as_distribution("Directional.speed", self.speed, 1))
        checks.boolean("Directional.shared", self.shared)

    @property
    def dim(self) -> int:
        return 3

    def sampler(self, dim: int, streams: StreamAllocator, name: str = "value"):
        _check_dim(name, self, dim)
        direction = self.direction.direction_sampler(streams, _pick_key(self.shared))
        speed = self.speed.sampler(1, streams, f"{name}.speed")

        @ti.func
        def sample(seed: ti.u32, own: ti.u32, event: ti.u32, normal: vec3) -> vec3:
            return direction(seed, own, event, normal) * speed(seed, own, event)
        return sample


#: Every distribution class, for type checks and error messages.
SCALAR_DISTRIBUTIONS = (Constant, Uniform, Gaussian, Choice)
DISTRIBUTIONS = SCALAR_DISTRIBUTIONS + (Directional,)


def as_distribution(name: str, value, dim: int):
    """Accept a bare number (``dim`` 1) or 3-tuple (``dim`` 3) as a :class:`Constant`, checked under
    ``name`` (``spray.color must be three numbers, got 2``); check a distribution's shape."""
    if not isinstance(value, DISTRIBUTIONS):
        value = Constant(checks.finite(name, value) if dim == 1 else checks.vec3(name, value))
    _check_dim(name, value, dim)
    return value


def check_lowest(name: str, dist, minimum: float, strict: bool) -> None:
    """Raise unless every draw of ``dist`` is above (``strict``) or at least ``minimum``."""
    if not isinstance(dist, SCALAR_DISTRIBUTIONS):
        raise EmberError(f"{dist!r} is not a scalar distribution")
    low = dist.lowest()
    if low < minimum or (strict and low == minimum):
        shown = f"{low:g}" if isinstance(dist, Constant) else f"{dist!r}, which can draw {low:g}"
        raise EmberError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {shown}")
