"""Self-collision of spring networks: nodes kept at least a thickness apart.

The seed: "cloth colliding with itself is even trickier". Each node is a
ball of diameter ``thickness``; after every substep's integration, nodes
closer than that to a node that is not their neighbour in the mesh are
pushed apart and lose their approaching velocity:

* a position projection, each node of a pair moving its inverse-mass share
  of the overlap along the line between them (position-based dynamics,
  Müller et al., "Position Based Dynamics", 2007, eq. 9 for a distance
  constraint d >= h), averaged over a node's contacts as in Macklin et al.,
  "Unified Particle Physics for Real-Time Applications", 2014, section 4.2
  (Jacobi averaging, so a node in many contacts is not pushed many times);
* an inelastic velocity correction: the relative normal velocity of an
  approaching pair is removed in the same shares, and Coulomb friction
  takes off up to ``friction`` times that change from the tangential
  relative velocity (Bridson, Fedkiw and Anderson, "Robust Treatment of
  Collisions, Contact and Friction for Cloth Animation", 2002, section 7.2).

Why a projection and not a stiff penalty force: a penalty that stops a layer
falling onto another within a substep needs a stiffness whose explicit
stability limit (dt < 2/√(k/m)) would be tighter than the cloth's own
springs, and it would have to be evaluated at every stage of the multi-stage
integrators. The projection adds no stiffness, runs once per substep after
any integrator, and can only take kinetic energy out (the velocity change
opposes the approach).

Pairs that are neighbours in the mesh are left out: nodes of one network
whose rest distance is below the thickness, and nodes joined by a spring.
Candidates come from a :class:`~engine.sim.springs.hash_grid.HashGrid` with
cubes twice the largest thickness, searched over the 8 cubes nearest a node
in a fixed order; every node gathers its own correction (no scatter), so the
sums run in the same order on any number of threads.
"""

from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.sim import fields
from engine.sim.precision import numpy_dtype
from engine.sim.springs.hash_grid import HashGrid

vec3 = ti.math.vec3
ivec3 = ti.math.ivec3


@checks.suggest_keywords
@dataclass(frozen=True)
class SelfCollision:
    """Self-collision of a spring network.

    Attributes:
        thickness: the closest two non-neighbouring nodes may come [m];
            take about the rest spacing of the mesh, so that a layer cannot
            slip through the gaps between the nodes of another.
        friction: Coulomb coefficient μ in [0, 1] between layers.
    """

    thickness: float
    friction: float = 0.3

    def __post_init__(self):
        checks.positive("self_collision.thickness", self.thickness)
        checks.unit_interval("self_collision.friction", self.friction)


