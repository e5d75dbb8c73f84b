"""The scene as data: typed, frozen, validated specs with units.

An effect module returns a :class:`Scene`. Nothing here touches Taichi
fields; :func:`engine.build.world.build` turns a scene into fields and kernels once,
and stepping never reads the spec again.

Creation rules follow the seed: every attribute of a new particle comes from
a distribution ("mean and variance, or min and max"), an emitter shape says
where particles appear, and particles are born by rate, by bursts, when a
parent dies or touches a collider (spawn rules), or from moving parents
(trails). Destruction is by lifespan, by contact, or by leaving a kill box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from engine import checks
from engine.errors import EmberError
from engine.render.bloom import Bloom
from engine.render.camera import CAMERAS, Camera
from engine.render.looks import LOOKS, NETWORK_LOOKS, Floor, Light, Mesh, Ribbon, Sprite, Surface, Tube, check_look
from engine.render.particle_light import ParticleLight
from engine.render.props import PROPS
from engine.sim.collide import COLLIDERS, KillBox
from engine.sim.distributions import DISTRIBUTIONS, Constant, as_distribution, check_lowest
from engine.sim.emit.orbit import OrbitingDisk
from engine.sim.emit.shapes import Disk, MeshSurface, Point, Points, Segment, Sphere
from engine.sim.forces import FORCE_FIELDS, Air, Drag, Gravitation, Gravity
from engine.sim.pool import CATALOG, CONTACT_BITS
from engine.sim.springs.network import SpringNetwork

SHAPES = (Point, Points, Segment, Disk, Sphere, MeshSurface, OrbitingDisk)
RESERVED_ATTRIBUTES = set(CATALOG) | {"state", "free_stack"}

#: Largest count the kernels index with 32-bit integers (capacity, burst and spawn counts).
MAX_COUNT = 2**31 - 1
#: Largest emission rate [1/s]: per-frame counts are floor(rate · t) in float32.
MAX_RATE = 1.0e7
#: Shortest integration step [s] that float32 time still resolves over a long render.
MIN_DT = 1.0e-7
#: Age rules a kind may have: each is one bit of the pool's ``age_events`` (u8).
MAX_AGE_RULES = 8
#: Longest pre-roll [s]: every second of it is simulated before the first frame, and float32 time
#: keeps its resolution (an ulp of 600 s is 61 µs, a sixteenth of a 1 kHz substep).
MAX_PREROLL = 600.0


def _name(owner: str, value: str) -> str:
    if not isinstance(value, str) or not value.isidentifier():
        raise EmberError(f"{owner} name must be an identifier, got {value!r}")
    return value


@checks.suggest_keywords
@dataclass(frozen=True)
class Burst:
    """``count`` particles at once at ``time`` [s]."""

    time: float
    count: int

    def __post_init__(self):
        checks.non_negative("burst.time", self.time)
        checks.count("burst.count", self.count, maximum=MAX_COUNT)


def _check_inheritance(owner: str, rule) -> None:
    """The parent's attributes a spawn or trail rule copies into its children."""
    checks.boolean(f"{owner}.inherit_color", rule.inherit_color)
    if rule.inherit_size is not None:
        checks.non_negative(f"{owner}.inherit_size", rule.inherit_size)
    object.__setattr__(rule, "inherit_attributes",
                       checks.names(f"{owner}.inherit_attributes", rule.inherit_attributes, "attribute"))


