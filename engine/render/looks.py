"""How a particle kind is drawn: the look, kept apart from its physics.

A look reads a particle's position, colour, size and normalised age; it never
changes them. Brightness over life follows ``(1 − age/lifespan) ** fade``;
``flash`` is the leading fraction of life during which the colour cools from
white-hot to the particle's own colour (sparks, embers).
"""

import os
from dataclasses import dataclass, field

import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.render import meshes
from engine.render.curves import Curve, Gradient, Noise
from engine.render.picture import Picture
from engine.render.textures import check_shape
from engine.sim.emit.obj import load_obj

vec2, vec3 = ti.math.vec2, ti.math.vec3

BLENDS = ("add", "over")


def _check_common(look) -> None:
    owner = type(look).__name__
    checks.non_negative(f"{owner}.intensity", look.intensity)
    checks.non_negative(f"{owner}.fade", look.fade)
    checks.unit_interval(f"{owner}.flash", look.flash)
    if look.color_over_life is not None and not isinstance(look.color_over_life, Gradient):
        raise EmberError(f"{owner}.color_over_life must be a Gradient, got {look.color_over_life!r}")
    for label in ("opacity_over_life", "size_over_life"):
        curve = getattr(look, label, None)
        if curve is None:
            continue
        if not isinstance(curve, Curve):
            raise EmberError(f"{owner}.{label} must be a Curve, got {curve!r}")
        if curve.lowest < 0.0:
            raise EmberError(f"{owner}.{label} must not go below 0, got a key of {curve.lowest:g}")
    for label in ("opacity_noise", "size_noise"):
        noise = getattr(look, label, None)
        if noise is not None and not isinstance(noise, Noise):
            raise EmberError(f"{owner}.{label} must be a Noise(amplitude, frequency), got {noise!r}")


@checks.suggest_keywords
@dataclass(frozen=True)
class Sprite:
    """A camera-facing sprite of the particle's size (radius, m), the seed's textured billboard.

    Attributes:
        intensity: multiplies the particle colour (HDR: > 1 glows).
        fade: exponent of the fade-out over life; 0 keeps full brightness.
        flash: fraction of life spent cooling from white to the colour.
        shrink: fraction of the radius lost by the end of life.
        shape: ``"soft"`` (a smooth round dot), ``"star"``, ``"flare"``,
            ``"smoke"``, a :class:`~engine.render.textures.Texture` or a
            :class:`~engine.render.textures.Flipbook`
            (:mod:`engine.render.textures`); turned by the particle's
            rotation and spin where it has them.
        blend: ``"add"`` adds light (fire, sparks, glows: order-free);
            ``"over"`` composites premultiplied colour over what is behind,
            back to front (smoke, spray, dust).
        color_over_life: a :class:`Gradient` multiplying the colour over life.
        opacity_over_life: a :class:`Curve` multiplying brightness (``add``)
            or opacity (``over``) over life.
        size_over_life: a :class:`Curve` multiplying the radius over life.
        opacity_noise, size_noise: a :class:`Noise` wobbling the brightness (``add``) or
            opacity (``over``), or the radius, each particle its own way (flicker, pulse).
        soft: soft-particle distance [m]: the sprite fades out over this
            depth in front of opaque geometry instead of cutting into it
            (0: a hard cut).
        lit: shade a translucent (``"over"``) sprite with the scene's
            :class:`Light`, as the ball of medium it stands for: each pixel's
            normal is that of the sphere seen through it, and the light wraps
            past the terminator as it does through smoke (so the side away
            from the light darkens to the ambient share without a hard edge).
        self_shadow: for a lit sprite, the optical depth through the middle of one
            puff at full opacity: the puffs between one and the light dim its
            direct light by exp(−Σ) (:mod:`engine.render.self_shadow`); 0: off.
    """

    intensity: float = 1.0
    fade: float = 1.0
    flash: float = 0.0
    shrink: float = 0.0
    shape: object = "soft"
    blend: str = "add"
    color_over_life: Gradient | None = None
    opacity_over_life: Curve | None = None
    size_over_life: Curve | None = None
    opacity_noise: Noise | None = None
    size_noise: Noise | None = None
    soft: float = 0.0
    lit: bool = False
    self_shadow: float = 0.0

    def __post_init__(self):
        _check_common(self)
        checks.unit_interval("Sprite.shrink", self.shrink)
        check_shape("Sprite.shape", self.shape)
        if self.blend not in BLENDS:
            raise EmberError(f"Sprite.blend must be one of {', '.join(map(repr, BLENDS))}, got {self.blend!r}")
        checks.non_negative("Sprite.soft", self.soft)
        if checks.boolean("Sprite.lit", self.lit) and self.blend != "over":
            raise EmberError("Sprite.lit shades translucent sprites (blend='over'); an additive sprite is light")
        if checks.non_negative("Sprite.self_shadow", self.self_shadow) > 0.0 and not self.lit:
            raise EmberError("Sprite.self_shadow dims the scene's light on a lit sprite: give it lit=True too")

    name = "sprite"


