"""Motion: every substep of a frame for independent particles, in one launch.

Per particle and substep the recipe is the seed's: accumulate forces,
integrate, collide, then age and kill. Particles do not interact here, so
each thread carries its particle through all substeps in registers and the
frame costs one kernel launch (``shared/NOTES.md``: launches dominate
otherwise). A particle that dies mid-frame stops where it died and is marked
with the cause; :mod:`engine.sim.lifecycle` spawns its children and frees its
slot. A particle whose position or velocity is no longer finite is culled
and counted, never drawn.
"""


from dataclasses import dataclass, field

import taichi as ti

from engine.sim.health import is_finite_state
from engine.sim.kinds import dispatch
from engine.sim.pool import CONTACT_BITS, Counter, ParticlePool, SlotState
from engine.sim.schedule import each_slot

vec3 = ti.math.vec3


@dataclass
class KindMotion:
    """The compiled physics of one particle kind."""

    name: str
    step: object  # step(x, v, m, t, dt) -> (x, v)
    colliders: list = field(default_factory=list)  # collide(x, v) -> (x, v, hit)
    die_on_contact: bool = False
    records_contact: bool = False
    stage_names: list = field(default_factory=list)


@ti.data_oriented
class FreeMotion:
    """Advances living particles by ``substeps`` steps of ``dt`` [s].

    ``kinds`` holds a :class:`KindMotion` per particle kind, or ``None`` for
    kinds that move elsewhere (spring-network nodes).
    """

    def __init__(self, pool: ParticlePool, kinds: list, substeps: int, dt: float,
                 outside=None):
        self.pool = pool
        self.kinds = kinds
        self.substeps = substeps
        self.dt = dt
        self.outside = outside
        self.has_bounds = outside is not None
        self.moving = [(k, motion) for k, motion in enumerate(kinds) if motion is not None]

    def state_fields(self) -> dict[str, ti.Field]:
        """None: a particle's whole state lives in the pool, carried in registers only within a frame."""
        return {}

    def stage_names(self) -> list[str]:
        names = []
        for kind in self.kinds:
            if kind is not None:
                names += [f"{kind.name}: {s}" for s in kind.stage_names]
        if self.pool.age is not None:
            names.append("kill: lifespan")
        if self.outside is not None:
            names.append("kill: bounds")
        names.append("kill: non-finite state")
        return names

    @ti.func
    def substep_particle(self, motion: ti.template(), x: vec3, v: vec3, m: float, t: float, age: float,
                         life: float, fate: ti.i32, touched: ti.i32):
        """One substep of one particle: integrate, collide, kill by contact or
        bounds, age and expire. Returns (x, v, age, fate, touched); a particle
        not yet born (age < 0) waits, one already dead stays where it died."""
        dt = ti.static(self.dt)
        if fate == SlotState.ALIVE:
            if age >= 0.0:
                x, v = motion.step(x, v, m, t, dt)
                for k, collide in ti.static(enumerate(motion.colliders)):
                    x, v, hit = collide(x, v)
                    if hit:  # a bit per collider (a true comparison may be any non-zero integer)
                        touched |= ti.static(1 << min(k, CONTACT_BITS - 1))
                if ti.static(motion.die_on_contact):
                    if touched:
                        fate = SlotState.TOUCHED
                if ti.static(self.has_bounds):
                    if self.outside(x):
                        fate = SlotState.CULLED
        if ti.static(self.pool.has_age):
            age += dt
            if fate == SlotState.ALIVE and age >= life:
                fate = SlotState.EXPIRED
        return x, v, age, fate, touched

    @ti.func
    def store_particle(self, i: ti.i32, motion: ti.template(), x: vec3, v: vec3, age: float, fate: ti.i32,
                       touched: ti.i32):
        """Write living particle i back, culling it (and counting it) if its state is not finite.

        A death or a recorded contact raises PENDING, so the next lifecycle
        pass runs (:mod:`engine.sim.lifecycle`).
        """
        p = self.pool
        if is_finite_state(x, v):
            p.position[i] = x
            p.velocity[i] = v
        else:
            fate = SlotState.CULLED
            ti.atomic_add(p.counters[Counter.NONFINITE], 1)
        if ti.static(p.has_age):
            p.age[i] = age
        asks = ti.i32(fate != SlotState.ALIVE)
        if ti.static(p.has_contact and motion.records_contact):
            p.contact[i] = ti.u8(touched)
            asks |= touched
        if asks:
            p.state[i] = ti.u8(fate)  # still ALIVE otherwise, as it was
            p.mark_pending()

    @ti.func
    def _advance(self, motion: ti.template(), i: ti.i32, t0: float, column: ti.i32):
        p = self.pool
        dt = ti.static(self.dt)
        x = p.position[i]
        v = p.velocity[i]
        m = p.mass[i]
        if ti.static(p.has_previous_position):
            p.previous_position[i] = x
        if ti.static(p.has_history):
            p.history[i, column] = x
        age = 0.0
        life = 0.0
        if ti.static(p.has_age):
            age = p.age[i]
            life = p.lifespan[i]
        fate = ti.i32(SlotState.ALIVE)
        touched = 0
        for s in range(self.substeps):
            x, v, age, fate, touched = self.substep_particle(motion, x, v, m, t0 + s * dt, age, life, fate, touched)
        self.store_particle(i, motion, x, v, age, fate, touched)

    def advance(self, t0: float, serial: bool = False, tick: int = 0) -> None:
        """One frame from time ``t0`` [s]: ``substeps`` × (forces, integrate, collide, age);
        with ``serial``, on the launching thread (small pools on the CPU). ``tick``: the frame's
        number since the start, whose column of the ribbons' history takes each start position."""
        if self.moving:
            column = tick % self.pool.history_length if self.pool.has_history else 0
            if serial:
                self._advance_serial(t0, column)
            else:
                self._advance_all(t0, column)

    @ti.kernel
    def _advance_all(self, t0: float, column: ti.i32):
        self._advance_slots(t0, column)

    @ti.kernel
    def _advance_serial(self, t0: float, column: ti.i32):
        ti.loop_config(serialize=True)
        for _ in range(1):
            self._advance_slots(t0, column)

    @ti.func
    def _advance_slots(self, t0: ti.template(), column: ti.template()):
        """Every living particle: a parallel loop at a kernel's top level, a serial one nested in
        a serial loop. ``t0`` is a template, not a copy: a copy made at a kernel's top level is
        a temporary the loop loads, and fast math then orders the substep's sums otherwise
        than with the argument itself, which changes the bits (:mod:`engine.sim.frame`)."""
        each_slot(self.pool.capacity, self._advance_slot, (t0, column))  # dealt (engine.sim.schedule)

    @ti.func
    def _advance_slot(self, i: ti.i32, t0: ti.template(), column: ti.template()):
        p = self.pool
        if p.state[i] == SlotState.ALIVE:
            dispatch(p.kind_of(i), self.moving, self._advance, (i, t0, column))
