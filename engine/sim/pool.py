"""The particle pool: fixed-capacity structure-of-arrays fields and a free list.

Slots are never allocated or moved after build. A slot is FREE (its index
sits on the free stack) or owned by a particle; a dying particle stays in its
slot, marked with how it died, until the lifecycle stage
(:mod:`engine.sim.lifecycle`) has spawned its children and pushed the slot back.
Pops and pushes happen in separate top-level loops of one kernel (Taichi
puts a barrier between them), so a slot is never handed out twice, and after
every frame ``alive + free == capacity``.

Only the attributes a scene uses are allocated (see
:func:`engine.build.memory.plan_attributes`).
"""


from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import taichi as ti

from engine.sim import fields


class SlotState(IntEnum):
    """What occupies a slot. Values above ALIVE are deaths awaiting release."""

    FREE = 0
    ALIVE = 1
    EXPIRED = 2  # reached its lifespan: runs on_death rules
    TOUCHED = 3  # died on contact with a collider: runs on_contact rules
    CULLED = 4  # left the kill box or went non-finite: no children


class Counter(IntEnum):
    """Running totals kept on the device, indices into ``ParticlePool.counters``."""

    SPAWNED = 0  # particles created since the start
    DROPPED = 1  # spawn requests refused for lack of free slots
    DIED = 2  # slots released
    SERIAL = 3  # next spawn serial (also counts dropped requests)
    EMITTED = 4  # spawn requests handled in the last frame
    NONFINITE = 5  # particles culled because their state went NaN or Inf
    PEAK_ALIVE = 6  # most slots owned at the end of any frame so far
    PENDING = 7  # 1 while the next lifecycle pass has work: a death, a contact to spawn on, EMITTED to zero


@dataclass(frozen=True)
class Attribute:
    """A per-particle attribute: ``dim`` components of ``dtype``, in ``unit``."""

    dim: int
    dtype: object
    unit: str
    purpose: str

    @property
    def bytes(self) -> int:
        """Bytes of one particle's value, as allocated (a vector of ``dim`` ``dtype``s)."""
        return self.dim * fields.itemsize(self.dtype)


#: Every built-in attribute the pool knows how to allocate.
CATALOG: dict[str, Attribute] = {
    "position": Attribute(3, float, "m", "where the particle is"),
    "velocity": Attribute(3, float, "m/s", "how it moves"),
    "mass": Attribute(1, float, "kg", "Newton's second law"),
    "kind": Attribute(1, ti.u8, "", "which particle kind (scenes with several)"),
    "age": Attribute(1, float, "s", "time since birth; negative before a sub-frame birth"),
    "lifespan": Attribute(1, float, "s", "age at which it expires"),
    "color": Attribute(3, float, "linear RGB", "per-particle colour drawn at creation"),
    "size": Attribute(1, float, "m", "per-particle sprite radius drawn at creation"),
    "rotation": Attribute(1, float, "rad", "orientation kept for rendering"),
    "spin": Attribute(1, float, "rad/s", "angular speed of that orientation (angle = rotation + spin · age)"),
    "spin_axis": Attribute(3, float, "unit", "axis a mesh particle's orientation turns about"),
    "previous_position": Attribute(3, float, "m", "position at the start of the frame (trails)"),
    "serial": Attribute(1, ti.u32, "", "spawn serial: the key of its children's random draws"),
    "contact": Attribute(1, ti.u8, "", "the colliders touched this frame, a bit each (spawn on contact)"),
    "age_events": Attribute(1, ti.u8, "", "the age rules that have fired, a bit each (spawn at an age)"),
    "trail_emitted": Attribute(1, ti.i32, "particles", "children a trail has emitted (one per trail rule)"),
}

#: One point of a slot's ribbon history (:attr:`ParticlePool.history`).
HISTORY_POINT = Attribute(3, float, "m", "position at the start of one of the last frames (ribbons)")

#: Colliders a contact rule can tell apart: one bit each of ``contact`` (u8); the last bit stands for
#: that collider and every one after it.
CONTACT_BITS = 8

#: Book-keeping every pool has for each slot: its state and its place on the free stack.
SLOT_BOOKKEEPING = (fields.FieldSpec("state", ti.u8), fields.FieldSpec("free_stack", ti.i32))
#: Bytes of that book-keeping per slot.
BOOKKEEPING_BYTES = fields.element_bytes(SLOT_BOOKKEEPING)
#: And once per pool: the top of the free stack, and the :class:`Counter` totals.
POOL_TOTALS = ((fields.FieldSpec("free_top", ti.i32), ()), (fields.FieldSpec("counters", ti.i64), len(Counter)))