@checks.suggest_keywords
@dataclass(frozen=True)
class Dot:
    """A point: one pixel's worth of light, split bilinearly over four pixels.

    ``fade``, ``flash``, ``intensity``, the colour and opacity curves and ``opacity_noise`` as for sprites.
    """

    intensity: float = 1.0
    fade: float = 1.0
    flash: float = 0.0
    color_over_life: Gradient | None = None
    opacity_over_life: Curve | None = None
    opacity_noise: Noise | None = None

    def __post_init__(self):
        _check_common(self)

    name = "point"


@checks.suggest_keywords
@dataclass(frozen=True)
class Hidden:
    """Not drawn (carriers such as an invisible rocket body)."""

    name = "hidden"


@checks.suggest_keywords
@dataclass(frozen=True)
class Streak:
    """A line from where the particle was at the start of the frame to where it is
    now (seed: "Lines (from last position to current position)"): motion blur for
    sparks and rain. As wide as the particle's size (radius, m), at least a pixel,
    with an anti-aliased edge; ``fade``, ``flash``, ``intensity``, the
    over-life curves and the noises as for sprites.
    """

    intensity: float = 1.0
    fade: float = 1.0
    flash: float = 0.0
    color_over_life: Gradient | None = None
    opacity_over_life: Curve | None = None
    size_over_life: Curve | None = None
    opacity_noise: Noise | None = None
    size_noise: Noise | None = None

    def __post_init__(self):
        _check_common(self)

    name = "streak"


#: Most frames a ribbon may remember (its history costs 12 bytes a frame per slot).
MAX_RIBBON_LENGTH = 64


@checks.suggest_keywords
@dataclass(frozen=True)
class Ribbon:
    """A camera-facing strip through where the particle was at the start of each of its last ``length``
    frames, from the particle (the head) back to the tail: trails of comets, sparklers, tracer rounds.

    The strip is as wide as twice the particle's size (radius, m) at the head, times
    ``width_over_length``; its light is the particle's (``intensity``, ``fade``, ``flash``,
    the over-life curves and the noises as for sprites) times ``color_over_length`` and
    ``opacity_over_length``, which run from 0 at the head to 1 at the tail. Segments meet at
    mitred joints, so no pixel is lit twice where the strip bends; light adds (additive).
    The pool keeps ``length`` positions per slot for it, allocated only where a ribbon is drawn.
    Before a particle has lived ``length`` frames, the rest of its strip lies where it was born.
    """

    length: int = 16
    intensity: float = 1.0
    fade: float = 1.0
    flash: float = 0.0
    color_over_life: Gradient | None = None
    opacity_over_life: Curve | None = None
    size_over_life: Curve | None = None
    color_over_length: Gradient | None = None
    opacity_over_length: Curve | None = field(default_factory=lambda: Curve(((0.0, 1.0), (1.0, 0.0))))
    width_over_length: Curve | None = None
    opacity_noise: Noise | None = None
    size_noise: Noise | None = None

    def __post_init__(self):
        _check_common(self)
        checks.count("Ribbon.length", self.length, minimum=1, maximum=MAX_RIBBON_LENGTH)
        if self.color_over_length is not None and not isinstance(self.color_over_length, Gradient):
            raise EmberError(f"Ribbon.color_over_length must be a Gradient, got {self.color_over_length!r}")
        for label in ("color_over_length", "opacity_over_length", "width_over_length"):
            curve = getattr(self, label)
            if curve is None:
                continue
            if label != "color_over_length" and not isinstance(curve, Curve):
                raise EmberError(f"Ribbon.{label} must be a Curve, got {curve!r}")
            if curve.over != "life":
                raise EmberError(f"Ribbon.{label} runs along the ribbon, head 0 to tail 1: leave out "
                                 f"over={curve.over!r}")
            if label != "color_over_length" and curve.lowest < 0.0:
                raise EmberError(f"Ribbon.{label} must not go below 0, got a key of {curve.lowest:g}")

    name = "ribbon"