@ti.data_oriented
class SelfCollisionStage:
    """The self-collision of the nodes of a :class:`~engine.sim.springs.stage.NetworkStage`.

    Args:
        stage: the network stage (its pool, pins, springs and colliders are used).
        thickness: (node_count,) float, m; 0 for nodes of networks without self-collision.
        friction: (node_count,) float.
        group: (node_count,) int, the network each node belongs to.
    """

    def __init__(self, stage, thickness: np.ndarray, friction: np.ndarray, group: np.ndarray):
        self.stage = stage
        self.count = stage.node_count
        self.cell = float(thickness.max())
        self.node_thickness = fields.scalar(float, self.count)
        self.node_friction = fields.scalar(float, self.count)
        self.node_group = fields.scalar(ti.i32, self.count)
        fields.fill(self.node_thickness, thickness.astype(numpy_dtype()))
        fields.fill(self.node_friction, friction.astype(numpy_dtype()))
        fields.fill(self.node_group, group.astype(np.int32))
        self.correction_x = fields.vector(3, float, self.count)  # [m]
        self.correction_v = fields.vector(3, float, self.count)  # [m/s]
        # Cubes twice the largest thickness: every node within a thickness of x lies in the
        # 2 x 2 x 2 cubes nearest x, 8 lookups instead of 27 with cubes one thickness wide.
        self.grid = HashGrid(self.count, 2.0 * self.cell, self.member)
        self.has_springs = stage.has_springs
        if self.has_springs:
            # Each node's spring neighbours, sorted: a direct scan that stops past j.
            ends = stage.topology.spring_ends
            pairs = np.unique(np.concatenate([ends, ends[:, ::-1]]), axis=0)
            start = np.searchsorted(pairs[:, 0], np.arange(self.count + 1)).astype(np.int32)
            self.neighbour_start = fields.scalar(ti.i32, self.count + 1)
            self.neighbour = fields.scalar(ti.i32, len(pairs))
            fields.fill(self.neighbour_start, start)
            fields.fill(self.neighbour, pairs[:, 1].astype(np.int32))
        self.member_count = int((thickness > 0).sum())

    def stage_name(self) -> str:
        return (f"springs: self-collision of {self.member_count} nodes, thickness up to {self.cell:g} m "
                f"(hash grid by counting sort, gathered in index order; mesh neighbours left out)")

    @ti.func
    def member(self, i: ti.i32) -> ti.i32:
        return self.node_thickness[i] > 0.0 and self.stage.alive(i)

    @ti.func
    def joined(self, i: ti.i32, j: ti.i32) -> ti.i32:
        """Whether a spring joins nodes i and j."""
        found = 0
        if ti.static(self.has_springs):
            for k in range(self.neighbour_start[i], self.neighbour_start[i + 1]):
                other = self.neighbour[k]
                if other >= j:
                    found = ti.i32(other == j)
                    break
        return found

    @ti.func
    def inverse_mass(self, i: ti.i32, t: float) -> float:
        w = 1.0 / self.stage.node_mass[i]
        if self.stage.driven(i, t):
            w = 0.0  # pinned nodes follow their pins, whatever touches them
        return w

    @ti.func
    def resolve(self, t: float):
        """Push overlapping nodes apart at the end of a substep that ends at time t [s]."""
        p = self.stage.pool
        self.grid.rebuild(p.position)
        for i in range(self.count):
            dx, dv, contacts = vec3(0.0), vec3(0.0), 0
            if self.member(i):
                xi, vi, wi = p.position[i], p.velocity[i], self.inverse_mass(i, t)
                # The 2 x 2 x 2 cubes nearest x: toward the lower neighbour along an axis where x
                # lies in the lower half of its cube.
                scaled = xi / self.grid.cell
                ci = self.grid.point_cell[i]
                low = ci - ivec3(scaled - ti.cast(ci, float) < 0.5)
                for o in range(8):  # always in this order
                    c = low + ivec3(o % 2, (o // 2) % 2, o // 4)
                    b = self.grid.bucket_of(c)
                    for k in range(self.grid.bucket_start[b], self.grid.bucket_start[b + 1]):
                        j = self.grid.entries[k]
                        if j != i and all(self.grid.point_cell[j] == c):
                            h = 0.5 * (self.node_thickness[i] + self.node_thickness[j])
                            d = xi - p.position[j]
                            dist2 = d.dot(d)
                            if dist2 < h * h and dist2 > 1e-20 and not self.excluded(i, j, h):
                                wj = self.inverse_mass(j, t)
                                if wi + wj > 0.0:
                                    dist = ti.sqrt(dist2)
                                    n = d / dist  # from j to i
                                    share = wi / (wi + wj)
                                    dx += share * (h - dist) * n  # PBD distance constraint, Müller 2007 eq. 9
                                    v_rel = vi - p.velocity[j]
                                    closing = v_rel.dot(n)
                                    if closing < 0.0:
                                        dv_n = -closing * share  # inelastic: the approach stops
                                        dv += dv_n * n
                                        tangential = v_rel - closing * n
                                        speed_t = tangential.norm()
                                        if speed_t > 1e-12:  # Coulomb friction, Bridson et al. 2002 sec. 7.2
                                            mu = 0.5 * (self.node_friction[i] + self.node_friction[j])
                                            dv -= ti.min(mu * dv_n, share * speed_t) * tangential / speed_t
                                    contacts += 1
            if contacts > 0:
                dx /= contacts  # Jacobi averaging, Macklin et al. 2014 sec. 4.2
                dv /= contacts
            self.correction_x[i] = dx
            self.correction_v[i] = dv
        for i in range(self.count):
            if self.member(i):
                x = p.position[i] + self.correction_x[i]
                v = p.velocity[i] + self.correction_v[i]
                if ti.static(self.stage.has_colliders):  # a push must not put a node through a collider
                    if self.stage.node_collides[i]:
                        for collide in ti.static(self.stage.colliders):
                            x, v, _hit = collide(x, v)
                p.position[i] = x
                p.velocity[i] = v

    @ti.func
    def excluded(self, i: ti.i32, j: ti.i32, h: float) -> ti.i32:
        """Neighbours in the mesh: same network and closer than h at rest, or joined by a spring."""
        out = 0
        if self.node_group[i] == self.node_group[j]:
            home = self.stage.node_home[i] - self.stage.node_home[j]
            if home.dot(home) < h * h:
                out = 1
            elif self.joined(i, j):
                out = 1
        return out
