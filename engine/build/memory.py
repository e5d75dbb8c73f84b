"""What a scene allocates, decided before anything is: the attribute plan and the memory estimate.

:func:`plan_attributes` chooses the pool's attributes, and the World
allocates exactly those. :func:`estimate_bytes` sums the layouts the stages
allocate from (each stage's ``layout`` or ``slot_layout``, lists of
:class:`engine.sim.fields.FieldSpec` and shape), so the estimate counts the
same fields, of the same dtypes, as the build; a network solver's scratch is
the bytes per node and per spring it declares. Left out are the tables whose
size the scene's data fixes rather than its capacity or image size: curve
tables, sprite images, meshes, emitter surfaces, and the networks' drawing
and self-collision lists.
"""

from __future__ import annotations

from engine.errors import EmberError
from engine.render.appearance import KindLook
from engine.render.bloom import BloomStage
from engine.render.framebuffer import Framebuffer
from engine.render.geometry import GeometryRenderer
from engine.render.instances import MeshInstances
from engine.render.looks import Hidden, Mesh, Ribbon, Sprite, Streak
from engine.render.self_shadow import SelfShadowing
from engine.render.translucent import TranslucentRenderer
from engine.scene.spec import Scene
from engine.sim.creation import constant_or_none
from engine.sim.fields import layout_bytes
from engine.sim.gravitation import GravitationStage
from engine.sim.integrate import INTEGRATORS
from engine.sim.lifecycle import Lifecycle
from engine.sim.pool import CATALOG, Attribute, ParticlePool
from engine.sim.springs.stage import NetworkStage
from engine.sim.springs.topology import NetworkTopology


def drawn_constants(scene: Scene) -> list[tuple]:
    """Per kind, the colour and the size all its particles are drawn with, or ``None`` for each where
    every particle has its own: drawn per particle, or taken from a parent (``Spawn(inherit_color=True)``)."""
    rules = [rule for k in scene.kinds for rule in k.spawn_rules]
    takes_color = {r.kind for r in rules if r.inherit_color}
    takes_size = {r.kind for r in rules if r.inherit_size is not None}
    return [(None if k.name in takes_color else constant_or_none(k.color),
             None if k.name in takes_size else constant_or_none(k.size)) for k in scene.kinds]


def plan_attributes(scene: Scene, extra: tuple[str, ...] = ()) -> dict[str, Attribute]:
    """The built-in attributes this scene needs, each with why, and the :data:`CATALOG` names in ``extra``
    that something reading the pool needs even where the scene does not (the USD cache: ``serial``)."""
    kinds = scene.kinds
    visible = [k for k in kinds if not isinstance(k.look, Hidden)]
    needed = ["position", "velocity", "mass"]
    if len(kinds) > 1:
        needed.append("kind")
    if any(k.lifespan is not None or k.trails or k.spin is not None or k.on_age or _keyed_on_age(k)
           for k in kinds):  # trails, spin, age rules and curves over the age go by age
        needed += ["age", "lifespan"]
    painted = [k for k in visible if not isinstance(k.look, Mesh) or k.look.uses_particle_color]
    constants = dict(zip((k.name for k in kinds), drawn_constants(scene)))
    rules = [rule for k in kinds for rule in k.spawn_rules]
    # A parent passes on its own colour or size, so an inheriting rule needs the attribute kept.
    if any(constants[k.name][0] is None for k in painted) or any(r.inherit_color for r in rules):
        needed.append("color")
    if any(isinstance(k.look, (Sprite, Streak, Ribbon, Mesh)) and constants[k.name][1] is None for k in visible) \
            or any(r.inherit_size is not None for r in rules):
        needed.append("size")
    if any(k.rotation is not None or k.spin is not None for k in kinds):
        needed.append("rotation")
    if any(k.spin is not None for k in kinds):
        needed.append("spin")
    if any(k.tumbles and constant_or_none(k.spin_axis) is None for k in kinds):  # None: random per piece
        needed.append("spin_axis")
    if any(k.trails or isinstance(k.look, Streak) for k in kinds):
        needed.append("previous_position")
    if any(k.spawn_rules for k in kinds):
        needed.append("serial")
    if any(records_contact(k) for k in kinds):
        needed.append("contact")
    if any(k.on_age for k in kinds):
        needed.append("age_events")
    needed += [name for name in extra if name not in needed]
    return {name: CATALOG[name] for name in needed}


def _keyed_on_age(kind) -> bool:
    """Whether a curve of the kind's look is keyed on its age in seconds, or a noise of it runs with its age."""
    return any(getattr(getattr(kind.look, label, None), "over", None) == "age"
               for label in ("color_over_life", "opacity_over_life", "size_over_life")) \
        or any(getattr(kind.look, label, None) is not None for label in ("opacity_noise", "size_noise"))


def records_contact(kind) -> bool:
    """Whether a kind's particles keep which colliders they touched: to spawn on contact while they
    live, or to tell the colliders of a filtered contact rule apart when they die of it."""
    return bool(kind.on_contact) and (not kind.die_on_contact or any(r.colliders for r in kind.on_contact))


