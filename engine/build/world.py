"""Scene spec -> pool fields, compiled stages and a :class:`World` to step.

This is the only place that reads a :class:`engine.scene.spec.Scene`. It
allocates the attributes :mod:`engine.build.memory` plans and decides which
stages the kernels contain, so a scene compiles and carries only what it
uses: fireworks get no collider code if they have no colliders, a
single-kind scene has no ``kind`` field, constant colours never become a
per-particle attribute.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import taichi as ti

from engine.build.memory import (
    drawn_constants,
    has_geometry,
    history_length,
    network_topology,
    plan_attributes,
    plan_custom_attributes,
    records_contact,
    trail_count,
)
from engine.build.preflight import check_build
from engine.errors import EmberError
from engine.render.appearance import Appearance, KindLook
from engine.render.bloom import BloomStage
from engine.render.camera import camera_at
from engine.render.depth import DepthLayer
from engine.render.display import LinearFrame
from engine.render.framebuffer import Framebuffer
from engine.render.geometry import GeometryRenderer
from engine.render.geometry import check_scene as check_geometry
from engine.render.particle_light import ParticleLighting
from engine.render.sprites import SpriteRenderer
from engine.render.translucent import TranslucentRenderer
from engine.scene.spec import Scene
from engine.sim import fields
from engine.sim.creation import compile_initializer
from engine.sim.distributions import Constant
from engine.sim.fields import FieldArena
from engine.sim.frame import FramePath, ParticleFrame
from engine.sim.gravitation import GravitationStage, check_integrator
from engine.sim.integrate import DEFAULT_INTEGRATOR, INTEGRATORS
from engine.sim.lifecycle import ChildRule, EmissionEvent, Lifecycle
from engine.sim.motion import FreeMotion, KindMotion
from engine.sim.pool import Counter, ParticlePool
from engine.sim.rng import StreamAllocator
from engine.sim.springs.stage import NetworkEnvironment, NetworkStage
from engine.sim.timing import StageClock


class World:
    """A built scene: the pool, its stages, and the clock.

    Call :meth:`step` to advance one frame and :meth:`render` for the frame's
    image; :meth:`stats` reads the counters. Both run each stage inside
    ``self.clock.stage(name)``: switch ``clock.enabled`` on to time them
    (:class:`engine.sim.timing.StageClock`, ``ember render --profile``).
    """

    def __init__(self, scene: Scene, width: int, height: int, seed: int | None = None,
                 integrator: str = DEFAULT_INTEGRATOR, frame_path: FramePath = FramePath.AUTO,
                 depth_layer: bool = False, attributes: tuple[str, ...] = ()):
        if integrator not in INTEGRATORS:
            raise EmberError(f"unknown integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}")
        arch = ti.lang.impl.current_cfg().arch.name
        check_build(scene, width, height, seed, arch, integrator)
        check_geometry(scene)
        if scene.gravitation is not None:
            check_integrator(integrator)  # before any field is declared
        self.scene = scene
        self.width, self.height = width, height
        self.depth_layer = depth_layer
        self.frame_dt = 1.0 / scene.fps
        #: Frames simulated before the first, unseen (``Scene.preroll``).
        self.preroll_frames = round(scene.preroll * scene.fps)
        self.time = 0.0  # the simulation's [s], pre-roll included
        self.frame = 0  # frames stepped since the first (the pre-roll's not counted)
        # The View of the camera last drawn from, refilled only when the camera moves.
        self._view, self._view_camera = None, None
        self.integrator = INTEGRATORS[integrator]()
        self.clock = StageClock()
        # Every field of this world goes into one memory tree (engine.sim.fields),
        # filled once the tree exists; kernels may run only after that.
        self.arena = FieldArena()
        with self.arena:
            self._allocate(scene, width, height, attributes)
        self.arena.release_with(self)
        # How the particles' lifecycle and motion are launched: decided here, once, for this arch.
        self.particles = ParticleFrame(self.lifecycle, self.free_motion, frame_path, arch)
        self.seed[None] = np.uint32(scene.seed if seed is None else seed)
        self.pool.reset(self.network_stage.node_count if self.network_stage is not None else 0)
        if self.network_stage is not None:
            self.network_stage.place_nodes({scene.kind_index(n.kind): self._initializers[scene.kind_index(n.kind)]
                                       for n in scene.networks})
        self.peak_alive = self.pool.alive_count()  # the lifecycle keeps it up to date from here on

    @property
    def peak_alive(self) -> int:
        """Most particles alive at the end of any frame so far (kept on the device: no read per frame)."""
        return self.pool.counter(Counter.PEAK_ALIVE)

    @peak_alive.setter
    def peak_alive(self, value: int) -> None:
        self.pool.counters[int(Counter.PEAK_ALIVE)] = int(value)

    def _allocate(self, scene: Scene, width: int, height: int, extra: tuple[str, ...]) -> None:
        """Declare every field and compile every stage's functions (no kernel runs here)."""
        attributes = plan_attributes(scene, extra)
        custom = plan_custom_attributes(scene)
        self.pool = ParticlePool(scene.capacity, attributes, trail_count(scene), custom, history_length(scene))
        self.seed = fields.scalar(ti.u32)
        streams = StreamAllocator()
        defaults = {name: Constant((0.0,) * a.dim if a.dim > 1 else 0.0) for name, a in custom.items()}
        initializers = []
        for index, kind in enumerate(scene.kinds):
            missing = {n: d for n, d in defaults.items() if n not in kind.attributes}
            if missing:
                kind = _with_attributes(kind, missing)
            initializers.append(compile_initializer(kind, index, self.pool, streams, self.seed))
        self._initializers = initializers
        # Each collider's function once per world: a mesh or heightfield allocates its grid in it.
        self._colliders = [c.collide_func() for c in scene.all_colliders]
        self.network_stage = self._network_stage()
        self.lifecycle = Lifecycle(self.pool, self.seed, self._events(streams, initializers),
                                   self._rules(streams, initializers))
        network_kinds = scene.network_kinds
        bodies = set(scene.gravitation.kinds) if scene.gravitation else set()
        self.free_motion = FreeMotion(self.pool, [None if k.name in network_kinds | bodies else self._motion(k)
                                         for k in scene.kinds],
                             scene.substeps, scene.dt, scene.bounds.outside_func() if scene.bounds else None)
        self.gravitation = None  # bodies move in their own stage (engine.sim.gravitation)
        if bodies:
            self.gravitation = GravitationStage(self.pool, scene.gravitation,
                                                [(i, self._motion(k)) for i, k in enumerate(scene.kinds)
                                                 if k.name in bodies], self.free_motion, self.integrator.name)
        geometry = has_geometry(scene)
        constants = drawn_constants(scene)
        looks = [KindLook(k.look, color, size) for k, (color, size) in zip(scene.kinds, constants)]
        self.appearance = Appearance(self.pool, looks)
        has_over = any(k.over for k in looks)
        self.framebuffer = Framebuffer(width, height, geometry=geometry, over=has_over)
        self.particle_light = None
        if scene.particle_light is not None:
            self.particle_light = ParticleLighting(scene.particle_light, self.appearance,
                                                   [scene.kind_index(n) for n in scene.particle_light.kinds])
        self.geometry = None
        if geometry:
            offsets = self.network_stage.offsets if self.network_stage is not None else [0]
            self.geometry = GeometryRenderer(self.pool, scene.networks, offsets, scene.light, self.framebuffer,
                                             floor=scene.floor, props=scene.props, kinds=scene.kinds,
                                             constants=constants, particle_light=self.particle_light,
                                             depth_read=any(k.visible for k in looks) or self.depth_layer)
        # Mesh particles are opaque geometry, drawn above; the sprite passes skip them.
        self.sprites = SpriteRenderer(self.pool, self.appearance, self.framebuffer, self.geometry)
        self.translucent = None
        if has_over:
            self.translucent = TranslucentRenderer(self.pool, self.appearance, self.framebuffer, self.geometry,
                                                   keeps_depth=self.depth_layer, light=scene.light)
        self.depth = DepthLayer(self.framebuffer, self.geometry, self.translucent) if self.depth_layer else None
        self.bloom = None
        if scene.bloom is not None:
            self.bloom = BloomStage(scene.bloom, self.framebuffer)
            self.framebuffer.attach_bloom(self.bloom)

    # -- compile --------------------------------------------------------------

    def _network_stage(self) -> NetworkStage | None:
        """The stage of the scene's spring networks, whose nodes take the first slots."""
        scene = self.scene
        topology = network_topology(scene)
        if topology is None:
            return None
        environment = NetworkEnvironment(scene.gravity.acceleration, scene.air,
                                         tuple(self._colliders),
                                         tuple(f.term() for f in scene.forces))
        return NetworkStage(self.pool, topology, environment, substeps=scene.substeps, dt=scene.dt,
                            integrator=self.integrator)

    def _events(self, streams: StreamAllocator, initializers: list) -> list[EmissionEvent]:
        events = []
        for number, emitter in enumerate(self.scene.emitters):
            index = self.scene.kind_index(emitter.kind)
            label = emitter.name or f"{emitter.kind} emitter {number}"
            shape, velocity = emitter.shape.emission_samplers(
                streams, lambda: emitter.velocity.sampler(3, streams, f"{label}.velocity"))
            common = dict(kind_index=index, initialize=initializers[index], sample_shape=shape,
                          sample_velocity=velocity)
            if emitter.rate > 0:
                events.append(EmissionEvent(f"{label}, {emitter.rate:g}/s", rate=emitter.rate,
                                            start=emitter.start, stop=min(emitter.stop, 3.0e38),
                                            stream=streams.take(1), **common))
            for burst in emitter.bursts:
                events.append(EmissionEvent(f"{label}, {burst.count} at {burst.time:g} s",
                                            burst_time=burst.time, burst_count=burst.count,
                                            burst_frame=math.floor(burst.time * self.scene.fps + 1e-6), **common))
        return events

    def _rules(self, streams: StreamAllocator, initializers: list) -> list[list[ChildRule]]:
        counters = iter(self.pool.trail_emitted)
        rules_by_kind = []
        for kind in self.scene.kinds:
            groups = (("death", kind.on_death), ("contact", kind.on_contact), ("age", kind.on_age),
                      ("trail", kind.trails))
            rules_by_kind.append([self._child_rule(kind, trigger, order, rule, streams, initializers, counters)
                                  for trigger, group in groups for order, rule in enumerate(group)])
        return rules_by_kind

    def _child_rule(self, kind, trigger: str, order: int, rule, streams: StreamAllocator, initializers: list,
                    counters) -> ChildRule:
        """The compiled ``rule`` (a Spawn or Trail of ``kind``), the ``order``-th of its ``trigger``.

        Its random streams are taken in a fixed order (velocity; then a trail's positions, or a drawn
        count and a probability where the rule has them), so a scene's draws never move.
        """
        label = f"{kind.name} {trigger}"
        common = {"trigger": trigger, "initialize": initializers[self.scene.kind_index(rule.kind)],
                  "sample_velocity": rule.velocity.sampler(3, streams, f"{label} velocity"),
                  "inherit": rule.inherit, "inherit_color": rule.inherit_color, "size_scale": rule.inherit_size,
                  "inherited": tuple(self.pool.custom[n] for n in rule.inherit_attributes)}
        if trigger == "trail":
            return ChildRule(**common, rate=rule.rate, emitted=next(counters), stream=streams.take(1))
        drawn = rule.fixed_count is None
        extra = {}
        if trigger == "contact":
            extra["contact_mask"] = self.scene.contact_mask(rule)
        elif trigger == "age":
            extra.update(age=rule.age, age_bit=1 << order)
        return ChildRule(**common, count=0 if drawn else rule.fixed_count,
                         sample_count=rule.count.sampler(1, streams, f"{label} count") if drawn else None,
                         probability=rule.probability, stream=streams.take(1) if rule.probability < 1.0 else 0,
                         **extra)

    def _field_terms(self) -> list:
        terms = [self.scene.gravity.term()] if self.scene.gravity.active else []
        return terms + [f.term() for f in self.scene.forces]

    def _motion(self, kind) -> KindMotion:
        scene = self.scene
        accelerations = self._field_terms()
        names = [t.name for t in accelerations]
        drags = []
        if kind.drag is not None and kind.drag.factor(scene.air) > 0:
            drags.append(kind.drag.term(scene.air))
            names.append("drag (explicit while mild, exact sub-step when stiff)")
        names.append(f"integrate: {self.integrator.name}")
        colliders = list(self._colliders) if kind.collides else []
        names += [f"collide: {c.name}" for c in scene.all_colliders] if kind.collides else []
        return KindMotion(kind.name, self.integrator.particle_step_func(accelerations, drags),
                          colliders, kind.die_on_contact, records_contact(kind), names)

    # -- run ------------------------------------------------------------------

    def stages(self) -> list[str]:
        """Every stage the scene's kernels contain, in execution order."""
        names = self.lifecycle.stage_names() + self.free_motion.stage_names()
        if self.network_stage is not None:
            names += self.network_stage.stage_names()
        if self.gravitation is not None:
            names += self.gravitation.stage_names()
        if self.geometry is not None:
            names += self.geometry.stage_names()
        if self.particle_light is not None:
            names += self.particle_light.stage_names()
        names += self.sprites.stage_names()
        if self.translucent is not None:
            names += self.translucent.stage_names()
        if self.bloom is not None:
            names += self.bloom.stage_names()
        return names

    def state(self) -> dict[str, ti.Field]:
        """Every field whose value carries from one frame to the next, by stable name.

        The union of what each simulation stage declares (``pool.position``,
        ``pool.trail_emitted[0]``, ...) and the ``seed``; render stages keep
        nothing between frames and declare nothing. With the clock (``time``,
        ``frame``) this is all a checkpoint holds (:mod:`engine.build.checkpoint`).
        """
        stages = {"pool": self.pool, "lifecycle": self.lifecycle, "solver": self.free_motion,
                  "networks": self.network_stage, "gravitation": self.gravitation}
        fields = {"seed": self.seed}
        for prefix, stage in stages.items():
            if stage is not None:
                fields.update({f"{prefix}.{name}": field for name, field in stage.state_fields().items()})
        return fields

    @property
    def clip_time(self) -> float:
        """The shot's time [s]: ``frame / fps``, from the first frame, pre-roll left out (the camera's time)."""
        return self.frame * self.frame_dt

    def step(self) -> None:
        """Advance one frame: create and destroy, then move through the substeps.

        The first step from the start also simulates the scene's pre-roll,
        ``preroll_frames`` frames that are not counted in :attr:`frame`; the
        simulation's :attr:`time` runs on through them.
        """
        if self.frame == 0 and self.time == 0.0:  # at the start: the pre-roll first
            for tick in range(self.preroll_frames):
                self._advance(tick)
        self._advance(self.frame + self.preroll_frames)
        self.frame += 1

    def _advance(self, tick: int) -> None:
        """Simulate the ``tick``-th frame since the start, pre-roll included, into ``(tick + 1) / fps`` s."""
        next_time = (tick + 1) * self.frame_dt
        clock = self.clock
        self.particles.advance(tick, self.time, next_time, clock)  # the stages "lifecycle" and "motion"
        if self.gravitation is not None:
            with clock.stage("gravitation"):
                self.gravitation.advance(self.time)
        if self.network_stage is not None:
            with clock.stage("networks"):
                self.network_stage.advance(self.time)
        self.time = next_time

    def render(self, camera=None, transparent: bool = False) -> np.ndarray:
        """The current frame as (height, width, 3) uint8 sRGB.

        ``camera`` replaces the scene's (a :class:`Camera`, :class:`Orbit` or
        :class:`CameraPath`, placed at the world's time). With
        ``transparent`` the background is left out: (height, width, 4) uint8,
        straight alpha, for compositing.
        """
        self._draw(camera)
        bottom = self.scene.background
        top = self.scene.background_top or bottom
        self.framebuffer.resolve(ti.math.vec3(*bottom), ti.math.vec3(*top), self.scene.exposure, transparent,
                                 self.clock)
        with self.clock.stage("image to host"):
            return self.framebuffer.to_numpy(transparent)

    def render_linear(self, camera=None, transparent: bool = False, glow: bool = False) -> LinearFrame:
        """The current frame in scene-linear light, before the display transform (for EXR frames).

        As :meth:`render`, but the light is kept as float32, exposure applied
        and premultiplied by alpha (:meth:`Framebuffer.resolve_linear`);
        ``glow``: the bloom as a layer of its own rather than added in. The
        frame's ``depth`` is filled for a world built with ``depth_layer``.
        """
        placed = self._draw(camera)
        depth = self.depth.gather() if self.depth is not None else None
        rgba = np.empty((self.height, self.width, 4), np.float32)
        glow_layer = np.zeros((self.height, self.width, 3), np.float32) if glow and self.bloom is not None else None
        bottom = self.scene.background
        top = self.scene.background_top or bottom
        self.framebuffer.resolve_linear(ti.math.vec3(*bottom), ti.math.vec3(*top), self.scene.exposure,
                                        transparent, rgba, glow_layer, self.clock)
        if glow and glow_layer is None:
            glow_layer = np.zeros((self.height, self.width, 3), np.float32)  # a scene without bloom glows nowhere
        return LinearFrame(rgba=rgba, transparent=transparent, glow=glow_layer, depth=depth, time=self.clip_time,
                           camera=placed, scene=self.scene.name, width=self.width, height=self.height)

    def _draw(self, camera=None):
        """Draw every pass of the current frame into the framebuffer; the camera placed at this time."""
        clock = self.clock
        with clock.stage("camera"):
            placed = camera_at(camera or self.scene.camera, self.clip_time)
            moved = placed != self._view_camera
            if moved:  # refilling the View costs about 0.3 ms: only when the camera moves
                self._view, self._view_camera = placed.view(self.width, self.height, into=self._view), placed
            view = self._view
        if self.particle_light is not None:
            with clock.stage("particle light"):
                self.particle_light.gather()
        if self.geometry is not None:
            self.geometry.draw(view, clock, moved)
        with clock.stage("sprites (additive)"):
            self.sprites.draw(view, self._newest_history_column())
        if self.translucent is not None:
            with clock.stage("translucent (sorted)"):
                self.translucent.draw(view)
        return placed

    def _newest_history_column(self) -> int:
        """The column of the pool's ribbon history that the last frame simulated wrote (0 without one)."""
        if not self.pool.has_history:
            return 0
        ticks = self.frame + self.preroll_frames if self.time > 0.0 else 0
        return (ticks - 1) % self.pool.history_length

    def stats(self) -> dict[str, int]:
        """Live particles now and running totals.

        ``alive`` counts the particles living now; a slot whose particle died in this frame's motion
        is held until the next frame's lifecycle frees it (``pool.alive_count()`` still counts it).
        """
        counters = self.pool.counters.to_numpy()
        return {
            "alive": int(self.pool.live_mask().sum()),
            "peak_alive": self.peak_alive,
            "spawned": int(counters[Counter.SPAWNED]),
            "died": int(counters[Counter.DIED]),
            "dropped": int(counters[Counter.DROPPED]),
            "nonfinite": int(counters[Counter.NONFINITE]),
        }

    def max_spring_stretch(self) -> float:
        """Largest relative extension of any spring now (0 without networks)."""
        return self.network_stage.max_stretch() if self.network_stage is not None else 0.0


def _with_attributes(kind, extra: dict):
    return dataclasses.replace(kind, attributes={**kind.attributes, **extra})


def build(scene: Scene, width: int = 640, height: int = 360, seed: int | None = None,
          integrator: str = DEFAULT_INTEGRATOR, frame_path: FramePath = FramePath.AUTO,
          depth_layer: bool = False, attributes: tuple[str, ...] = ()) -> World:
    """Allocate and compile ``scene`` for images of ``width`` × ``height``; ``ti.init`` first.

    ``frame_path`` forces how the particles' frame is launched (:class:`engine.sim.frame.FramePath`;
    the default picks by backend and pool size); every path gives the same frames.
    ``depth_layer``: keep each pixel's view depth for :meth:`World.render_linear` (EXR's ``Z``).
    ``attributes`` names built-in attributes (:data:`engine.sim.pool.CATALOG`) to allocate even
    where the scene needs none: a reader of the pool's state such as the USD cache asks for
    ``serial``. Neither changes any frame.
    """
    return World(scene, width, height, seed, integrator, frame_path, depth_layer, attributes)
