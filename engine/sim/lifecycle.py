"""Creation and destruction, once per frame, in one kernel launch.

The seed's creation and destruction rules: emitters create particles at a
rate or in bursts, dying particles spawn children (fireworks), particles that
touch a collider may spawn (splashes), moving particles carry trail emitters,
and every death gives its slot back to the free list.

Every request gets a *spawn index* ``j`` from a deterministic count-then-scan
(no atomics, ``shared/NOTES.md``): emitter events first in declaration order,
then particles in slot order. Request ``j`` takes the free-stack entry
``top − 1 − j`` if ``j < top`` and is dropped (and counted) otherwise, and its
serial, the key of its random draws, is ``serial_base + j``. The result is
the same whatever the thread count.

Phases, each a top-level loop (Taichi puts a barrier between them):

1. count each slot's child requests, and each block's requests and deaths;
2. count emitter events for the frame interval, then exclusive scans over
   blocks (tiny, serialized: it runs on the launching thread, without
   waking the thread pool);
3. push "quiet" deaths (no children read them) onto the free stack, so their
   slots are reusable in the same frame;
4. spawn emitter particles; 5. spawn children of the slots counted in 1;
6. push the parents' slots, after every child has read its parent, so a
   child never overwrites a parent still being read (5 and 6 compiled only
   where kinds have spawn rules);
7. commit the stack top, the counters and the peak live count (serialized).

A slot's children are spawned only if it asked in phase 1, so particles born
in phases 4 and 5 never spawn in the frame they are born in.

A frame with nothing to create or destroy skips the pass (:meth:`Lifecycle.needed`):
no emitter event can fall in it (the host knows the schedule), the scene
has no trails, and the PENDING counter is clear. Motion raises PENDING when
a particle dies or records a contact, and the commit leaves it raised after
a frame with requests, so that the next pass runs and zeroes EMITTED. A
skipped pass would have changed nothing else: every other counter would add
zero, the stack and the states stay as they are, and the pass's own fields
are rewritten before they are read.
"""


from dataclasses import dataclass

import taichi as ti

from engine.sim import fields
from engine.sim.kinds import dispatch
from engine.sim.pool import Counter, ParticlePool, SlotState
from engine.sim.rng import uniform01
from engine.sim.schedule import dealt, dealt_range

vec3 = ti.math.vec3

#: Slots per scan block. Blocks are the unit of parallel work in phases 1, 3,
#: 5 and 6; 256 keeps the serial scan over blocks short even at 10^6 slots.
BLOCK = 256

#: "Never stops": a finite stand-in for infinity, which fast math may not honour.
_NEVER = 3.0e38

#: Event keys of emitter events live in the top half of the u32 range so they
#: never collide with a parent's serial.
_EMITTER_KEY_BASE = 0x80000000


@dataclass
class EmissionEvent:
    """One source of emitter spawns: an emitter's rate, or one of its bursts."""

    label: str
    kind_index: int
    initialize: object  # initialize(slot, own, event, x, v, age0)
    sample_shape: object  # sample(seed, key) -> (x, normal)
    sample_velocity: object  # sample(seed, own, event, normal) -> v
    rate: float = 0.0
    start: float = 0.0
    stop: float = _NEVER
    burst_time: float = -1.0
    burst_frame: int = -1  # the frame whose interval holds burst_time (decided in float64)
    burst_count: int = 0
    stream: int = 0  # for the sub-frame birth jitter

    @property
    def is_rate(self) -> bool:
        return self.rate > 0