def plan_custom_attributes(scene: Scene) -> dict[str, Attribute]:
    """The scene's own attributes, float32 with the dimension of their distribution."""
    custom: dict[str, Attribute] = {}
    for kind in scene.kinds:
        for name, dist in kind.attributes.items():
            attribute = Attribute(dist.dim, float, "", f"custom, declared by {kind.name}")
            if name in custom and custom[name].dim != attribute.dim:
                raise EmberError(f"attribute {name!r} is declared with different sizes by two kinds")
            custom.setdefault(name, attribute)
    return custom


def history_length(scene: Scene) -> int:
    """Frames of positions the pool keeps per slot: the longest ribbon's (0 without ribbons)."""
    return max((k.look.length for k in scene.kinds if isinstance(k.look, Ribbon)), default=0)


def trail_count(scene: Scene) -> int:
    """Trail rules over every kind: the pool keeps one emitted-children count per rule."""
    return sum(len(k.trails) for k in scene.kinds)


def network_topology(scene: Scene) -> NetworkTopology | None:
    """The scene's spring networks joined as the network stage takes them (``None`` without networks)."""
    if not scene.networks:
        return None
    indices = [scene.kind_index(n.kind) for n in scene.networks]
    kinds = [scene.kinds[k] for k in indices]
    drags = None
    if any(k.drag is not None for k in kinds):
        drags = [k.drag.factor(scene.air) if k.drag else 0.0 for k in kinds]
    return NetworkTopology.from_networks(scene.networks, indices, [k.collides for k in kinds], drags)


def has_geometry(scene: Scene) -> bool:
    """Whether anything opaque is drawn (floor, props, network surfaces, mesh particles)."""
    return (scene.floor is not None or bool(scene.props)
            or any(not isinstance(n.look, Hidden) for n in scene.networks)
            or any(isinstance(k.look, Mesh) for k in scene.kinds))


def has_translucent(scene: Scene) -> bool:
    """Whether any kind is drawn by the sorted translucent pass (as the renderer decides: :class:`KindLook`)."""
    return any(KindLook(k.look, None, None).over for k in scene.kinds)


def has_reducible(scene: Scene) -> bool:
    """Whether some translucent kind may be drawn at reduced resolution (:attr:`KindLook.reducible`)."""
    return any(KindLook(k.look, None, None).over and KindLook(k.look, None, None).reducible for k in scene.kinds)


def estimate_bytes(scene: Scene, width: int, height: int, integrator: str | None = None) -> int:
    """Device memory [bytes] the scene's fields will take at ``width`` × ``height`` px, before allocating them.

    ``integrator``: the name it will be built with; ``None`` counts the network
    scratch of the integrator that needs the most.
    """
    capacity = scene.capacity
    total = ParticlePool.planned_bytes(capacity, plan_attributes(scene), trail_count(scene),
                                       plan_custom_attributes(scene), history_length(scene))
    events = sum(e.event_count for e in scene.emitters)
    total += layout_bytes(Lifecycle.layout(capacity, events, any(k.spawn_rules for k in scene.kinds)))
    if scene.gravitation is not None:
        total += layout_bytes(GravitationStage.layout(capacity, scene.gravitation))
    total += layout_bytes(MeshInstances.slot_layout(capacity, any(k.tumbles for k in scene.kinds)))
    for collider in scene.all_colliders:  # a mesh's distance grid, a heightfield's heights
        total += layout_bytes(collider.layout())
    topology = network_topology(scene)
    if topology is not None:
        total += layout_bytes(NetworkStage.layout(topology, scene.air))
        total += _network_scratch_bytes(topology, integrator)
    return total + _image_bytes(scene, width, height)


def _network_scratch_bytes(topology: NetworkTopology, integrator: str | None) -> int:
    """The scratch the network solver of ``integrator`` declares for ``topology`` (the largest
    of any integrator's when it is ``None``)."""
    solvers = [INTEGRATORS[name].network_solver for name in ([integrator] if integrator else INTEGRATORS)]
    return max(s.scratch_bytes(topology.node_count, topology.spring_count) for s in solvers)


def _image_bytes(scene: Scene, width: int, height: int) -> int:
    """Bytes of the framebuffer and of every pass that keeps per-pixel or per-tile fields."""
    geometry, over = has_geometry(scene), has_translucent(scene)
    total = layout_bytes(Framebuffer.layout(width, height, geometry, over))
    if geometry:
        still, static = scene.floor is not None or bool(scene.props), bool(scene.props)
        total += layout_bytes(GeometryRenderer.sample_layout(width, height, still=still, static=static))
    if over:
        total += layout_bytes(TranslucentRenderer.layout(scene.capacity, width, height, has_reducible(scene)))
        if any(KindLook(k.look, None, None).self_shadows for k in scene.kinds):
            total += layout_bytes(SelfShadowing.layout(scene.capacity))
    if scene.bloom is not None:
        total += layout_bytes(BloomStage.layout(scene.bloom, width, height))
    if scene.particle_light is not None:
        total += layout_bytes(scene.particle_light.layout())
    return total
