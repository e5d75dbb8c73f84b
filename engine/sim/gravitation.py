"""The gravitation stage: bodies that attract each other, integrated together.

Particles of the kinds named by ``Scene.gravitation`` are coupled, so they
cannot move in the fused one-launch free-particle motion (:mod:`engine.sim.motion`). Here each
frame runs

1. a serial compaction of the living bodies' slots in slot order (one launch),
   so the body list, and with it every sum, has a fixed order;
2. per substep, one launch of two top-level loops (Taichi puts a barrier
   between them):

   - move: the gravitational kick, then the free-particle motion's own per-particle substep
     (:meth:`engine.sim.motion.FreeMotion.substep_particle`: the scene's integrator
     with gravity, force fields and drag, colliders, kill box, lifespan), and
     the packing of (x, m) for the next force pass;
   - gravitate, direct: every body gathers the pair forces of all others,
     O(N²), tiled: a thread takes a block of bodies and sweeps the packed
     bodies in tiles that stay in L1 cache, eight bodies of its block in
     registers at a time. Each body sums its pairs in ascending body order
     whatever the number of threads, with no atomics, so results are bitwise
     reproducible.
   - gravitate, tree (``Gravitation.method``): a serial loop builds the
     Barnes-Hut octree of the bodies (:mod:`engine.sim.barnes_hut`), then
     groups of 16 neighbouring bodies walk it in parallel, each body summing
     its terms in the tree's fixed order: bitwise reproducible too, but a
     body and a distant group no longer pull each other exactly equally.

The gravitational kick brackets the scene integrator's step: for symplectic
Euler v += a_g dt before the step (the force sum is a(x_n), as in the
seed's ``Particle::Update``); for velocity Verlet half a kick before and half
after at the new positions, a symmetric (Strang) composition with the
integrator's own kick-drift-kick, so the scheme stays second order and the
force pass after a substep serves the next one. Other integrators are refused.
"""

import numpy as np
import taichi as ti

from engine.errors import EmberError
from engine.sim import barnes_hut, fields
from engine.sim.barnes_hut import GROUP_BODIES, BarnesHutTree
from engine.sim.forces.gravitation import TREE_FROM_BODIES, Gravitation, pair_force_scalar
from engine.sim.kinds import dispatch
from engine.sim.motion import FreeMotion
from engine.sim.pool import ParticlePool, SlotState

vec3 = ti.math.vec3
vec4 = ti.math.vec4

#: Bodies a thread keeps in registers while it sweeps a tile.
REGISTER_BODIES = 8
#: Bodies per thread task (a multiple of REGISTER_BODIES).
BLOCK_BODIES = 32
#: Packed bodies per tile: 256 x 16 B = 4 KiB, well inside a 32 KiB L1 cache.
TILE_BODIES = 256
#: The stage's fields, one element per pool slot (the k-th living body in slot order).
BODY_FIELDS = (
    fields.FieldSpec("body_slot", ti.i32),  # the pool slot of body k
    fields.FieldSpec("body_point", float, (4,)),  # (x [m], m [kg]); m = 0 once dead
    fields.FieldSpec("body_acceleration", float, (3,)),  # gravitational, m/s²
    fields.FieldSpec("body_moved", ti.u8),  # stepped in this substep
    fields.FieldSpec("body_touched", ti.i32),  # touched a collider this frame
)
#: Integrators the stage can bracket with its kick, and the kick before the step (in dt).
KICK_BEFORE = {"symplectic-euler": 1.0, "velocity-verlet": 0.5}


def check_integrator(name: str) -> None:
    """Refuse, in one line, an integrator the stage cannot bracket with its kick."""
    if name not in KICK_BEFORE:
        raise EmberError(f"gravitation supports the integrators {', '.join(KICK_BEFORE)}, not {name!r}")


@ti.func
def _one(_case: ti.template()) -> ti.i32:
    return 1