@dataclass
class ChildRule:
    """A compiled spawn rule of one parent kind."""

    trigger: str  # "death", "contact", "age" or "trail"
    initialize: object
    sample_velocity: object
    inherit: float
    count: int = 0  # death and contact: children per parent, when it is not drawn
    sample_count: object = None  # death and contact: sample(seed, own, event), drawn per parent, or None
    probability: float = 1.0  # death and contact: the share of parents it fires for
    rate: float = 0.0  # trail, children per second
    stream: int = 0  # trail: the positions along the path; death and contact: the probability's draw
    emitted: object = None  # trail: (capacity,) i32 field, children so far
    inherit_color: bool = False  # the child takes the parent's colour
    size_scale: float | None = None  # the child's size is the parent's times this (None: its own)
    inherited: tuple = ()  # (capacity,) fields of the scene's own attributes copied from the parent
    contact_mask: int = 0xFF  # contact: the bits of the colliders whose touch fires it
    age: float = 0.0  # age: the parent's age [s] at which it fires
    age_bit: int = 0  # age: its bit of the parent's age_events

    def __post_init__(self):
        # Compile-time flags (Taichi scope compares no strings).
        self.is_death = self.trigger == "death"
        self.is_contact = self.trigger == "contact"
        self.is_age = self.trigger == "age"
        self.is_trail = self.trigger == "trail"
        self.draws_count = self.sample_count is not None
        self.inherits_size = self.size_scale is not None