# --- mesh particles: a small solid at each particle, through the depth buffer ---


@checks.suggest_keywords
@dataclass(frozen=True)
class Mesh:
    """A small opaque mesh at each particle (confetti, debris), shaded under the
    scene's light and depth-tested against all other geometry.

    The drawn mesh is the unit mesh of :mod:`engine.render.meshes` times
    ``scale`` along its model axes, times the particle's size [m], turned by
    the angle rotation + spin · age [rad] about the particle's ``spin_axis``,
    at its position.

    Attributes:
        shape: ``"cube"``, ``"tetrahedron"``, ``"octahedron"``, ``"quad"`` (a flat
            square in the model xz-plane, two-sided: confetti) or ``"obj"``.
        obj: path of a Wavefront OBJ file when ``shape`` is ``"obj"``; read when the
            look is made, centred and scaled to circumradius 1.
        pattern: Solid, Checker or Stripes over each face's uv; ``None`` paints the
            particle's own colour.
        scale: stretch of the unit mesh along model x, y, z (confetti strips: (1, 1, 0.5)).
    """

    shape: str = "cube"
    obj: str | None = None
    pattern: object = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self):
        if self.shape == "obj":
            if not isinstance(self.obj, (str, os.PathLike)):
                raise EmberError("Mesh.obj must be the path of an OBJ file when Mesh.shape is 'obj'")
            loaded = load_obj(self.obj)
            data = meshes.from_arrays(loaded.vertices, loaded.triangles, name=str(self.obj))
        else:
            if self.obj is not None:
                raise EmberError(f"Mesh.obj is read only when Mesh.shape is 'obj', not {self.shape!r}")
            data = meshes.builtin(self.shape)
        if self.pattern is not None and not isinstance(self.pattern, PATTERNS):
            raise EmberError(f"Mesh.pattern must be None (the particle's colour) or one of "
                             f"{', '.join(p.__name__ for p in PATTERNS)}")
        scale = checks.vec3("Mesh.scale", self.scale)
        for value in scale:
            checks.positive("Mesh.scale", value)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "_data", data)

    @property
    def data(self):
        """The unit mesh (:class:`engine.render.meshes.MeshData`)."""
        return self._data

    @property
    def uses_particle_color(self) -> bool:
        return self.pattern is None

    name = "mesh"


LOOKS = (Sprite, Dot, Streak, Ribbon, Hidden, Mesh)


def check_look(name: str, look) -> None:
    if not isinstance(look, LOOKS):
        raise EmberError(f"{name} must be one of {', '.join(c.__name__ for c in LOOKS)}, got {look!r}")


# --- looks of spring networks: drawn as geometry through the depth buffer ---


@ti.func
def _square_wave_integral(a: float, b: float):
    """(integral, length) over [a, b] of the square wave that is +1 where floor(x) is even and -1 where it is odd.

    Its antiderivative is the triangle wave S(x) = 1 - |2 fract(x / 2) - 1|, so
    the integral is S(b) - S(a) and the mean is their ratio (the box-filtered
    checker of Quilez, "Filtering the checkerboard pattern", iquilezles.org,
    2010). The interval is widened to at least a thousandth of a square,
    symmetrically: float32's fract would leave too few bits in a narrower
    difference, and a box that narrow is a point sample to within a
    thousandth of the contrast. The caller divides, once for both axes.
    """
    centre, half = 0.5 * (a + b), ti.max(0.5 * (b - a), 0.5e-3)
    s_a = ti.abs(2.0 * ti.math.fract(0.5 * (centre - half)) - 1.0)
    s_b = ti.abs(2.0 * ti.math.fract(0.5 * (centre + half)) - 1.0)
    return s_a - s_b, 2.0 * half


