"""The spring-network stage: forces, integration and contacts of every network node.

The seed's cloth recipe, once per substep: for each particle apply gravity;
for each spring-damper compute and apply forces; for each triangle compute
and apply aerodynamic forces; then integrate. Nodes are coupled, so each
substep is one kernel launch of three top-level loops (Taichi puts a barrier
between them):

1. every spring's force, stored per spring;
2. every triangle's air force, stored per triangle;
3. every node gathers its springs' and triangles' forces through a fixed
   adjacency list (CSR), then integrates, follows its pin, and collides;
4. only for networks with ``self_collision``: nodes are binned in a hash
   grid and pushed a thickness apart (:mod:`engine.sim.springs.self_collision`).

How step 3 integrates is the integrator's network solver
(:mod:`engine.sim.integrate.network_solver`): it owns whatever scratch its
scheme needs and gives the stage the substep it fuses with its own loops.
The stage itself is built from a :class:`~engine.sim.springs.topology.NetworkTopology`
(what the networks are) and a :class:`NetworkEnvironment` (what acts on them).

Gathering in a fixed order instead of scattering with float atomics makes
the result independent of thread scheduling, and every spring gives its two
ends exactly opposite forces, so momentum is conserved to rounding.

Network nodes occupy the pool's first slots, reserved at build time and never
returned to the free list; a node that goes non-finite is culled in place
and its springs fall silent.
"""

from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine.sim import fields
from engine.sim.forces.aerodynamics import triangle_air_force
from engine.sim.forces.drag import Air, drag_acceleration, drag_jacobian, drag_relax
from engine.sim.forces.spring import spring_damper_force
from engine.sim.forces.terms import EXPLICIT_DRAG_LIMIT
from engine.sim.health import is_finite_state
from engine.sim.integrate import SymplecticEuler
from engine.sim.pool import Counter, ParticlePool, SlotState
from engine.sim.precision import numpy_dtype
from engine.sim.springs.self_collision import SelfCollisionStage
from engine.sim.springs.topology import FIXED, FREE, NetworkTopology, adjacency

vec3 = ti.math.vec3
mat3 = ti.math.mat3

#: Node-substeps per frame up to which a frame runs serially in one launch.
#: Measured on 2 cores: the 49-node rope at 96 substeps took 20.3 ms a frame
#: launching per substep and 0.55 ms serially; the 1600-node cloth at 40
#: substeps 16.2 ms against 7.9 ms.
SERIAL_WORK_LIMIT = 100_000
#: Networks this small always run serially, however many steps are asked for.
SERIAL_NODE_LIMIT = 64

#: The stage's own fields, one element per node, spring or triangle (the
#: solver's scratch and self-collision's fields are theirs).
NODE_FIELDS = (
    fields.FieldSpec("node_mass", float),
    fields.FieldSpec("node_home", float, (3,)),  # starting position: the origin of pin paths
    fields.FieldSpec("node_pin", ti.i32),
    fields.FieldSpec("node_release", float),  # time a pin lets go [s]
    fields.FieldSpec("node_collides", ti.u8),
    fields.FieldSpec("node_force", float, (3,)),
    fields.FieldSpec("_node_kind", ti.i32),
    fields.FieldSpec("_node_velocity", float, (3,)),
)
#: Only where some node's kind has drag.
NODE_DRAG = fields.FieldSpec("node_drag", float)
SPRING_FIELDS = (
    fields.FieldSpec("spring_ends", ti.i32, (2,)),
    fields.FieldSpec("spring_rest", float),
    fields.FieldSpec("spring_k", float),
    fields.FieldSpec("spring_kd", float),
    fields.FieldSpec("spring_force", float, (3,)),
)
TRIANGLE_FIELDS = (
    fields.FieldSpec("triangle_nodes", ti.i32, (3,)),
    fields.FieldSpec("triangle_cd", float),
    fields.FieldSpec("triangle_force", float, (3,)),
)