@ti.data_oriented
class ParticlePool:
    """Fields for ``capacity`` particles.

    Attributes are Taichi fields named as in :data:`CATALOG` (``pool.position``
    is a (capacity,) vec3 field), or ``None`` when the scene does not use them;
    ``pool.custom[name]`` holds a scene's own attributes; ``pool.trail_emitted``
    is a list with one field per trail rule. With ``history_length`` N > 0,
    ``pool.history`` is a (capacity, N) vec3 field [m]: each slot's positions at
    the starts of its last N frames, frame f's at column f mod N (ribbons).
    """

    def __init__(self, capacity: int, attributes: dict[str, Attribute], trail_count: int = 0,
                 custom: dict[str, Attribute] | None = None, history_length: int = 0):
        self.capacity = capacity
        self.history_length = history_length
        self.has_history = history_length > 0
        self.history = fields.vector(3, float, (capacity, history_length)) if self.has_history else None
        self.attributes = dict(attributes)
        for name in CATALOG:
            if name == "trail_emitted":
                continue
            setattr(self, name, self._allocate(attributes[name]) if name in attributes else None)
            # Compile-time flags for kernels: ``if ti.static(pool.has_age):``.
            setattr(self, f"has_{name}", name in attributes)
        self.trail_emitted = [self._allocate(CATALOG["trail_emitted"]) for _ in range(trail_count)]
        self.custom = {name: self._allocate(a) for name, a in (custom or {}).items()}
        self.custom_attributes = dict(custom or {})
        fields.allocate(self, [(spec, capacity) for spec in SLOT_BOOKKEEPING] + list(POOL_TOTALS))
        self.reserved = 0  # call reset() once the fields exist (see engine.sim.fields)

    def _allocate(self, attribute: Attribute):
        if attribute.dim == 1:
            return fields.scalar(attribute.dtype, self.capacity)
        return fields.vector(attribute.dim, attribute.dtype, self.capacity)

    @staticmethod
    def slot_bytes(attributes: dict[str, Attribute], trail_count: int = 0,
                   custom: dict[str, Attribute] | None = None, history_length: int = 0) -> int:
        """Bytes a pool with these attributes (as for :class:`ParticlePool`) allocates per slot."""
        total = BOOKKEEPING_BYTES + sum(a.bytes for a in attributes.values())
        total += CATALOG["trail_emitted"].bytes * trail_count + HISTORY_POINT.bytes * history_length
        return total + sum(a.bytes for a in (custom or {}).values())

    @staticmethod
    def planned_bytes(capacity: int, attributes: dict[str, Attribute], trail_count: int = 0,
                      custom: dict[str, Attribute] | None = None, history_length: int = 0) -> int:
        """Bytes of every field such a pool of ``capacity`` slots allocates."""
        slots = capacity * ParticlePool.slot_bytes(attributes, trail_count, custom, history_length)
        return slots + fields.layout_bytes(POOL_TOTALS)

    @property
    def bytes_per_particle(self) -> int:
        """Bytes of device memory per slot, over every allocated attribute."""
        return self.slot_bytes(self.attributes, len(self.trail_emitted), self.custom_attributes,
                               self.history_length)

    def state_fields(self) -> dict[str, ti.Field]:
        """Every field of the pool by stable name, all of it state carried from frame to frame.

        The allocated built-in attributes by their :data:`CATALOG` names, each
        trail's count as ``trail_emitted[k]``, the scene's own attributes as
        ``custom[name]``, the ribbons' ``history``, then ``state``, ``free_stack``, ``free_top`` and
        ``counters`` (whose SERIAL is the only generator state: draws hash it).
        """
        named = {name: getattr(self, name) for name in CATALOG if name in self.attributes}
        named.update({f"trail_emitted[{k}]": field for k, field in enumerate(self.trail_emitted)})
        named.update({f"custom[{name}]": field for name, field in self.custom.items()})
        if self.has_history:
            named["history"] = self.history
        named.update(state=self.state, free_stack=self.free_stack, free_top=self.free_top, counters=self.counters)
        return named

    def reset(self, reserved: int = 0) -> None:
        """Every slot free but the first ``reserved`` (spring-network nodes, never released)."""
        self.reserved = reserved
        self._reset(reserved)

    @ti.kernel
    def _reset(self, reserved: ti.i32):
        for i in range(self.capacity):
            self.state[i] = ti.u8(SlotState.FREE)
        for k in range(self.capacity - reserved):  # the stack pops slot `reserved` first
            self.free_stack[k] = self.capacity - 1 - k
        for c in range(self.counters.shape[0]):
            self.counters[c] = 0
        self.free_top[None] = self.capacity - reserved

    @ti.func
    def kind_of(self, i: ti.i32) -> ti.i32:
        """Kind index of slot ``i``: the scene's ``kinds`` order (0 in a scene of one kind,
        which allocates no kind field). Stages pick a kind's compiled case with
        :func:`engine.sim.kinds.dispatch`."""
        k = 0
        if ti.static(self.has_kind):
            k = ti.i32(self.kind[i])
        return k

    @ti.func
    def shown(self, i: ti.i32) -> bool:
        """Whether slot ``i`` holds a living particle that is born: one made at a sub-frame time waits
        (age < 0) until its time comes, unseen."""
        out = self.state[i] == SlotState.ALIVE
        if ti.static(self.has_age):
            if out:
                out = self.age[i] >= 0.0
        return out

    @ti.func
    def mark_pending(self):
        """Raise the PENDING counter: the next lifecycle pass has work (see :mod:`engine.sim.lifecycle`).

        Read first, so that once raised the counter's cache line stays shared
        between threads however many particles die in a frame.
        """
        if self.counters[Counter.PENDING] == 0:
            self.counters[Counter.PENDING] = 1

    def alive_count(self) -> int:
        """Slots not on the free stack."""
        return self.capacity - int(self.free_top[None])

    def counter(self, which: Counter) -> int:
        return int(self.counters[int(which)])

    def check_invariants(self) -> None:
        """Raise AssertionError unless the free stack and the slot states agree.

        Deaths marked during the last frame's motion still own their slots
        until the next lifecycle pass releases them.
        """
        state = self.state.to_numpy()
        top = int(self.free_top[None])
        stack = self.free_stack.to_numpy()[:top]
        assert 0 <= top <= self.capacity, f"free_top {top} outside 0..{self.capacity}"
        assert len(np.unique(stack)) == top, "a slot is on the free stack twice"
        assert (state[stack] == SlotState.FREE).all(), "a slot on the free stack is not free"
        assert (state == SlotState.FREE).sum() == top, "a free slot is missing from the free stack"
        assert (stack >= self.reserved).all(), "a reserved network slot is on the free stack"

    def live_mask(self) -> np.ndarray:
        """(capacity,) bool: slots holding a living particle."""
        return self.state.to_numpy() == SlotState.ALIVE
