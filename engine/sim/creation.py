"""Creation rules compiled: write a new particle's attributes into its slot.

For each particle kind, :func:`compile_initializer` draws every attribute
the pool holds from the kind's distributions, using streams reserved for that
kind, so a particle's values depend only on (seed, serial, event key).
"""


import taichi as ti

from engine.sim.distributions import Constant, Directional, OnSphere
from engine.sim.pool import ParticlePool, SlotState
from engine.sim.rng import StreamAllocator

vec3 = ti.math.vec3


def compile_initializer(kind, kind_index: int, pool: ParticlePool, streams: StreamAllocator, seed_field):
    """Return ``initialize(slot, own_key, event_key, x, v, age0)``.

    Args:
        kind: the :class:`engine.scene.spec.ParticleKind`.
        kind_index: its position in the scene.
        pool: where to write.
        streams: reserves the random streams of this kind's draws.
        seed_field: 0-d u32 field with the scene seed.

    The written particle is ALIVE, at ``x`` [m] with velocity ``v`` [m/s]; a
    negative ``age0`` [s] delays its birth within the frame.
    """
    sample_mass = kind.mass.sampler(1, streams, f"{kind.name}.mass")
    sample_lifespan = kind.lifespan.sampler(1, streams, f"{kind.name}.lifespan") if kind.lifespan else None
    sample_color = kind.color.sampler(3, streams, f"{kind.name}.color")
    sample_size = kind.size.sampler(1, streams, f"{kind.name}.size")
    sample_rotation = kind.rotation.sampler(1, streams, f"{kind.name}.rotation") if kind.rotation else None
    sample_spin = kind.spin.sampler(1, streams, f"{kind.name}.spin") if kind.spin else None
    # A tumbling mesh's axis; drawn only when the pool keeps it (a constant axis is compiled into the renderer).
    sample_axis = None
    if kind.tumbles and pool.has_spin_axis:
        axis_dist = kind.spin_axis if kind.spin_axis is not None else Directional(OnSphere())
        sample_axis = axis_dist.sampler(3, streams, f"{kind.name}.spin_axis")
    custom = [(pool.custom[name], dist.dim, dist.sampler(dist.dim, streams, f"{kind.name}.{name}"))
              for name, dist in kind.attributes.items()]
    has_lifespan, has_rotation = sample_lifespan is not None, sample_rotation is not None
    has_spin, has_axis = sample_spin is not None, sample_axis is not None
    trail_counters = list(pool.trail_emitted)
    p = pool

    # One write an attribute the pool keeps, in the pool's order: it reads better whole, as the
    # list of what a birth sets, than split across helpers.
    @ti.func
    def initialize(slot: ti.i32, own: ti.u32, event: ti.u32, x: vec3, v: vec3, age0: float):
        seed = seed_field[None]
        zero = vec3(0.0)
        p.state[slot] = ti.u8(SlotState.ALIVE)
        p.position[slot] = x
        p.velocity[slot] = v
        p.mass[slot] = ti.max(sample_mass(seed, own, event), 1e-12)
        if ti.static(p.has_kind):
            p.kind[slot] = ti.u8(kind_index)
        if ti.static(p.has_age):
            p.age[slot] = age0
            life = 3.0e38  # immortal kinds in a scene that tracks age
            if ti.static(has_lifespan):
                life = ti.max(sample_lifespan(seed, own, event), 0.0)
            p.lifespan[slot] = life
        if ti.static(p.has_color):
            p.color[slot] = sample_color(seed, own, event, zero)
        if ti.static(p.has_size):
            p.size[slot] = ti.max(sample_size(seed, own, event), 0.0)
        if ti.static(p.has_rotation):
            angle = 0.0
            if ti.static(has_rotation):
                angle = sample_rotation(seed, own, event)
            p.rotation[slot] = angle
        if ti.static(p.has_spin):
            spin = 0.0
            if ti.static(has_spin):
                spin = sample_spin(seed, own, event)
            p.spin[slot] = spin
        if ti.static(p.has_spin_axis):
            axis = vec3(0.0, 0.0, 1.0)
            if ti.static(has_axis):
                axis = sample_axis(seed, own, event, zero)
            p.spin_axis[slot] = axis
        if ti.static(p.has_previous_position):
            p.previous_position[slot] = x
        if ti.static(p.has_history):  # a new ribbon lies folded up where it starts
            for k in range(p.history_length):
                p.history[slot, k] = x
        if ti.static(p.has_serial):
            p.serial[slot] = own
        if ti.static(p.has_contact):
            p.contact[slot] = ti.u8(0)
        if ti.static(p.has_age_events):
            p.age_events[slot] = ti.u8(0)
        for emitted in ti.static(trail_counters):
            emitted[slot] = 0
        for target, dim, sample in ti.static(custom):
            if ti.static(dim == 1):
                target[slot] = sample(seed, own, event)
            else:
                target[slot] = sample(seed, own, event, zero)

    return initialize


def constant_or_none(dist):
    """The value of a :class:`Constant` distribution, else ``None``."""
    return dist.value if isinstance(dist, Constant) and not dist.shared else None