@dataclass(frozen=True)
class NetworkEnvironment:
    """What acts on the nodes from outside their networks.

    Attributes:
        gravity: (3,) acceleration [m/s²].
        air: the scene's :class:`~engine.sim.forces.Air` (density [kg/m³] and wind).
        colliders: ``collide(x, v) -> (x, v, hit)`` functions, for nodes whose kind collides.
        field_terms: :class:`~engine.sim.forces.terms.AccelerationTerm` values acting on
            every node (attractors, ...).
    """

    gravity: tuple[float, float, float]
    air: Air
    colliders: tuple = ()
    field_terms: tuple = ()


@ti.data_oriented
class NetworkStage:
    """All of a scene's spring networks, concatenated; node k is pool slot k.

    Args:
        pool: the scene's pool, whose first ``topology.node_count`` slots are the nodes.
        topology: the networks' nodes, springs, triangles and pins.
        environment: gravity, air, colliders and force fields.
        substeps: substeps per frame; dt: the substep [s].
        integrator: one of :data:`engine.sim.integrate.INTEGRATORS`; its network
            solver allocates the scratch it needs.
    """

    def __init__(self, pool: ParticlePool, topology: NetworkTopology, environment: NetworkEnvironment, *,
                 substeps: int, dt: float, integrator=SymplecticEuler()):
        self.pool = pool
        self.topology = topology
        self.integrator = integrator
        self.substeps, self.dt = substeps, dt
        self.node_count = topology.node_count
        self.spring_count, self.triangle_count = topology.spring_count, topology.triangle_count
        self.has_springs = self.spring_count > 0
        self.has_air = self.feels_air(topology, environment.air)
        self.gravity = tuple(environment.gravity)
        self.density = environment.air.density
        self.wind_at = environment.air.wind_func()
        self.colliders = list(environment.colliders)
        self.has_colliders = bool(self.colliders)
        self.field_terms = list(environment.field_terms)
        self.has_drag = topology.node_drag is not None
        #: Whether any internal force depends on velocity (dampers, air).
        self.velocity_dependent = bool(self.has_springs and (topology.spring_damping > 0).any()) or self.has_air
        fields.allocate(self, self.layout(topology, environment.air))
        self._fill_nodes()
        self._fill_springs()
        self._fill_triangles()
        self.paths = [path.follow_func() for path in topology.pin_paths]
        self.has_self_collision = topology.has_self_collision
        if self.has_self_collision:
            self.self_collision = SelfCollisionStage(self, *topology.self_collision_nodes())
        self.solver = integrator.network_solver(self)
        self._integrator_substep = self.solver.substep_func()

    @staticmethod
    def feels_air(topology: NetworkTopology, air: Air) -> bool:
        """Whether air pushes on the networks: some triangle has drag and the air has density."""
        return bool(topology.triangle_count and (topology.triangle_cd > 0).any() and air.density > 0)

    @staticmethod
    def layout(topology: NetworkTopology, air: Air) -> list:
        """The stage's own fields for ``topology`` under ``air``, as (FieldSpec, shape) pairs."""
        n, springs, triangles = topology.node_count, topology.spring_ends, topology.triangle_nodes
        layout = [(spec, n) for spec in NODE_FIELDS]
        if topology.node_drag is not None:
            layout.append((NODE_DRAG, n))
        layout += [(spec, max(len(springs), 1)) for spec in SPRING_FIELDS]
        if len(springs):
            # Each node's springs as a CSR list (topology.adjacency: n + 1 starts, a row per spring
            # end) with the sign of its end.
            layout += [(fields.FieldSpec("node_spring_start", ti.i32), n + 1),
                       (fields.FieldSpec("node_spring", ti.i32), springs.size),
                       (fields.FieldSpec("node_spring_sign", float), springs.size)]
        layout += [(spec, max(len(triangles), 1)) for spec in TRIANGLE_FIELDS]
        if NetworkStage.feels_air(topology, air):  # each node's triangles, likewise
            layout += [(fields.FieldSpec("node_triangle_start", ti.i32), n + 1),
                       (fields.FieldSpec("node_triangle", ti.i32), triangles.size)]
        return layout

    def _fill_nodes(self) -> None:
        """Per-node constants: mass, starting state, kind, pin, collision and drag."""
        top = self.topology
        fields.fill(self.node_mass, top.node_mass)
        fields.fill(self.node_home, top.node_position)
        fields.fill(self.node_pin, top.node_pin)
        fields.fill(self.node_release, top.node_release)
        fields.fill(self.node_collides, top.node_collides)
        fields.fill(self._node_kind, top.node_kind)
        fields.fill(self._node_velocity, top.node_velocity)
        if self.has_drag:
            fields.fill(self.node_drag, top.node_drag)

    def _fill_springs(self) -> None:
        """Spring constants, and each node's springs as a CSR list with the sign of its end."""
        top = self.topology
        if not self.has_springs:
            return
        fields.fill(self.spring_ends, top.spring_ends)
        fields.fill(self.spring_rest, top.spring_rest)
        fields.fill(self.spring_k, top.spring_stiffness)
        fields.fill(self.spring_kd, top.spring_damping)
        start, rows, corners = adjacency(self.node_count, top.spring_ends)
        fields.fill(self.node_spring_start, start)
        fields.fill(self.node_spring, rows)
        # The first end receives +f, the second -f.
        fields.fill(self.node_spring_sign, np.where(corners == 0, 1.0, -1.0).astype(numpy_dtype()))

    def _fill_triangles(self) -> None:
        """Triangles and their drag coefficients; with air, each node's triangles as a CSR list."""
        top = self.topology
        if self.triangle_count:
            fields.fill(self.triangle_nodes, top.triangle_nodes)
            fields.fill(self.triangle_cd, top.triangle_cd)
        if self.has_air:
            start, rows, _corners = adjacency(self.node_count, top.triangle_nodes)
            fields.fill(self.node_triangle_start, start)
            fields.fill(self.node_triangle, rows)

    @property
    def offsets(self) -> np.ndarray:
        """(networks + 1,) int64: each network's first node; the last is ``node_count``."""
        return self.topology.offsets

    def place_nodes(self, initializers: dict) -> None:
        """Write every node into its reserved slot with its kind's creation rule
        (``initializers``: kind index -> initialize), the network's position,
        velocity and mass, and serial = node index."""
        self._initializers = sorted(initializers.items())
        self._place()

    def restore_nodes(self) -> None:
        """Put every node back where :meth:`place_nodes` put it, alive."""
        self._place()

    @ti.kernel
    def _place(self):
        p = self.pool
        for i in range(self.node_count):
            for kind, initialize in ti.static(self._initializers):
                if self._node_kind[i] == kind:
                    initialize(i, ti.u32(i), ti.u32(i), self.node_home[i], self._node_velocity[i], 0.0)
            p.mass[i] = self.node_mass[i]
        for _ in range(1):
            p.counters[Counter.SPAWNED] = self.node_count
            p.counters[Counter.SERIAL] = self.node_count

    def state_fields(self) -> dict[str, ti.Field]:
        """None of its own: node positions, velocities and ages live in the pool; pins let
        go by time, not by a flag; masses, springs, pins and triangles are fixed at build;
        forces, the integrator's and self-collision's fields are rewritten every substep."""
        return {}

    def stage_names(self) -> list[str]:
        names = [f"springs: {self.spring_count} spring-dampers over {self.node_count} nodes (gathered, race-free)"]
        if self.has_air:
            names.append(f"springs: aerodynamics on {self.triangle_count} triangles")
        if self.paths or (self.topology.node_pin == FIXED).any():
            names.append("springs: pins")
        names.append(f"springs: integrate: {self.integrator.name}")
        if self.has_colliders:
            names.append("springs: collide")
        if self.has_self_collision:
            names.append(self.self_collision.stage_name())
        return names

    # -- what network solvers call (engine.sim.integrate.network_solver) ------

    @ti.func
    def alive(self, i: ti.i32) -> ti.i32:
        return self.pool.state[i] == SlotState.ALIVE

    @ti.func
    def driven(self, i: ti.i32, t: float) -> ti.i32:
        """Node i follows its pin at time t (pinned and not yet released)."""
        return self.node_pin[i] != FREE and t < self.node_release[i]

    @ti.func
    def compute_forces(self, x: ti.template(), v: ti.template(), t: float):
        """The network's internal forces for state (x, v) at time t, stored per spring and triangle."""
        if ti.static(self.has_springs):
            self.compute_spring_forces(x, v)
        if ti.static(self.has_air):
            self.compute_triangle_forces(x, v, t)

    @ti.func
    def compute_spring_forces(self, x: ti.template(), v: ti.template()):
        """The seed's spring-damper force of every spring, into ``spring_force``."""
        for s in range(self.spring_count):
            a, b = self.spring_ends[s][0], self.spring_ends[s][1]
            f = vec3(0.0)
            if self.alive(a) and self.alive(b):
                f = spring_damper_force(x[a], x[b], v[a], v[b], self.spring_rest[s], self.spring_k[s],
                                        self.spring_kd[s])
            self.spring_force[s] = f

    @ti.func
    def compute_triangle_forces(self, x: ti.template(), v: ti.template(), t: float):
        """Each triangle's air force, from its vertices' mean velocity relative to the wind."""
        for k in range(self.triangle_count):
            a, b, c = self.triangle_nodes[k][0], self.triangle_nodes[k][1], self.triangle_nodes[k][2]
            f = vec3(0.0)
            if self.alive(a) and self.alive(b) and self.alive(c):
                centre = (x[a] + x[b] + x[c]) / 3.0
                v_rel = (v[a] + v[b] + v[c]) / 3.0 - self.wind_at(centre, t)
                f = triangle_air_force(x[a], x[b], x[c], v_rel, self.density, self.triangle_cd[k])
            self.triangle_force[k] = f

    @ti.func
    def force_on(self, i: ti.i32, x: ti.template(), t: float) -> vec3:
        """Node i's force [N]: gravity, force fields at x[i], and its share of the stored
        spring and triangle forces (call :meth:`compute_forces` first)."""
        m = self.node_mass[i]
        f = m * vec3(self.gravity)
        for term in ti.static(self.field_terms):
            f += m * term.accelerate(x[i], vec3(0.0), m, t)
        if ti.static(self.has_springs):
            for k in range(self.node_spring_start[i], self.node_spring_start[i + 1]):
                f += self.node_spring_sign[k] * self.spring_force[self.node_spring[k]]
        if ti.static(self.has_air):
            for k in range(self.node_triangle_start[i], self.node_triangle_start[i + 1]):
                f += self.triangle_force[self.node_triangle[k]] / 3.0
        return f

    @ti.func
    def field_jacobian(self, i: ti.i32, x: vec3, v: vec3, t: float) -> mat3:
        """∂a/∂x of the force fields at node i [1/s²]."""
        j = mat3(0.0)
        for term in ti.static(self.field_terms):
            j += term.jacobian_x(x, v, self.node_mass[i], t)
        return j

    @ti.func
    def _drag_k(self, i: ti.i32) -> float:
        k = 0.0
        if ti.static(self.has_drag):
            k = self.node_drag[i] / self.node_mass[i]
        return k

    @ti.func
    def drag_explicit(self, i: ti.i32, x: vec3, v: vec3, t: float) -> vec3:
        """Node i's point-drag acceleration [m/s²] (zero without drag)."""
        a = vec3(0.0)
        if ti.static(self.has_drag):
            a = drag_acceleration(v - self.wind_at(x, t), self._drag_k(i))
        return a

    @ti.func
    def drag_relax(self, i: ti.i32, x: vec3, v: vec3, t: float, dt: float) -> vec3:
        """Node i's velocity after an exact drag sub-step of dt."""
        if ti.static(self.has_drag):
            wind = self.wind_at(x, t)
            v = wind + drag_relax(v - wind, self._drag_k(i), dt)
        return v

    @ti.func
    def drag_stiff(self, i: ti.i32, x: vec3, v: vec3, t: float, dt: float) -> ti.i32:
        """Whether explicit drag would be unsafe for node i over dt."""
        stiff = 0
        if ti.static(self.has_drag):
            stiff = self._drag_k(i) * (v - self.wind_at(x, t)).norm() * dt > EXPLICIT_DRAG_LIMIT
        return stiff

    @ti.func
    def drag_jacobian(self, i: ti.i32, x: vec3, v: vec3, t: float) -> mat3:
        j = mat3(0.0)
        if ti.static(self.has_drag):
            j = drag_jacobian(v - self.wind_at(x, t), self._drag_k(i))
        return j

    @ti.func
    def pin_target(self, i: ti.i32, t: float):
        """Where a pinned node must be at time ``t``, and its velocity."""
        home = self.node_home[i]
        offset, velocity = vec3(0.0), vec3(0.0)
        for p, follow in ti.static(enumerate(self.paths)):
            if self.node_pin[i] == p:
                offset, velocity = follow(t)
        return home + offset, velocity

    @ti.func
    def finish_node(self, i: ti.i32, x: vec3, v: vec3):
        """Collide, guard against non-finite state, and store node ``i``."""
        if ti.static(self.has_colliders):
            if self.node_collides[i]:
                for collide in ti.static(self.colliders):
                    x, v, _hit = collide(x, v)
        if is_finite_state(x, v):
            self.pool.position[i] = x
            self.pool.velocity[i] = v
        else:
            self.pool.state[i] = ti.u8(SlotState.CULLED)
            ti.atomic_add(self.pool.counters[Counter.NONFINITE], 1)

    @ti.func
    def update_nodes(self, t: float, dt: float, update: ti.template()):
        """The loop every one-stage integrator shares: pinned nodes follow their
        pins, free ones take ``update(i, x, v, t, dt) -> (x, v)``, then all collide
        and are stored."""
        p = self.pool
        for i in range(self.node_count):
            if self.alive(i):
                x, v = p.position[i], p.velocity[i]
                if self.driven(i, t):
                    x, v = self.pin_target(i, t + dt)
                else:
                    x, v = update(i, x, v, t, dt)
                self.finish_node(i, x, v)

    @ti.kernel
    def _evaluate_forces(self, t: float):
        p = self.pool
        self.compute_forces(p.position, p.velocity, t)
        for i in range(self.node_count):
            self.node_force[i] = self.force_on(i, p.position, t)

    def node_forces(self, t: float = 0.0) -> np.ndarray:
        """(node_count, 3) total force on every node now [N]: gravity, fields, springs and air."""
        self._evaluate_forces(t)
        return self.node_force.to_numpy()[: self.node_count]

    # -- the substep --------------------------------------------------------

    @ti.func
    def _begin(self, first: ti.i32):
        p = self.pool
        if ti.static(p.has_previous_position):
            for i in range(self.node_count):
                if first:
                    p.previous_position[i] = p.position[i]

    @ti.func
    def _end(self, dt: float):
        p = self.pool
        if ti.static(p.has_age):
            for i in range(self.node_count):
                p.age[i] += dt

    @ti.kernel
    def substep(self, t: float, dt: float, first: ti.i32):
        """One substep, its loops parallel."""
        self._begin(first)
        self._integrator_substep(t, dt)
        self._collide_self(t + dt)
        self._end(dt)

    @ti.kernel
    def _steps_serial(self, t0: float, dt: float, count: ti.i32):
        """``count`` substeps in one launch, on one thread."""
        ti.loop_config(serialize=True)
        for s in range(count):
            self._begin(ti.i32(s == 0))
            self._integrator_substep(t0 + s * dt, dt)
            self._collide_self(t0 + (s + 1) * dt)
            self._end(dt)

    @ti.func
    def _collide_self(self, t: float):
        """Self-collision after the integration of a substep that ends at time t [s]."""
        if ti.static(self.has_self_collision):
            self.self_collision.resolve(t)

    @ti.kernel
    def _collide_self_kernel(self, t: float):
        self._collide_self(t)

    @ti.kernel
    def begin_substep(self, first: ti.i32):
        """What precedes a substep's integration, as its own launch (``first``: 1 for a frame's first)."""
        self._begin(first)

    @ti.kernel
    def _end_kernel(self, dt: float):
        self._end(dt)

    def end_substep(self, t: float, dt: float) -> None:
        """What follows the integration of a substep of ``dt`` that ends at ``t`` [s], in its own launches."""
        if self.has_self_collision:
            self._collide_self_kernel(t)
        self._end_kernel(dt)

    def run_in_one_launch(self, t0: float, dt: float, count: int) -> None:
        """``count`` steps of ``dt`` [s] from ``t0`` in one launch on one thread, whatever the size:
        what the integrator report times, so that its time is the method's work and not launches."""
        self._steps_serial(t0, dt, count)

    def run(self, t0: float, dt: float, count: int) -> None:
        """``count`` steps of ``dt`` [s] from time ``t0``; serial in one launch while small,
        otherwise in parallel as the integrator's solver launches them."""
        if self.node_count * count <= SERIAL_WORK_LIMIT or self.node_count <= SERIAL_NODE_LIMIT:
            self._steps_serial(t0, dt, count)
        else:
            self.solver.parallel_steps(t0, dt, count)

    def advance(self, t0: float) -> None:
        """One frame from ``t0`` [s].

        Small networks run the whole frame serially in one launch: a launch
        costs 20-130 µs here (``shared/NOTES.md``), more than a substep of a
        few thousand nodes. Large ones launch once per substep, in parallel
        (and once per conjugate-gradient iteration for backward Euler).
        """
        self.run(t0, self.dt, self.substeps)

    # -- health ---------------------------------------------------------------

    def node_positions(self) -> np.ndarray:
        """(node_count, 3) positions in insertion order (networks concatenated)."""
        return self.pool.position.to_numpy()[: self.node_count]

    def energy(self) -> float:
        """Kinetic + spring + gravitational potential energy of every living node [J]."""
        x = self.node_positions().astype(np.float64)
        v = self.pool.velocity.to_numpy()[: self.node_count].astype(np.float64)
        alive = self.pool.state.to_numpy()[: self.node_count] == SlotState.ALIVE
        networks = self.topology.networks
        m = np.concatenate([n.masses for n in networks]) * alive
        energy = 0.5 * (m * (v * v).sum(axis=1)).sum() - (m * (x @ np.asarray(self.gravity))).sum()
        for network, offset in zip(networks, self.offsets):
            if len(network.springs):
                a, b = (network.springs + offset).T
                stretch = np.linalg.norm(x[a] - x[b], axis=1) - network.rest_lengths
                live = alive[a] & alive[b]
                energy += 0.5 * (network.stiffness * stretch**2)[live].sum()
        return float(energy)

    def max_stretch(self) -> float:
        """Largest relative spring extension (|r1 − r2| − l) / l over every network."""
        x = self.node_positions()
        return max((n.stretch(x[o:o + n.node_count]) for n, o in zip(self.topology.networks, self.offsets)),
                   default=0.0)