@checks.suggest_keywords
@dataclass(frozen=True)
class Solid:
    """One colour (linear RGB albedo)."""

    color: tuple[float, float, float] = (0.8, 0.8, 0.8)

    #: The same colour everywhere: a surface needs no uv to shade it.
    uniform = True

    def __post_init__(self):
        object.__setattr__(self, "color", checks.vec3("Solid.color", self.color))

    def color_func(self):
        """``@ti.func color(uv: vec2) -> vec3``: the linear albedo at ``uv``."""
        color = self.color

        @ti.func
        def shade(uv: vec2) -> vec3:
            return vec3(color)

        return shade

    def filtered_func(self):
        """``@ti.func color(lo: vec2, hi: vec2) -> vec3``: the mean albedo over the uv box [lo, hi]."""
        color = self.color

        @ti.func
        def filtered(lo: vec2, hi: vec2) -> vec3:
            return vec3(color)

        return filtered


@checks.suggest_keywords
@dataclass(frozen=True)
class Checker:
    """A checkerboard over the uv square: ``squares`` = (across u, across v)."""

    colors: tuple = ((0.85, 0.85, 0.85), (0.15, 0.2, 0.45))
    squares: tuple[int, int] = (8, 8)

    def __post_init__(self):
        if len(self.colors) != 2:
            raise EmberError("Checker.colors must hold two colours")
        object.__setattr__(self, "colors", tuple(checks.vec3("Checker.colors", c) for c in self.colors))
        object.__setattr__(self, "squares", tuple(checks.count("Checker.squares", int(n), 1) for n in self.squares))

    uniform = False

    def color_func(self):
        """``@ti.func color(uv: vec2) -> vec3``: the colour of the square holding ``uv``."""
        (a, b), (nu, nv) = self.colors, self.squares

        @ti.func
        def shade(uv: vec2) -> vec3:
            parity = (ti.i32(ti.floor(uv.x * nu)) + ti.i32(ti.floor(uv.y * nv))) % 2
            return vec3(a) if parity == 0 else vec3(b)

        return shade

    def filtered_func(self):
        """``@ti.func color(lo: vec2, hi: vec2) -> vec3``: the mean over the uv box [lo, hi].

        The checker is the product of a square wave in u and one in v; a box
        filter is separable, so its mean is the product of the two means.
        """
        (a, b), (nu, nv) = self.colors, self.squares

        @ti.func
        def filtered(lo: vec2, hi: vec2) -> vec3:
            along_u, length_u = _square_wave_integral(lo.x * nu, hi.x * nu)
            along_v, length_v = _square_wave_integral(lo.y * nv, hi.y * nv)
            even = (along_u * along_v) / (length_u * length_v)
            return vec3(a) * (0.5 + 0.5 * even) + vec3(b) * (0.5 - 0.5 * even)

        return filtered