@ti.data_oriented
class GravitationStage:
    """Moves the bodies of ``spec.kinds`` under their mutual attraction.

    Args:
        pool: the scene's pool; bodies are its living particles of the kinds.
        spec: the :class:`Gravitation`.
        kind_motions: (kind index, :class:`engine.sim.motion.KindMotion`) of each body kind.
        free_motion: the scene's free-particle motion, whose per-particle substep the stage reuses.
        integrator_name: the scene's integrator (``--integrator``).
    """

    def __init__(self, pool: ParticlePool, spec: Gravitation, kind_motions: list, free_motion: FreeMotion,
                 integrator_name: str):
        check_integrator(integrator_name)
        self.pool, self.spec, self.free_motion = pool, spec, free_motion
        self.kind_motions = kind_motions
        self.integrator_name = integrator_name
        self.kick_before = KICK_BEFORE[integrator_name]
        self.kick_after = 1.0 - self.kick_before
        self.substeps, self.dt = free_motion.substeps, free_motion.dt
        self.g, self.eps2 = float(spec.constant), float(spec.softening) ** 2
        fields.allocate(self, self.body_layout(pool.capacity))
        self.tree = BarnesHutTree(pool.capacity, spec.opening_angle) if spec.uses_tree(pool.capacity) else None

    @staticmethod
    def body_layout(capacity: int) -> list:
        return [(spec, capacity) for spec in BODY_FIELDS] + [(fields.FieldSpec("body_count", ti.i32), ())]

    @staticmethod
    def layout(capacity: int, spec: Gravitation) -> list:
        """Every field of the stage for a pool of ``capacity`` slots, as (FieldSpec, shape) pairs
        (the tree's only where ``spec`` may walk it)."""
        tree = barnes_hut.layout(capacity) if spec.uses_tree(capacity) else []
        return GravitationStage.body_layout(capacity) + tree

    def state_fields(self) -> dict[str, ti.Field]:
        """None of its own: each frame compacts the bodies afresh and recomputes their
        accelerations before the first kick, so the body fields are per-frame scratch."""
        return {}

    def stage_names(self) -> list[str]:
        kinds = ", ".join(m.name for _k, m in self.kind_motions)
        direct = "Plummer-softened pairs, tiled O(N²) gather"
        tree = (f"Barnes-Hut octree, monopoles, θ = {self.spec.opening_angle:g}, rebuilt every force pass "
                f"(serial), walked by groups of {GROUP_BODIES}")
        method = {"direct": direct, "tree": tree,
                  "auto": f"{direct} below {TREE_FROM_BODIES} bodies, else {tree}"}[self.spec.method]
        if self.tree is None:
            method = direct
        names = [f"gravitation: compact bodies of {kinds} (slot order)",
                 f"gravitation: {method} (G = {self.g:g}, ε = {self.spec.softening:g} m)"]
        for _k, motion in self.kind_motions:
            names += [f"{motion.name}: {s}" for s in motion.stage_names]
        return names

    # -- kernels --------------------------------------------------------------

    @ti.kernel
    def _compact(self) -> ti.i32:
        """Living bodies in slot order into ``body_slot``; pack them; return the count."""
        p = self.pool
        ti.loop_config(serialize=True)
        n = 0
        for i in range(p.capacity):
            if p.state[i] == SlotState.ALIVE and self._is_body(i):
                self.body_slot[n] = i
                n += 1
        for k in range(n):
            i = self.body_slot[k]
            self.body_point[k] = vec4(p.position[i], p.mass[i])
            self.body_touched[k] = 0
            self.body_moved[k] = ti.u8(1)
            if ti.static(p.has_previous_position):
                p.previous_position[i] = p.position[i]
        self.body_count[None] = n
        return n

    @ti.func
    def _is_body(self, i: ti.i32) -> ti.i32:
        return dispatch(self.pool.kind_of(i), self.kind_motions, _one, (), 0)

    @ti.func
    def _move(self, t: float):
        """Kick, then the free-particle substep, for every body; pack (x, m)."""
        p = self.pool
        dt = ti.static(self.dt)
        for k in range(self.body_count[None]):
            i = self.body_slot[k]
            moved = 0
            if p.state[i] == SlotState.ALIVE:
                x, v, m = p.position[i], p.velocity[i], p.mass[i]
                age, life = 0.0, 0.0
                if ti.static(p.has_age):
                    age, life = p.age[i], p.lifespan[i]
                if age >= 0.0:
                    v += (self.kick_before * dt) * self.body_acceleration[k]
                    moved = 1
                touched = dispatch(p.kind_of(i), self.kind_motions, self._substep_body,
                                   (i, x, v, m, t, age, life, self.body_touched[k]), self.body_touched[k])
                self.body_touched[k] = touched
            alive = p.state[i] == SlotState.ALIVE
            self.body_point[k] = vec4(p.position[i], p.mass[i] if alive else 0.0)
            self.body_moved[k] = ti.u8(moved and alive)

    @ti.func
    def _substep_body(self, motion: ti.template(), i: ti.i32, x: vec3, v: vec3, m: float, t: float,
                      age: float, life: float, touched: ti.i32) -> ti.i32:
        """The free-particle substep of body ``i`` under its kind's ``motion``, stored; returns
        whether it touched a collider."""
        fate = ti.i32(SlotState.ALIVE)
        x, v, age, fate, touched = self.free_motion.substep_particle(motion, x, v, m, t, age, life, fate, touched)
        self.free_motion.store_particle(i, motion, x, v, age, fate, touched)
        return touched

    @ti.func
    def _gravitate(self, kick: float, tree: ti.template()):
        """The bodies' accelerations by the tree or the direct sum, then v_i += kick · a_i."""
        if ti.static(tree):
            self._gravitate_tree(kick)
        else:
            self._gravitate_direct(kick)

    @ti.func
    def _gravitate_tree(self, kick: float):
        """a_i from the Barnes-Hut tree: one serial loop builds it, one parallel loop walks it."""
        g, eps2 = ti.static(self.g, self.eps2)
        self.tree.build(self.body_point, self.body_count[None], self.body_acceleration)
        for group in range(self.tree.group_count()):
            first, count, ax, ay, az = self.tree.group_acceleration(group, g, eps2)
            for u in range(count):
                k = self.tree.tree_order[first + u]
                a = vec3(ax[u], ay[u], az[u])
                self.body_acceleration[k] = a
                if kick != 0.0 and self.body_moved[k]:
                    self.pool.velocity[self.body_slot[k]] += kick * a

    @ti.func
    def _gravitate_direct(self, kick: float):
        """a_i = Σ_j F_ij / m_i for every body (tiled gather), then v_i += kick · a_i."""
        n = self.body_count[None]
        g, eps2 = ti.static(self.g, self.eps2)
        for b in range((n + BLOCK_BODIES - 1) // BLOCK_BODIES):
            first = b * BLOCK_BODIES
            for k in range(first, ti.min(first + BLOCK_BODIES, n)):
                self.body_acceleration[k] = vec3(0.0)
            groups = (ti.min(first + BLOCK_BODIES, n) - first + REGISTER_BODIES - 1) // REGISTER_BODIES
            for t in range((n + TILE_BODIES - 1) // TILE_BODIES):
                tile = t * TILE_BODIES
                last = ti.min(tile + TILE_BODIES, n)
                for gi in range(groups):
                    group = first + gi * REGISTER_BODIES
                    xi = ti.Matrix.zero(float, REGISTER_BODIES, 3)
                    mi = ti.Vector.zero(float, REGISTER_BODIES)
                    f = ti.Matrix.zero(float, REGISTER_BODIES, 3)
                    for u in ti.static(range(REGISTER_BODIES)):
                        if group + u < n:
                            q = self.body_point[group + u]
                            xi[u, 0], xi[u, 1], xi[u, 2], mi[u] = q[0], q[1], q[2], q[3]
                    for j in range(tile, last):
                        pj = self.body_point[j]
                        for u in ti.static(range(REGISTER_BODIES)):
                            # r_ij = x_j − x_i: exactly −r_ji, and |r|², m_i m_j symmetric.
                            rx, ry, rz = pj[0] - xi[u, 0], pj[1] - xi[u, 1], pj[2] - xi[u, 2]
                            s = pair_force_scalar(rx * rx + ry * ry + rz * rz, mi[u] * pj[3], g, eps2)
                            f[u, 0] += s * rx
                            f[u, 1] += s * ry
                            f[u, 2] += s * rz
                    for u in ti.static(range(REGISTER_BODIES)):
                        if group + u < n:
                            self.body_acceleration[group + u] += vec3(f[u, 0], f[u, 1], f[u, 2])
            for k in range(first, ti.min(first + BLOCK_BODIES, n)):
                m = self.body_point[k][3]
                a = vec3(0.0)
                if m > 0.0:
                    a = self.body_acceleration[k] / m
                self.body_acceleration[k] = a
                if kick != 0.0 and self.body_moved[k]:
                    i = self.body_slot[k]
                    self.pool.velocity[i] += kick * a

    @ti.kernel
    def _force_pass(self, tree: ti.template()):
        self._gravitate(0.0, tree)

    @ti.kernel
    def _substep(self, t: float, tree: ti.template()):
        if ti.static(self.kick_after == 0.0):  # symplectic Euler: a(x_n), then the step
            self._gravitate(0.0, tree)
            self._move(t)
        else:  # velocity Verlet: half kick, step, a(x_{n+1}), half kick
            self._move(t)
            self._gravitate(ti.static(self.kick_after * self.dt), tree)

    # -- run ------------------------------------------------------------------

    def advance(self, t0: float) -> None:
        """One frame from ``t0`` [s]: compact, then one launch per substep (velocity Verlet
        adds a force pass at the start: substeps + 1 force passes, against substeps). The
        method is chosen for the frame from its living bodies (``Gravitation.method``)."""
        bodies = self._compact()
        if bodies == 0:
            return
        tree = self.tree is not None and self.spec.tree_for(bodies)
        if self.kick_after != 0.0:
            self._force_pass(tree)  # a(x_0) for the first half kick
        for s in range(self.substeps):
            self._substep(t0 + s * self.dt, tree)

    def force_pass(self, tree: bool | None = None) -> np.ndarray:
        """Compact the living bodies and compute their accelerations at the present positions,
        moving nothing: by the tree if ``tree`` (the scene's own choice for their number if
        ``None``). Returns :meth:`accelerations`."""
        bodies = self._compact()
        if tree is None:
            tree = self.tree is not None and self.spec.tree_for(bodies)
        if tree and self.tree is None:
            raise EmberError("this gravitation stage has no tree (method 'direct', or 'auto' with "
                             f"fewer than {TREE_FROM_BODIES} slots)")
        if bodies:
            self._force_pass(tree)
        return self.accelerations()

    def accelerations(self) -> np.ndarray:
        """(n, 3) float32 gravitational acceleration [m/s²] of the bodies at the last force pass,
        in body order (see :meth:`slots`)."""
        return self.body_acceleration.to_numpy()[: int(self.body_count[None])]

    def slots(self) -> np.ndarray:
        """(n,) int32 pool slots of the bodies, ascending."""
        return self.body_slot.to_numpy()[: int(self.body_count[None])]