@checks.suggest_keywords
@dataclass(frozen=True)
class Spawn:
    """Children born where a parent dies or touches a collider (fireworks, splashes).

    A child starts at the parent's position with ``inherit`` times its
    velocity plus a draw from ``velocity`` [m/s].

    Attributes:
        count: children per parent: a whole number, or a distribution drawn
            once per parent and rounded down (``Uniform(2, 7)``: 2 to 6).
        probability: the share of parents the rule fires for, each decided
            by a draw of its own (0.3: about three parents in ten).
        inherit_color: the children take the parent's colour instead of
            drawing their own.
        inherit_size: the children's size is the parent's times this
            (``None``: they draw their own).
        inherit_attributes: names of the scene's own attributes
            (``ParticleKind.attributes``) copied from the parent.
        colliders: in ``on_contact``, the names of the colliders whose touch
            fires the rule (``("floor",)``); empty: any collider's.
        age: in ``on_age``, the parent's age [s] at which the rule fires,
            once, while the parent lives.
    """

    kind: str
    count: object
    velocity: object = (0.0, 0.0, 0.0)
    inherit: float = 1.0
    probability: float = 1.0
    inherit_color: bool = False
    inherit_size: float | None = None
    inherit_attributes: tuple[str, ...] = ()
    colliders: tuple[str, ...] = ()
    age: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "_made_at", checks.made_in_effect())  # for messages; not a field
        if isinstance(self.count, DISTRIBUTIONS):
            as_distribution("spawn.count", self.count, 1)
            check_lowest("spawn.count", self.count, 0.0, strict=False)
        else:
            checks.count("spawn.count", self.count, maximum=MAX_COUNT)
        object.__setattr__(self, "velocity", as_distribution("spawn.velocity", self.velocity, 3))
        checks.finite("spawn.inherit", self.inherit)
        checks.unit_interval("spawn.probability", self.probability)
        _check_inheritance("spawn", self)
        object.__setattr__(self, "colliders", checks.names("spawn.colliders", self.colliders, "collider"))
        if self.age is not None:
            checks.non_negative("spawn.age", self.age)

    @property
    def fixed_count(self) -> int | None:
        """The count when it is a whole number, ``None`` when it is drawn per parent."""
        return None if isinstance(self.count, DISTRIBUTIONS) else self.count


@checks.suggest_keywords
@dataclass(frozen=True)
class Trail:
    """An emitter riding on each living parent: ``rate`` children per second each.

    Children appear along the parent's path over the last frame, with
    ``inherit`` times its velocity plus a draw from ``velocity`` [m/s];
    ``inherit_color``, ``inherit_size`` and ``inherit_attributes`` copy the
    parent's, as for :class:`Spawn`.
    """

    kind: str
    rate: float
    velocity: object = (0.0, 0.0, 0.0)
    inherit: float = 0.0
    inherit_color: bool = False
    inherit_size: float | None = None
    inherit_attributes: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "_made_at", checks.made_in_effect())  # for messages; not a field
        if checks.positive("trail.rate", self.rate) > MAX_RATE:
            raise EmberError(f"trail.rate must be at most {MAX_RATE:g}/s, got {self.rate:g}")
        object.__setattr__(self, "velocity", as_distribution("trail.velocity", self.velocity, 3))
        checks.finite("trail.inherit", self.inherit)
        _check_inheritance("trail", self)


@checks.suggest_keywords
@dataclass(frozen=True)
class Emitter:
    """A source of new particles of one ``kind``.

    Attributes:
        shape: where they appear (see :mod:`engine.sim.emit.shapes`).
        velocity: their initial velocity distribution [m/s].
        rate: particles per second, between ``start`` and ``stop`` [s]; the
            running total is floor(rate x time emitting), so fractions
            carry over and nothing drifts.
        bursts: extra particles at given times.
    """

    kind: str
    shape: object = field(default_factory=Point)
    velocity: object = (0.0, 0.0, 0.0)
    rate: float = 0.0
    start: float = 0.0
    stop: float = math.inf
    bursts: tuple[Burst, ...] = ()
    name: str = ""

    def __post_init__(self):
        object.__setattr__(self, "_made_at", checks.made_in_effect())  # for messages; not a field
        if not isinstance(self.shape, SHAPES):
            names = ", ".join(s.__name__ for s in SHAPES)
            raise EmberError(f"emitter shape must be one of {names}, got {self.shape!r}")
        object.__setattr__(self, "velocity", as_distribution("emitter.velocity", self.velocity, 3))
        if checks.non_negative("emitter.rate", self.rate) > MAX_RATE:
            raise EmberError(f"emitter.rate must be at most {MAX_RATE:g}/s, got {self.rate:g}")
        checks.non_negative("emitter.start", self.start)
        if not (self.stop == math.inf or checks.finite("emitter.stop", self.stop) >= self.start):
            raise EmberError(f"emitter.stop must not be before emitter.start, got {self.stop:g} < {self.start:g}")
        object.__setattr__(self, "bursts", tuple(self.bursts))
        for burst in self.bursts:
            if not isinstance(burst, Burst):
                raise EmberError(f"emitter.bursts must hold Burst values, got {burst!r}")
        if self.rate == 0 and not self.bursts:
            raise EmberError(f"emitter of {self.kind!r} has neither a rate nor bursts")

    @property
    def event_count(self) -> int:
        """Emission events the lifecycle runs for it: one for its rate, if any, and one per burst."""
        return int(self.rate > 0) + len(self.bursts)


