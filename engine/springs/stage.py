"""The spring-network stage: forces, integration and contacts of every network node.

The seed's cloth recipe, once per substep: for each particle apply gravity;
for each spring-damper compute and apply forces; for each triangle compute
and apply aerodynamic forces; then integrate. Nodes are coupled, so each
substep is one kernel launch of three top-level loops (Taichi puts a barrier
between them):

1. every spring's force, stored per spring;
2. every triangle's air force, stored per triangle;
3. every node gathers its springs' and triangles' forces through a fixed
   adjacency list (CSR), then integrates, follows its pin, and collides.

Gathering in a fixed order instead of scattering with float atomics makes
the result independent of thread scheduling, and every spring gives its two
ends exactly opposite forces, so momentum is conserved to rounding.

Network nodes occupy the pool's first slots, reserved at build time and never
returned to the free list; a node that goes non-finite is culled in place
and its springs fall silent.
"""

import math

import numpy as np
import taichi as ti

from ..forces.aerodynamics import triangle_air_force
from ..forces.spring import spring_damper_force
from ..pool import Counter, ParticlePool, SlotState
from .network import Keyframes, Oscillation

vec3 = ti.math.vec3

#: node_pin values: free nodes, and nodes held where they started.
FREE, FIXED = -1, -2

#: Node-substeps per frame up to which a frame runs serially in one launch.
#: Measured on 2 cores: the 49-node rope at 96 substeps took 20.3 ms a frame
#: launching per substep and 0.55 ms serially; the 1600-node cloth at 40
#: substeps 16.2 ms against 7.9 ms.
SERIAL_WORK_LIMIT = 100_000


def adjacency(count: int, items: np.ndarray):
    """CSR lists: for each node, the rows of ``items`` (k, c) that contain it, and where."""
    rows = np.repeat(np.arange(len(items)), items.shape[1])
    corners = np.tile(np.arange(items.shape[1]), len(items))
    nodes = items.ravel()
    order = np.lexsort((rows, nodes))  # by node, then by item: a fixed gather order
    start = np.zeros(count + 1, np.int32)
    np.add.at(start, nodes + 1, 1)
    return np.cumsum(start).astype(np.int32), rows[order].astype(np.int32), corners[order].astype(np.int32)


def _path_func(path):
    """``path(t) -> (offset [m], velocity [m/s])`` for a pin path."""
    if isinstance(path, Oscillation):
        amplitude, omega, phase = path.amplitude, 2.0 * math.pi * path.frequency, path.phase

        @ti.func
        def follow(t: ti.f32):
            angle = omega * t + phase
            return vec3(amplitude) * ti.sin(angle), vec3(amplitude) * (omega * ti.cos(angle))
        return follow
    assert isinstance(path, Keyframes)
    times, offsets, count = path.times, path.offsets, len(path.times)

    @ti.func
    def follow(t: ti.f32):
        offset = vec3(offsets[0])
        velocity = vec3(0.0)
        if t >= times[count - 1]:
            offset = vec3(offsets[count - 1])
        for k in ti.static(range(count - 1)):
            if times[k] <= t < times[k + 1]:
                rate = (vec3(offsets[k + 1]) - vec3(offsets[k])) / (times[k + 1] - times[k])
                offset = vec3(offsets[k]) + rate * (t - times[k])
                velocity = rate
        return offset, velocity
    return follow