@checks.suggest_keywords
@dataclass(frozen=True)
class Stripes:
    """Bands of ``colors`` in turn, ``count`` of them across u or v (a flag)."""

    colors: tuple
    count: int = 3
    along: str = "v"

    def __post_init__(self):
        if not self.colors:
            raise EmberError("Stripes.colors must not be empty")
        object.__setattr__(self, "colors", tuple(checks.vec3("Stripes.colors", c) for c in self.colors))
        checks.count("Stripes.count", self.count, minimum=1)
        if self.along not in ("u", "v"):
            raise EmberError(f"Stripes.along must be 'u' or 'v', got {self.along!r}")

    uniform = False

    def color_func(self):
        """``@ti.func color(uv: vec2) -> vec3``: the colour of the band holding ``uv`` (bands
        below 0 and above ``count`` continue the first and the last)."""
        colors, count, axis = self.colors, self.count, 0 if self.along == "u" else 1
        palette = len(colors)

        @ti.func
        def shade(uv: vec2) -> vec3:
            band = ti.min(ti.max(ti.i32(ti.floor(uv[axis] * count)), 0), count - 1) % palette
            out = vec3(colors[0])
            for c in ti.static(range(palette)):
                if band == c:
                    out = vec3(colors[c])
            return out

        return shade

    def filtered_func(self):
        """``@ti.func color(lo: vec2, hi: vec2) -> vec3``: the mean over the uv box [lo, hi], each
        colour weighted by how much of the box's extent across the bands shows it."""
        colors, count, axis = self.colors, self.count, 0 if self.along == "u" else 1
        palette = len(colors)
        last = (count - 1) % palette

        @ti.func
        def measure(t: float, c: ti.template()) -> float:
            # How much of (-inf, t] [bands] shows colour c: band floor(t) % palette inside
            # [0, count), band 0 below and band count - 1 above (the clamp of color_func).
            inside = ti.math.clamp(t, 0.0, float(count))
            cycles = ti.floor(inside / palette)
            out = cycles + ti.math.clamp(inside - cycles * palette - c, 0.0, 1.0)
            if ti.static(c == 0):
                out += ti.min(t, 0.0)
            if ti.static(c == last):
                out += ti.max(t - count, 0.0)
            return out

        @ti.func
        def filtered(lo: vec2, hi: vec2) -> vec3:
            t0, t1 = lo[axis] * count, hi[axis] * count
            out = vec3(0.0)
            if t1 - t0 < 1.0e-3:
                band = ti.min(ti.max(ti.i32(ti.floor(0.5 * (t0 + t1))), 0), count - 1) % palette
                for c in ti.static(range(palette)):
                    if band == c:
                        out = vec3(colors[c])
            else:
                inverse_length = 1.0 / (t1 - t0)
                for c in ti.static(range(palette)):
                    out += vec3(colors[c]) * ((measure(t1, c) - measure(t0, c)) * inverse_length)
            return out

        return filtered


#: Every surface pattern: a colour, a checkerboard, bands, an image.
PATTERNS = (Solid, Checker, Stripes, Picture)


@checks.suggest_keywords
@dataclass(frozen=True)
class Surface:
    """A network's triangles, two-sided diffuse under the scene's light, coloured by ``pattern``."""

    pattern: object = field(default_factory=Solid)

    def __post_init__(self):
        if not isinstance(self.pattern, PATTERNS):
            raise EmberError(f"Surface.pattern must be one of {', '.join(p.__name__ for p in PATTERNS)}")

    name = "surface"


@checks.suggest_keywords
@dataclass(frozen=True)
class Tube:
    """A network's segments as shaded tubes of ``radius`` [m] (ropes)."""

    radius: float = 0.02
    color: tuple[float, float, float] = (0.6, 0.45, 0.3)

    def __post_init__(self):
        checks.positive("Tube.radius", self.radius)
        object.__setattr__(self, "color", checks.vec3("Tube.color", self.color))

    name = "tube"


@checks.suggest_keywords
@dataclass(frozen=True)
class Light:
    """The scene's directional light for geometry: ``direction`` points toward the light."""

    direction: tuple[float, float, float] = (0.4, 1.0, 0.6)
    intensity: float = 1.0
    ambient: float = 0.25

    def __post_init__(self):
        object.__setattr__(self, "direction", checks.unit_vec3("light.direction", self.direction))
        checks.non_negative("light.intensity", self.intensity)
        checks.unit_interval("light.ambient", self.ambient)


NETWORK_LOOKS = (Surface, Tube, Hidden)


@checks.suggest_keywords
@dataclass(frozen=True)
class Floor:
    """A ground plane drawn at ``height`` [m], patterned in world units, fading out by ``extent`` [m].

    ``tile`` is the world size [m] of one unit of pattern uv (a Checker's
    square is tile / squares).
    """

    height: float = 0.0
    pattern: object = field(default_factory=lambda: Checker(((0.3, 0.3, 0.32), (0.22, 0.22, 0.24)), (2, 2)))
    tile: float = 2.0
    extent: float = 25.0

    def __post_init__(self):
        checks.finite("floor.height", self.height)
        if not isinstance(self.pattern, PATTERNS):
            raise EmberError(f"Floor.pattern must be one of {', '.join(p.__name__ for p in PATTERNS)}")
        checks.positive("floor.tile", self.tile)
        checks.positive("floor.extent", self.extent)