@checks.suggest_keywords(elsewhere=(("look", LOOKS),))
@dataclass(frozen=True)
class ParticleKind:
    """One kind of particle: its creation rule, physics and look.

    Attributes:
        name: referenced by emitters and spawn rules.
        lifespan: seconds until it dies (``None``: it lives until killed).
        mass: kg.
        color: linear RGB, may exceed 1 (HDR).
        size: sprite radius, m.
        drag: aerodynamic drag (``None``: none).
        collides: whether the scene's colliders act on it.
        die_on_contact: it dies when it touches a collider.
        on_death, on_contact: spawn rules run when it expires / touches
            (a contact rule may name its colliders).
        on_age: spawn rules each run once, when it reaches the rule's ``age``
            (at most :data:`MAX_AGE_RULES` a kind).
        trails: emitters riding on it.
        look: how it is drawn (:mod:`engine.render.looks`).
        rotation: initial orientation for rendering, rad (``None``: not kept).
        spin: angular speed of that orientation, rad/s (``None``: none); the
            drawn angle is rotation + spin · age.
        spin_axis: for a :class:`~engine.render.looks.Mesh` look, the axis that
            angle turns about, a 3-vector distribution normalised when drawn
            (``None``: uniformly random on the sphere, ``Directional(OnSphere())``,
            so every piece tumbles its own way).
        attributes: extra named per-particle attributes and their initial
            distributions (a number or three numbers each).
    """

    name: str
    lifespan: object = None
    mass: object = 1.0
    color: object = (1.0, 1.0, 1.0)
    size: object = 0.05
    drag: Drag | None = None
    collides: bool = True
    die_on_contact: bool = False
    on_death: tuple[Spawn, ...] = ()
    on_contact: tuple[Spawn, ...] = ()
    on_age: tuple[Spawn, ...] = ()
    trails: tuple[Trail, ...] = ()
    look: object = field(default_factory=Sprite)
    rotation: object = None
    spin: object = None
    spin_axis: object = None
    attributes: dict = field(default_factory=dict)

    def __post_init__(self):
        _name("particle kind", self.name)
        if self.lifespan is not None:
            object.__setattr__(self, "lifespan", as_distribution(f"{self.name}.lifespan", self.lifespan, 1))
        object.__setattr__(self, "mass", as_distribution(f"{self.name}.mass", self.mass, 1))
        object.__setattr__(self, "color", as_distribution(f"{self.name}.color", self.color, 3))
        object.__setattr__(self, "size", as_distribution(f"{self.name}.size", self.size, 1))
        check_lowest(f"{self.name}.mass", self.mass, 0.0, strict=True)
        check_lowest(f"{self.name}.size", self.size, 0.0, strict=False)
        if self.lifespan is not None:
            check_lowest(f"{self.name}.lifespan", self.lifespan, 0.0, strict=False)
        checks.boolean(f"{self.name}.collides", self.collides)
        checks.boolean(f"{self.name}.die_on_contact", self.die_on_contact)
        if self.drag is not None and not isinstance(self.drag, Drag):
            raise EmberError(f"{self.name}.drag must be a Drag, got {self.drag!r}")
        for label in ("on_death", "on_contact", "on_age", "trails"):
            object.__setattr__(self, label, tuple(getattr(self, label)))
        for label in ("on_death", "on_contact", "on_age"):
            for rule in getattr(self, label):
                if not isinstance(rule, Spawn):
                    raise EmberError(f"{self.name}.{label} holds Spawn rules, got {rule!r}")
                if (rule.age is not None) != (label == "on_age"):
                    raise EmberError(f"{self.name}.{label}: " + ("a rule in on_age needs its age=" if
                                     label == "on_age" else "age= belongs to the rules in on_age"))
                if rule.colliders and label != "on_contact":
                    raise EmberError(f"{self.name}.{label}: colliders= belongs to the rules in on_contact")
        if len(self.on_age) > MAX_AGE_RULES:
            raise EmberError(f"{self.name}.on_age holds at most {MAX_AGE_RULES} rules, got {len(self.on_age)}")
        check_look(f"{self.name}.look", self.look)
        if self.lifespan is None:  # a life fraction needs a life: without one these would silently do nothing
            over_life = [n for n in ("color_over_life", "opacity_over_life", "size_over_life")
                         if getattr(self.look, n, None) is not None and getattr(self.look, n).varies
                         and getattr(self.look, n).over == "life"]
            over_life += [n for n in ("flash", "shrink") if getattr(self.look, n, 0.0) > 0.0]
            if over_life:
                raise EmberError(f"{self.name}.look.{over_life[0]} runs over the particle's life, but "
                                 f"{self.name} has no lifespan: give it one, e.g. lifespan=2.0 or Uniform(1.5, 2.5)")
        if self.rotation is not None:
            object.__setattr__(self, "rotation", as_distribution(f"{self.name}.rotation", self.rotation, 1))
        if self.spin is not None:
            object.__setattr__(self, "spin", as_distribution(f"{self.name}.spin", self.spin, 1))
        if self.spin_axis is not None:
            if not isinstance(self.look, Mesh):
                raise EmberError(f"{self.name}.spin_axis turns a Mesh look; {self.name}.look is "
                                 f"{type(self.look).__name__}")
            axis = as_distribution(f"{self.name}.spin_axis", self.spin_axis, 3)
            if isinstance(axis, Constant) and not any(axis.value):
                raise EmberError(f"{self.name}.spin_axis must not be (0, 0, 0)")
            object.__setattr__(self, "spin_axis", axis)
        extra = {}
        for key, value in dict(self.attributes).items():
            _name("attribute", key)
            if key in RESERVED_ATTRIBUTES:
                raise EmberError(f"{self.name}.attributes.{key} clashes with a built-in attribute")
            extra[key] = value if isinstance(value, DISTRIBUTIONS) else Constant(value)
        object.__setattr__(self, "attributes", extra)

    @property
    def tumbles(self) -> bool:
        """It draws a mesh with an orientation, so it needs a rotation axis."""
        return isinstance(self.look, Mesh) and (self.rotation is not None or self.spin is not None)

    @property
    def spawn_rules(self) -> tuple:
        """Every rule that creates children from this kind."""
        return self.on_death + self.on_contact + self.on_age + self.trails