@ti.data_oriented
class NetworkStage:
    """All of a scene's spring networks, concatenated; node k is pool slot k.

    Args:
        pool: the scene's pool, whose first ``node_count`` slots are the nodes.
        networks: the scene's :class:`SpringNetwork` values.
        kind_indices: each network's particle kind index.
        gravity: (3,) m/s²; air: :class:`engine.forces.Air`.
        colliders: ``collide(x, v) -> (x, v, hit)`` functions for nodes whose kind collides.
        node_drag: (node_count,) ½ ρ c_d a per node [kg/m] (point drag), or ``None``.
    """

    def __init__(self, pool: ParticlePool, networks, kind_indices, gravity, air, colliders, collides,
                 node_drag, substeps: int, dt: float):
        self.pool = pool
        self.networks = list(networks)
        self.substeps, self.dt = substeps, dt
        offsets = np.cumsum([0] + [n.node_count for n in networks])
        self.offsets = offsets
        self.node_count = int(offsets[-1])
        cat = lambda arrays: np.concatenate(arrays) if arrays else np.zeros(0)  # noqa: E731
        springs = cat([n.springs + o for n, o in zip(networks, offsets)]).reshape(-1, 2)
        triangles = cat([n.triangles + o for n, o in zip(networks, offsets)]).reshape(-1, 3)
        triangle_cd = cat([np.full(len(n.triangles), n.drag_coefficient) for n in networks])
        self.spring_count, self.triangle_count = len(springs), len(triangles)
        self.has_springs = self.spring_count > 0
        self.has_air = bool(self.triangle_count and (triangle_cd > 0).any() and air.density > 0)
        self.gravity = tuple(gravity)
        self.density = air.density
        self.wind_at = air.wind_func()
        self.colliders = colliders
        self.has_colliders = bool(colliders)
        self.has_drag = node_drag is not None
        self.springs_np, self.triangles_np = springs.astype(np.int64), triangles.astype(np.int64)

        n = max(self.node_count, 1)
        self.node_mass = ti.field(ti.f32, n)
        self.node_home = ti.Vector.field(3, ti.f32, n)  # starting position: the origin of pin paths
        self.node_pin = ti.field(ti.i32, n)
        self.node_collides = ti.field(ti.u8, n)
        self.node_force = ti.Vector.field(3, ti.f32, n)
        self.node_mass.from_numpy(cat([n.masses for n in networks]).astype(np.float32))
        self.node_home.from_numpy(cat([n.positions for n in networks]).astype(np.float32).reshape(-1, 3))
        self.node_collides.from_numpy(np.asarray(collides, np.uint8).reshape(-1) if self.node_count
                                      else np.zeros(1, np.uint8))
        self.paths = []
        pin = np.full(n, FREE, np.int32)
        release = np.full(n, 3.0e38, np.float32)
        for network, offset in zip(networks, offsets):
            for p in network.pins:
                index = np.asarray(p.indices, np.int64) + offset
                if p.path is None:
                    pin[index] = FIXED
                else:
                    pin[index] = len(self.paths)
                    self.paths.append(_path_func(p.path))
                if p.release is not None:
                    release[index] = p.release
        self.node_pin.from_numpy(pin)
        self.node_release = ti.field(ti.f32, n)  # time a pin lets go [s]
        self.node_release.from_numpy(release)
        if self.has_drag:
            self.node_drag = ti.field(ti.f32, n)
            self.node_drag.from_numpy(np.asarray(node_drag, np.float32))

        m = max(self.spring_count, 1)
        self.spring_ends = ti.Vector.field(2, ti.i32, m)
        self.spring_rest = ti.field(ti.f32, m)
        self.spring_k = ti.field(ti.f32, m)
        self.spring_kd = ti.field(ti.f32, m)
        self.spring_force = ti.Vector.field(3, ti.f32, m)
        if self.has_springs:
            self.spring_ends.from_numpy(springs.astype(np.int32))
            self.spring_rest.from_numpy(cat([x.rest_lengths for x in networks]).astype(np.float32))
            self.spring_k.from_numpy(cat([x.stiffness for x in networks]).astype(np.float32))
            self.spring_kd.from_numpy(cat([x.damping for x in networks]).astype(np.float32))
            start, rows, corners = adjacency(self.node_count, springs)
            self.node_spring_start = ti.field(ti.i32, len(start))
            self.node_spring_start.from_numpy(start)
            self.node_spring = ti.field(ti.i32, len(rows))
            self.node_spring.from_numpy(rows)
            # The first end receives +f, the second -f.
            self.node_spring_sign = ti.field(ti.f32, len(rows))
            self.node_spring_sign.from_numpy(np.where(corners == 0, 1.0, -1.0).astype(np.float32))

        t = max(self.triangle_count, 1)
        self.triangle_nodes = ti.Vector.field(3, ti.i32, t)
        self.triangle_cd = ti.field(ti.f32, t)
        self.triangle_force = ti.Vector.field(3, ti.f32, t)
        if self.triangle_count:
            self.triangle_nodes.from_numpy(triangles.astype(np.int32))
            self.triangle_cd.from_numpy(triangle_cd.astype(np.float32))
        if self.has_air:
            start, rows, _corners = adjacency(self.node_count, triangles)
            self.node_triangle_start = ti.field(ti.i32, len(start))
            self.node_triangle_start.from_numpy(start)
            self.node_triangle = ti.field(ti.i32, len(rows))
            self.node_triangle.from_numpy(rows)

    def place_nodes(self, initializers: list, kind_of_node: np.ndarray) -> None:
        """Write every node into its reserved slot with its kind's creation rule,
        the network's position, velocity and mass, and serial = node index."""
        self._node_kind = ti.field(ti.i32, max(self.node_count, 1))
        self._node_velocity = ti.Vector.field(3, ti.f32, max(self.node_count, 1))
        if self.node_count:
            self._node_kind.from_numpy(kind_of_node.astype(np.int32))
            self._node_velocity.from_numpy(np.concatenate([n.velocities for n in self.networks]).astype(np.float32))
        self._initializers = sorted(initializers.items())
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

    def stage_names(self) -> list[str]:
        names = [f"springs: {self.spring_count} spring-dampers over {self.node_count} nodes (gathered, race-free)"]
        if self.has_air:
            names.append(f"springs: aerodynamics on {self.triangle_count} triangles")
        if self.paths or (self.node_pin.to_numpy() == FIXED).any():
            names.append("springs: pins")
        names.append("springs: integrate: symplectic-euler")
        if self.has_colliders:
            names.append("springs: collide")
        return names

    # -- force evaluation ---------------------------------------------------

    @ti.func
    def _alive(self, i: ti.i32) -> ti.i32:
        return self.pool.state[i] == SlotState.ALIVE

    @ti.func
    def compute_spring_forces(self, x: ti.template(), v: ti.template()):
        """Loop 1: the seed's spring-damper force of every spring, into ``spring_force``."""
        for s in range(self.spring_count):
            a, b = self.spring_ends[s][0], self.spring_ends[s][1]
            f = vec3(0.0)
            if self._alive(a) and self._alive(b):
                f = spring_damper_force(x[a], x[b], v[a], v[b], self.spring_rest[s], self.spring_k[s],
                                        self.spring_kd[s])
            self.spring_force[s] = f

    @ti.func
    def compute_triangle_forces(self, x: ti.template(), v: ti.template(), t: ti.f32):
        """Loop 2: each triangle's air force, from its vertices' mean velocity relative to the wind."""
        for k in range(self.triangle_count):
            a, b, c = self.triangle_nodes[k][0], self.triangle_nodes[k][1], self.triangle_nodes[k][2]
            f = vec3(0.0)
            if self._alive(a) and self._alive(b) and self._alive(c):
                centre = (x[a] + x[b] + x[c]) / 3.0
                v_rel = (v[a] + v[b] + v[c]) / 3.0 - self.wind_at(centre, t)
                f = triangle_air_force(x[a], x[b], x[c], v_rel, self.density, self.triangle_cd[k])
            self.triangle_force[k] = f

    @ti.func
    def gathered_force(self, i: ti.i32) -> vec3:
        """Gravity plus node ``i``'s share of the stored spring and triangle forces [N]."""
        f = self.node_mass[i] * vec3(self.gravity)
        if ti.static(self.has_springs):
            for k in range(self.node_spring_start[i], self.node_spring_start[i + 1]):
                f += self.node_spring_sign[k] * self.spring_force[self.node_spring[k]]
        if ti.static(self.has_air):
            for k in range(self.node_triangle_start[i], self.node_triangle_start[i + 1]):
                f += self.triangle_force[self.node_triangle[k]] / 3.0
        return f

    @ti.func
    def pin_target(self, i: ti.i32, t: ti.f32):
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
        if ti.math.isnan(x).any() or ti.math.isinf(x).any() or ti.math.isnan(v).any() or ti.math.isinf(v).any():
            self.pool.state[i] = ti.u8(SlotState.CULLED)
            ti.atomic_add(self.pool.counters[Counter.NONFINITE], 1)
        else:
            self.pool.position[i] = x
            self.pool.velocity[i] = v

    @ti.kernel
    def _evaluate_forces(self, t: ti.f32):
        p = self.pool
        if ti.static(self.has_springs):
            self.compute_spring_forces(p.position, p.velocity)
        if ti.static(self.has_air):
            self.compute_triangle_forces(p.position, p.velocity, t)
        for i in range(self.node_count):
            self.node_force[i] = self.gathered_force(i)

    def node_forces(self, t: float = 0.0) -> np.ndarray:
        """(node_count, 3) total force on every node now [N]: gravity, springs and air."""
        self._evaluate_forces(t)
        return self.node_force.to_numpy()[: self.node_count]

    # -- the substep --------------------------------------------------------

    @ti.func
    def _substep(self, t: ti.f32, first: ti.i32):
        """One symplectic-Euler substep of every network from time ``t`` [s]."""
        p = self.pool
        dt = ti.static(self.dt)
        if ti.static(self.has_springs):
            self.compute_spring_forces(p.position, p.velocity)
        if ti.static(self.has_air):
            self.compute_triangle_forces(p.position, p.velocity, t)
        for i in range(self.node_count):
            if self._alive(i):
                if ti.static(p.has_previous_position):
                    if first:
                        p.previous_position[i] = p.position[i]
                x, v = p.position[i], p.velocity[i]
                if self.node_pin[i] != FREE and t < self.node_release[i]:
                    x, v = self.pin_target(i, t + dt)
                else:
                    v += self.gathered_force(i) / self.node_mass[i] * dt
                    if ti.static(self.has_drag):
                        relative = v - self.wind_at(x, t)
                        v -= relative - relative / (1.0 + self.node_drag[i] / self.node_mass[i] * relative.norm() * dt)
                    x += v * dt
                self.finish_node(i, x, v)
                if ti.static(p.has_age):
                    p.age[i] += dt

    @ti.kernel
    def substep(self, t: ti.f32, first: ti.i32):
        """One substep, its three loops parallel."""
        self._substep(t, first)

    @ti.kernel
    def _frame_serial(self, t0: ti.f32):
        """Every substep of a frame in one launch, on one thread."""
        ti.loop_config(serialize=True)
        for s in range(self.substeps):
            self._substep(t0 + s * self.dt, ti.i32(s == 0))

    def advance(self, t0: float) -> None:
        """One frame from ``t0`` [s].

        Small networks run the whole frame serially in one launch: a launch
        costs 20-130 µs here (``shared/NOTES.md``), more than a substep of a
        few thousand nodes. Large ones launch once per substep, in parallel.
        """
        if self.node_count * self.substeps <= SERIAL_WORK_LIMIT:
            self._frame_serial(t0)
        else:
            for s in range(self.substeps):
                self.substep(t0 + s * self.dt, int(s == 0))

    # -- health ---------------------------------------------------------------

    def node_positions(self) -> np.ndarray:
        """(node_count, 3) positions in insertion order (networks concatenated)."""
        return self.pool.position.to_numpy()[: self.node_count]

    def max_stretch(self) -> float:
        """Largest relative spring extension (|r1 − r2| − l) / l over every network."""
        x = self.node_positions()
        return max((n.stretch(x[o:o + n.node_count]) for n, o in zip(self.networks, self.offsets)), default=0.0)