@ti.data_oriented
class Lifecycle:
    """The per-frame creation-and-destruction stage of one scene."""

    def __init__(self, pool: ParticlePool, seed_field, events: list[EmissionEvent],
                 rules_by_kind: list[list[ChildRule]]):
        self.pool = pool
        self.seed = seed_field
        self.events = events
        self.rules_by_kind = rules_by_kind
        self.has_particle_requests = any(rules_by_kind)
        # A trail's requests follow its parent's age, which the host does not see: such scenes never skip.
        # Trails and age rules fire on living particles as they age: the pass runs every frame.
        self.runs_every_frame = any(r.is_trail or r.is_age for rules in rules_by_kind for r in rules)
        self.rate_windows = [(e.start, e.stop) for e in events if e.is_rate]
        self.burst_frames = {e.burst_frame for e in events if not e.is_rate}
        self.kinds_with_rules = [(k, rules) for k, rules in enumerate(rules_by_kind) if rules]
        self.event_count = len(events)
        emitted = {e.kind_index: e.initialize for e in events}
        self.emitted_kinds = sorted(emitted.items())
        self.block_count = self.blocks(pool.capacity)
        self.request_count = None
        fields.allocate(self, self.layout(pool.capacity, len(events), self.has_particle_requests))

    @staticmethod
    def blocks(capacity: int) -> int:
        """Scan blocks over ``capacity`` slots, the last one partly filled."""
        return -(-capacity // BLOCK)

    @staticmethod
    def layout(capacity: int, event_count: int, has_requests: bool) -> list:
        """Every field of the stage, as (:class:`engine.sim.fields.FieldSpec`, shape) pairs, all int32."""
        blocks = Lifecycle.blocks(capacity)
        shapes = [(name, blocks) for name in ("block_requests", "block_quiet", "block_parents")]
        shapes.append(("event_first", event_count + 1))
        # [0] requests this frame, [1] free-stack top before, [2] quiet deaths, [3] parent deaths.
        shapes.append(("frame_totals", 4))
        if has_requests:  # children each slot asked for in phase 1; only scenes with spawn rules
            shapes.append(("request_count", capacity))
        return [(fields.FieldSpec(name, ti.i32), shape) for name, shape in shapes]

    def state_fields(self) -> dict[str, ti.Field]:
        """None of its own: every field here is rewritten in phase 1 or 2 before it is read.

        What it carries between frames lives in the pool: the trail counts
        (``trail_emitted``), the contact flags, the free stack and the SERIAL
        counter. Rate emission counts floor(rate · t) from the clock and bursts
        go by frame number, so emitters keep no accumulators.
        """
        return {}

    def scheduled(self, frame: int, t0: float, t1: float) -> bool:
        """Whether frame ``frame``, [t0, t1) [s], runs the pass whatever the particles did: a
        burst falls in it, a rate emitter is on during it, or the scene has trails or age rules.

        Host-side and conservative: the kernel compares float32 times, rounded
        by 6e-8 relative, so a rate emitter counts from a little before its
        start to a little after its stop.
        """
        if self.runs_every_frame or frame in self.burst_frames:
            return True
        slack = 1e-5 * (1.0 + abs(t0) + abs(t1))
        return any(t1 + slack > start and t0 - slack < stop for start, stop in self.rate_windows)

    def needed(self, frame: int, t0: float, t1: float) -> bool:
        """Whether the pass can change any field in this frame: :meth:`scheduled`, or PENDING
        raised (one scalar read of the device). When not, skipping it changes nothing."""
        return self.scheduled(frame, t0, t1) or self.pool.counter(Counter.PENDING) != 0

    def stage_names(self) -> list[str]:
        names = [f"emit: {e.label}" for e in self.events]
        for rules in self.rules_by_kind:
            names += [f"spawn on {r.trigger}" for r in rules]
        names.append("release deaths to the free list")
        return names

    # -- per-slot helpers -------------------------------------------------

    @ti.func
    def _take_slot(self, j: ti.i32, top: ti.i32) -> ti.i32:
        slot = -1
        if j < top:
            slot = self.pool.free_stack[top - 1 - j]
        return slot

    @ti.func
    def _trail_count(self, rule: ti.template(), i: ti.i32) -> ti.i32:
        """Children due from a trail: floor(rate · age) less those already emitted.

        An integer count against the age keeps fractions of a child per frame
        and never drifts: a parent of age T has emitted exactly floor(rate · T).
        """
        return ti.max(ti.i32(ti.floor(rule.rate * self.pool.age[i])) - rule.emitted[i], 0)

    @ti.func
    def _request_count(self, i: ti.i32) -> ti.i32:
        """Children slot ``i`` asks for this frame (phase 1; phase 5 spawns exactly these)."""
        state = ti.i32(self.pool.state[i])
        return dispatch(self.pool.kind_of(i), self.kinds_with_rules, self._requests_by_rules, (i, state), 0)

    @ti.func
    def _requests_by_rules(self, rules: ti.template(), i: ti.i32, state: ti.i32) -> ti.i32:
        """Children slot ``i``, in ``state``, asks for under its kind's ``rules``."""
        n = 0
        for rule in ti.static(rules):
            if ti.static(rule.is_trail):
                if state == SlotState.ALIVE and self._born(i):
                    n += self._trail_count(rule, i)
            elif self._fires(rule, i, state):
                n += self._rule_count(rule, i)
        return n

    @ti.func
    def _rule_count(self, rule: ti.template(), i: ti.i32) -> ti.i32:
        """Children a firing death or contact rule gives parent ``i``: its count, or a draw of it rounded
        down, and none where the parent's draw misses the rule's probability. Every draw is keyed by the
        parent's serial, so phase 1 (requests) and phase 5 (spawns) count alike."""
        n = 0
        serial = self.pool.serial[i]
        if ti.static(rule.draws_count):
            n = ti.i32(ti.floor(ti.max(rule.sample_count(self.seed[None], serial, ti.u32(0)), 0.0)))
        else:
            n = rule.count
        if ti.static(rule.probability < 1.0):
            if uniform01(self.seed[None], serial, ti.u32(rule.stream)) >= rule.probability:
                n = 0
        return n

    @ti.func
    def _inherit(self, rule: ti.template(), parent: ti.i32, child: ti.i32):
        """Copy what ``rule`` passes on from the parent's slot into its new child's."""
        p = self.pool
        if ti.static(rule.inherit_color):
            p.color[child] = p.color[parent]
        if ti.static(rule.inherits_size):
            p.size[child] = p.size[parent] * rule.size_scale
        for field in ti.static(rule.inherited):
            field[child] = field[parent]

    @ti.func
    def _fires(self, rule: ti.template(), i: ti.i32, state: ti.i32) -> ti.i32:
        """Whether a death or contact rule runs for slot ``i`` this frame."""
        fires = 0
        p = self.pool
        if ti.static(rule.is_death):
            fires = state == SlotState.EXPIRED
        elif ti.static(rule.is_age):  # once: its bit is set when it spawns
            fires = state == SlotState.ALIVE and p.age[i] >= rule.age and (p.age_events[i] & rule.age_bit) == 0
        else:
            fires = state == SlotState.TOUCHED
            if ti.static(p.has_contact):
                fires = fires or (state == SlotState.ALIVE and p.contact[i] != 0)
                if ti.static(rule.contact_mask != 0xFF):  # only the colliders it names
                    fires = fires and (ti.i32(p.contact[i]) & rule.contact_mask) != 0
        return fires

    @ti.func
    def _requests_of(self, i: ti.i32) -> ti.i32:
        """Children slot ``i`` asked for in phase 1 (0 in scenes without spawn rules)."""
        n = 0
        if ti.static(self.has_particle_requests):
            n = ti.max(self.request_count[i], 0)
        return n

    @ti.func
    def _in_block(self, starts: ti.template(), b: ti.i32, total: ti.i32) -> ti.i32:
        """How many of a count block ``b`` holds, from the exclusive scan ``starts`` and its ``total``."""
        end = total
        if b + 1 < self.block_count:
            end = starts[b + 1]
        return end - starts[b]

    @ti.func
    def _born(self, i: ti.i32) -> ti.i32:
        born = 1
        if ti.static(self.pool.has_age):
            born = ti.i32(self.pool.age[i] >= 0.0)
        return born

    @ti.func
    def _spawn_children(self, i: ti.i32, j0: ti.i32, top: ti.i32, serial_base: ti.u32,
                        frame_dt: float) -> ti.i32:
        """Spawn slot ``i``'s children with spawn indices from ``j0``; return how many."""
        state = ti.i32(self.pool.state[i])
        return dispatch(self.pool.kind_of(i), self.kinds_with_rules, self._spawn_by_rules,
                        (i, state, j0, top, serial_base, frame_dt), 0)

    @ti.func
    def _spawn_by_rules(self, rules: ti.template(), i: ti.i32, state: ti.i32, j0: ti.i32, top: ti.i32,
                        serial_base: ti.u32, frame_dt: float) -> ti.i32:
        """Spawn the children of slot ``i``, in ``state``, under its kind's ``rules``; return how many."""
        p = self.pool
        seed = self.seed[None]
        j = j0
        x = p.position[i]
        v = p.velocity[i]
        parent_key = p.serial[i]
        heading = v.normalized(1e-12)
        for rule in ti.static(rules):
            if ti.static(rule.is_trail):
                if state == SlotState.ALIVE and self._born(i):
                    n = self._trail_count(rule, i)
                    rule.emitted[i] += n
                    start = x
                    if ti.static(p.has_previous_position):
                        start = p.previous_position[i]
                    for c in range(n):
                        slot = self._take_slot(j, top)
                        if slot >= 0:
                            own = serial_base + ti.u32(j)
                            # Stratified along last frame's path: s = 0 at its start.
                            s = (float(c) + uniform01(seed, own, ti.u32(rule.stream))) / float(n)
                            child_v = rule.inherit * v + rule.sample_velocity(seed, own, parent_key, heading)
                            age0 = (1.0 - s) * frame_dt
                            rule.initialize(slot, own, parent_key, start + (x - start) * s + child_v * age0,
                                            child_v, age0)
                            self._inherit(rule, i, slot)
                        j += 1
            elif self._fires(rule, i, state):
                if ti.static(rule.is_age):
                    p.age_events[i] |= ti.u8(rule.age_bit)
                for _c in range(self._rule_count(rule, i)):
                    slot = self._take_slot(j, top)
                    if slot >= 0:
                        own = serial_base + ti.u32(j)
                        child_v = rule.inherit * v + rule.sample_velocity(seed, own, parent_key, heading)
                        rule.initialize(slot, own, parent_key, x, child_v, 0.0)
                        self._inherit(rule, i, slot)
                    j += 1
        if ti.static(p.has_contact):
            p.contact[i] = ti.u8(0)
        return j - j0

    @ti.func
    def _spawn_from_emitter(self, j: ti.i32, top: ti.i32, serial_base: ti.u32, t0: float, frame_dt: float):
        """Spawn request ``j`` of this frame's emitter events (phase 4)."""
        seed = self.seed[None]
        slot = self._take_slot(j, top)
        if slot >= 0:
            own = serial_base + ti.u32(j)
            key = own
            birth = 0.0
            x = vec3(0.0)
            v = vec3(0.0)
            kind = -1
            for ev, event in ti.static(enumerate(self.events)):
                first = self.event_first[ev]
                if first <= j and j < self.event_first[ev + 1]:
                    kind = event.kind_index
                    if ti.static(event.is_rate):
                        # Stratified birth times over the part of the frame the emitter is on.
                        lo = ti.max(t0, event.start)
                        hi = ti.min(t0 + frame_dt, event.stop)
                        u = uniform01(seed, own, ti.u32(event.stream))
                        count = self.event_first[ev + 1] - first
                        birth = lo + (hi - lo) * (float(j - first) + u) / float(count)
                    else:
                        key = ti.u32(_EMITTER_KEY_BASE + ev)
                        birth = event.burst_time
                    normal = vec3(0.0)
                    x, normal = event.sample_shape(seed, own)
                    v = event.sample_velocity(seed, own, key, normal)
            # One inlined initializer per kind, not per event: keeps the kernel small.
            for kk, initialize in ti.static(self.emitted_kinds):
                if kind == kk:
                    initialize(slot, own, key, x, v, t0 - birth)

    # -- the kernel ---------------------------------------------------------

    @ti.kernel
    def run(self, frame: ti.i32, t0: float, t1: float):
        """Create and destroy for frame ``frame``, the interval [t0, t1) [s].

        The caller passes each frame boundary as the same float32 value on
        both sides (t1 of one frame is t0 of the next), so emission totals
        telescope exactly.
        """
        p = self.pool
        frame_dt = t1 - t0
        # 1. Per-block particle requests and deaths. A death no child reads
        #    ("quiet") is released before the spawns, so its slot is reusable
        #    at once; a parent's slot only after its children have read it.
        for k in range(ti.static(dealt_range(self.block_count))):  # blocks dealt to the threads (engine.sim.schedule)
            b = dealt(k, self.block_count)
            if b < 0:
                continue
            requests = 0
            quiet = 0
            parents = 0
            for i in range(b * BLOCK, ti.min((b + 1) * BLOCK, p.capacity)):
                n = 0
                if ti.static(self.has_particle_requests):
                    n = self._request_count(i)
                    # -1 marks a slot phase 5 must skip: free now, or refilled later this frame.
                    self.request_count[i] = n if p.state[i] != SlotState.FREE else -1
                requests += n
                if p.state[i] > SlotState.ALIVE and i >= p.reserved:
                    if n > 0:
                        parents += 1
                    else:
                        quiet += 1
            self.block_requests[b] = requests
            self.block_quiet[b] = quiet
            self.block_parents[b] = parents
        # 2. Serial, in one iteration: the emitter events due in this interval,
        #    then exclusive scans over blocks; particle requests follow emitter events.
        #    A serialized loop runs on the launching thread: no wake of the thread pool.
        ti.loop_config(serialize=True)
        for _ in range(1):
            total = 0
            for ev, event in ti.static(enumerate(self.events)):
                self.event_first[ev] = total
                if ti.static(event.is_rate):
                    # floor(rate x time emitting so far), differenced: exact totals, no drift.
                    before = ti.math.clamp(t0, event.start, event.stop) - event.start
                    after = ti.math.clamp(t1, event.start, event.stop) - event.start
                    total += ti.i32(ti.floor(event.rate * after) - ti.floor(event.rate * before))
                else:
                    if frame == event.burst_frame:
                        total += event.burst_count
            self.event_first[self.event_count] = total
            request_run = self.event_first[self.event_count]
            quiet_run = 0
            parent_run = 0
            for b in range(self.block_count):
                r = self.block_requests[b]
                self.block_requests[b] = request_run
                request_run += r
                q = self.block_quiet[b]
                self.block_quiet[b] = quiet_run
                quiet_run += q
                d = self.block_parents[b]
                self.block_parents[b] = parent_run
                parent_run += d
            self.frame_totals[0] = request_run
            self.frame_totals[1] = p.free_top[None]
            self.frame_totals[2] = quiet_run
            self.frame_totals[3] = parent_run
        # 3. Release quiet deaths onto the free stack, in slot order. Phases
        #    3, 5 and 6 visit only the blocks phase 1 counted something in, so
        #    a frame with few deaths reads the slots once, not three times.
        top_before = self.frame_totals[1]
        for k in range(ti.static(dealt_range(self.block_count))):  # blocks dealt, as in 1.
            b = dealt(k, self.block_count)
            if b < 0:
                continue
            if self._in_block(self.block_quiet, b, self.frame_totals[2]) > 0:
                o = top_before + self.block_quiet[b]
                for i in range(b * BLOCK, ti.min((b + 1) * BLOCK, p.capacity)):
                    if p.state[i] > SlotState.ALIVE and self._requests_of(i) == 0 and i >= p.reserved:
                        p.free_stack[o] = i
                        p.state[i] = ti.u8(SlotState.FREE)
                        if ti.static(self.has_particle_requests):
                            self.request_count[i] = -1
                        o += 1
        # 4. Emitter spawns.
        top = top_before + self.frame_totals[2]
        serial_base = ti.u32(p.counters[Counter.SERIAL])
        for j in range(self.event_first[self.event_count]):
            self._spawn_from_emitter(j, top, serial_base, t0, frame_dt)
        # 5. Children of particles, in slot order. Only slots occupied in
        #    phase 1 take part;
        #    particles born in this pass wait for the next frame.
        #    A block without requests is skipped: its slots would spawn nothing
        #    (and a slot whose contact flag is set always requests).
        if ti.static(self.has_particle_requests):
            for k in range(ti.static(dealt_range(self.block_count))):  # blocks dealt, as in 1.
                b = dealt(k, self.block_count)
                if b < 0:
                    continue
                j = self.block_requests[b]
                block_end = self.frame_totals[0]
                if b + 1 < self.block_count:
                    block_end = self.block_requests[b + 1]
                if block_end > j:
                    for i in range(b * BLOCK, ti.min((b + 1) * BLOCK, p.capacity)):
                        if self.request_count[i] >= 0:
                            j += self._spawn_children(i, j, top, serial_base, frame_dt)
        # 6. Release the parents, after every child has read its parent
        #    (only kinds with spawn rules have parents).
        requests = self.frame_totals[0]
        granted = ti.min(requests, top)
        if ti.static(self.has_particle_requests):
            for k in range(ti.static(dealt_range(self.block_count))):  # blocks dealt, as in 1.
                b = dealt(k, self.block_count)
                if b < 0:
                    continue
                if self._in_block(self.block_parents, b, self.frame_totals[3]) > 0:
                    o = top - granted + self.block_parents[b]
                    for i in range(b * BLOCK, ti.min((b + 1) * BLOCK, p.capacity)):
                        if p.state[i] > SlotState.ALIVE and i >= p.reserved:
                            p.free_stack[o] = i
                            p.state[i] = ti.u8(SlotState.FREE)
                            o += 1
        # 7. Commit, serialized as phase 2. PENDING stays raised after a frame
        #    with requests: the next pass must run, to zero EMITTED.
        ti.loop_config(serialize=True)
        for _ in range(1):
            deaths = self.frame_totals[2] + self.frame_totals[3]
            p.free_top[None] = top - granted + self.frame_totals[3]
            p.counters[Counter.SPAWNED] += granted
            p.counters[Counter.DROPPED] += requests - granted
            p.counters[Counter.DIED] += deaths
            p.counters[Counter.SERIAL] += requests
            p.counters[Counter.EMITTED] = requests
            p.counters[Counter.PEAK_ALIVE] = ti.max(p.counters[Counter.PEAK_ALIVE],
                                                    p.capacity - p.free_top[None])
            p.counters[Counter.PENDING] = ti.i64(requests > 0)