@checks.suggest_keywords
@dataclass(frozen=True)
class Scene:
    """A complete effect: particle kinds, emitters, forces, colliders and camera.

    Attributes:
        capacity: the pool's fixed number of slots.
        fps: frames per second of the output; substeps per frame give dt =
            1 / (fps · substeps) [s].
        duration: default length [s]; ``ember render`` renders
            ``round(duration · fps)`` frames unless told otherwise.
        preroll: simulated before the first frame and not rendered [s]
            (``round(preroll · fps)`` frames), so the shot opens on an effect
            already under way; the camera's time starts at the first frame.
        forces: force fields acting on every particle and node (:class:`Attractor`,
            :class:`Vortex`, :class:`CurlNoise`, ...).
        gravitation: mutual attraction of the particles of some kinds
            (:class:`Gravitation`), ``None`` for none.
        networks: spring networks (cloth, ropes, soft solids); their nodes are
            particles of their kind, placed at the start and never released.
        bounds: particles leaving this box die.
        background: linear RGB behind the particles (at the bottom of the
            frame when ``background_top`` makes it a vertical gradient).
        exposure: multiplies the light before tone mapping.
        light: the directional light that shades geometry.
        floor: a ground drawn under the scene (drawing only: collisions come
            from ``colliders``).
        props: solid shapes drawn in the scene (:mod:`engine.render.props`:
            :class:`Ball`, :class:`Box`, :class:`Heightfield`,
            :class:`MeshProp`); one made with ``collide=`` is a collider too,
            after ``colliders`` in :attr:`all_colliders`.
        particle_light: the light some kinds' particles cast on the floor, the props and the
            balls (:class:`ParticleLight`), ``None`` for none.
        camera: a still :class:`Camera`, an :class:`Orbit` or a :class:`CameraPath`.
        bloom: a glow around the brightest light (:class:`Bloom`), or ``None``.
    """

    name: str
    description: str
    kinds: tuple[ParticleKind, ...]
    emitters: tuple[Emitter, ...]
    capacity: int = 100_000
    gravity: object = field(default_factory=Gravity)
    air: Air = field(default_factory=Air)
    colliders: tuple = ()
    forces: tuple = ()
    gravitation: Gravitation | None = None
    networks: tuple = ()
    bounds: KillBox | None = None
    fps: float = 30.0
    substeps: int = 4
    duration: float = 5.0
    preroll: float = 0.0
    camera: Camera = field(default_factory=Camera)
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    background_top: tuple[float, float, float] | None = None
    exposure: float = 1.0
    light: Light = field(default_factory=Light)
    floor: Floor | None = None
    props: tuple = ()
    particle_light: ParticleLight | None = None
    bloom: Bloom | None = None
    seed: int = 0

    def __post_init__(self):
        _name("scene", self.name)
        checks.count("capacity", self.capacity, minimum=1, maximum=MAX_COUNT)
        checks.positive("fps", self.fps)
        checks.count("substeps", self.substeps, minimum=1)
        if self.dt < MIN_DT:
            raise EmberError(f"dt = 1 / (fps · substeps) must be at least {MIN_DT:g} s, got {self.dt:.3g} s")
        checks.positive("duration", self.duration)
        if checks.non_negative("preroll", self.preroll) > MAX_PREROLL:
            raise EmberError(f"preroll must be at most {MAX_PREROLL:g} s, got {self.preroll:g} s")
        checks.positive("exposure", self.exposure)
        checks.count("seed", self.seed, maximum=checks.MAX_SEED)
        if not isinstance(self.gravity, Gravity):
            object.__setattr__(self, "gravity", Gravity(self.gravity))
        if not isinstance(self.camera, CAMERAS):
            raise EmberError(f"camera must be a Camera, Orbit or CameraPath, got {self.camera!r}")
        if self.bloom is not None and not isinstance(self.bloom, Bloom):
            raise EmberError(f"bloom must be a Bloom or None, got {self.bloom!r}")
        object.__setattr__(self, "background", checks.vec3("background", self.background))
        if self.background_top is not None:
            object.__setattr__(self, "background_top", checks.vec3("background_top", self.background_top))
        for label in ("kinds", "emitters", "colliders", "forces", "networks", "props"):
            object.__setattr__(self, label, tuple(getattr(self, label)))
        for prop in self.props:
            if not isinstance(prop, PROPS):
                raise EmberError(f"props must be one of {', '.join(c.__name__ for c in PROPS)}, got {prop!r}")
        names = [k.name for k in self.kinds]
        if not names:
            raise EmberError(f"scene {self.name!r} has no particle kinds")
        if len(set(names)) != len(names):
            raise EmberError(f"scene {self.name!r} names a particle kind twice")
        for index, emitter in enumerate(self.emitters):
            self._check_kind(f"emitters.{emitter.name or index}", emitter.kind, emitter)  # as --set names it
        own_attributes = {name for k in self.kinds for name in k.attributes}
        for kind in self.kinds:
            for rule in kind.spawn_rules:
                self._check_kind(f"{kind.name} spawn rule", rule.kind, rule)
                for name in getattr(rule, "colliders", ()):
                    self._check_contact_collider(kind.name, name)
                for name in rule.inherit_attributes:
                    if name not in own_attributes:
                        raise EmberError(f"{kind.name} spawn rule inherits unknown attribute {name!r}"
                                         f"{checks.did_you_mean(name, own_attributes) or ';'} the scene's own "
                                         f"attributes: {', '.join(sorted(own_attributes)) or 'none'}")
        self._check_networks()
        for force in self.forces:
            if not isinstance(force, FORCE_FIELDS):
                raise EmberError(f"forces must be one of {', '.join(f.__name__ for f in FORCE_FIELDS)}, got {force!r}")
        self._check_gravitation()
        self._check_particle_light()
        for collider in self.colliders:
            if not isinstance(collider, COLLIDERS):
                raise EmberError(f"colliders must be one of {', '.join(c.__name__ for c in COLLIDERS)}, "
                                 f"got {collider!r}")

    def _check_networks(self) -> None:
        network_kinds = set()
        for network in self.networks:
            if not isinstance(network, SpringNetwork):
                raise EmberError(f"networks must hold SpringNetwork values, got {type(network).__name__}")
            self._check_kind(f"network {network.name!r}", network.kind)
            network_kinds.add(network.kind)
            if network.look is None:
                object.__setattr__(network, "look", Surface() if len(network.triangles) else Tube())
            if not isinstance(network.look, NETWORK_LOOKS):
                raise EmberError(f"network {network.name!r} look must be Surface, Tube or Hidden")
        for kind in self.kinds:
            if kind.name in network_kinds and kind.lifespan is not None:
                raise EmberError(f"particle kind {kind.name!r} belongs to a spring network and cannot have a lifespan")
            if kind.name in network_kinds and isinstance(kind.look, Ribbon):
                raise EmberError(f"particle kind {kind.name!r} belongs to a spring network, whose nodes keep no "
                                 f"history for a Ribbon; draw the network with Tube, or its nodes otherwise")
        sources = [e.kind for e in self.emitters] + [r.kind for k in self.kinds for r in k.spawn_rules]
        for name in sources:
            if name in network_kinds:
                raise EmberError(f"particle kind {name!r} belongs to a spring network; emit another kind instead")
        nodes = sum(n.node_count for n in self.networks)
        if nodes > self.capacity:
            raise EmberError(f"the networks have {nodes} nodes but capacity is {self.capacity}")

    def _check_gravitation(self) -> None:
        if self.gravitation is None:
            return
        if not isinstance(self.gravitation, Gravitation):
            raise EmberError(f"gravitation must be a Gravitation, got {self.gravitation!r}")
        for name in self.gravitation.kinds:
            self._check_kind("gravitation", name)
            if name in self.network_kinds:
                raise EmberError(f"particle kind {name!r} belongs to a spring network and cannot gravitate")
            if isinstance(self.kinds[self.kind_index(name)].look, Ribbon):
                raise EmberError(f"particle kind {name!r} gravitates, and its bodies keep no history for a "
                                 f"Ribbon; give it a Streak or a Sprite")

    def _check_particle_light(self) -> None:
        if self.particle_light is None:
            return
        if not isinstance(self.particle_light, ParticleLight):
            raise EmberError(f"particle_light must be a ParticleLight or None, got {self.particle_light!r}")
        for name in self.particle_light.kinds:
            self._check_kind("particle_light", name)
        if self.floor is None and not self.props:
            raise EmberError("particle_light lights the floor and the props, and the scene has neither")

    @property
    def network_kinds(self) -> set[str]:
        """Names of the kinds whose particles are spring-network nodes."""
        return {n.kind for n in self.networks}

    @property
    def all_colliders(self) -> tuple:
        """What particles and nodes collide with: :attr:`colliders`, then each prop made with ``collide=``."""
        return self.colliders + tuple(p.collider() for p in self.props if p.collides)

    def _check_contact_collider(self, owner: str, name: str) -> None:
        names = [c.name for c in self.all_colliders]
        if name not in names and name in {p.name for p in self.props}:
            raise EmberError(f"{owner} contact rule names {name!r}: {name!r} is a prop that does not collide; "
                             f"give it collide=True")
        if name not in names:
            raise EmberError(f"{owner} contact rule names unknown collider {name!r}"
                             f"{checks.did_you_mean(name, names) or ';'} colliders: {', '.join(names) or 'none'}")
        if names.index(name) >= CONTACT_BITS - 1:
            raise EmberError(f"{owner} contact rule names collider {name!r}, number {names.index(name) + 1}: a "
                             f"contact rule tells apart the first {CONTACT_BITS - 1} colliders only")

    def contact_mask(self, rule) -> int:
        """The bits of the ``contact`` attribute that fire contact ``rule`` (every bit: no filter)."""
        if not rule.colliders:
            return (1 << CONTACT_BITS) - 1
        return sum(1 << k for k, c in enumerate(self.all_colliders) if c.name in rule.colliders)

    def _check_kind(self, owner: str, name: str, spec=None) -> None:
        """Raise unless ``name`` is one of the kinds; ``spec`` (an emitter or rule) says where it was made."""
        known = [k.name for k in self.kinds]
        if name not in known:
            nearest = checks.did_you_mean(name, known) or ";"
            where = getattr(spec, "_made_at", "")
            raise EmberError(f"{owner}{f' ({where})' if where else ''} refers to unknown particle kind {name!r}"
                             f"{nearest} known: {', '.join(known)}")

    def kind_index(self, name: str) -> int:
        """Position of the kind called ``name`` in :attr:`kinds`."""
        return [k.name for k in self.kinds].index(name)

    @property
    def dt(self) -> float:
        """The integration step [s]."""
        return 1.0 / (self.fps * self.substeps)
