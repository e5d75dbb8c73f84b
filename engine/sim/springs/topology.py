"""Spring-network topology: builders for the usual networks, and a scene's networks joined.

The builders (:func:`rope`, :func:`cloth_grid`, :func:`soft_lattice`) each
return a :class:`~engine.sim.springs.network.SpringNetwork`. Springs come in
layers with their own constants, as the seed's "Bending Forces" slide
describes: structural springs between neighbours, shear springs across
diagonals, and bending springs that skip a node so that a sheet or a rope
resists folding.

:class:`NetworkTopology` concatenates a scene's networks into the arrays the
network stage uploads, and :func:`adjacency` gives the fixed per-node lists
through which nodes gather their springs' and triangles' forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine import checks
from engine.errors import EmberError
from engine.sim.precision import numpy_dtype
from engine.sim.springs.network import Pin, PinPath, SpringLayer, SpringNetwork, concatenate_layers

#: node_pin values: free nodes, and nodes held where they started (paths count from 0).
FREE, FIXED = -1, -2


def adjacency(count: int, items: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR lists of which rows of ``items`` touch each node.

    Args:
        count: number of nodes.
        items: (k, c) int node indices (springs c = 2, triangles c = 3).

    Returns:
        ``(start, rows, corners)``: (count + 1,) int32 offsets; node i's entries are
        ``start[i]:start[i + 1]`` of the (k c,) int32 ``rows`` (the item) and ``corners``
        (the node's column in it), ordered by item so every gather runs in a fixed order.
    """
    rows = np.repeat(np.arange(len(items)), items.shape[1])
    corners = np.tile(np.arange(items.shape[1]), len(items))
    nodes = items.ravel()
    order = np.lexsort((rows, nodes))  # by node, then by item: a fixed gather order
    start = np.zeros(count + 1, np.int32)
    np.add.at(start, nodes + 1, 1)
    return np.cumsum(start).astype(np.int32), rows[order].astype(np.int32), corners[order].astype(np.int32)


def _joined(arrays: list[np.ndarray], tail: tuple[int, ...], dtype) -> np.ndarray:
    """The arrays end to end as ``dtype``, shape (-1, *tail)."""
    return np.concatenate(arrays).astype(dtype).reshape((-1,) + tail)


@dataclass(frozen=True, eq=False)
class NetworkTopology:
    """A scene's spring networks end to end: node k of the result is pool slot k.

    Arrays have the dtypes the network stage's fields take. n nodes, m springs, t triangles.

    Attributes:
        networks: the :class:`SpringNetwork` values, in order.
        offsets: (networks + 1,) int64, each network's first node; the last is n.
        node_kind: (n,) int32 particle-kind index of each node.
        node_collides: (n,) uint8, 1 where the node's kind meets the scene's colliders.
        node_drag: (n,) float ½ ρ c_d a [kg/m] (point drag), or ``None`` when no kind has drag.
        node_mass: (n,) float [kg].
        node_position, node_velocity: (n, 3) float starting state [m], [m/s].
        node_pin: (n,) int32 :data:`FREE`, :data:`FIXED`, or an index into ``pin_paths``.
        node_release: (n,) float time a pin lets go [s] (3e38: never).
        pin_paths: the :class:`PinPath` of each moving pin, as ``node_pin`` indexes them.
        spring_ends: (m, 2) int32 node pairs.
        spring_rest, spring_stiffness, spring_damping: (m,) float [m], [N/m], [N·s/m].
        triangle_nodes: (t, 3) int32; triangle_cd: (t,) float drag coefficient.
    """

    networks: tuple[SpringNetwork, ...]
    offsets: np.ndarray
    node_kind: np.ndarray
    node_collides: np.ndarray
    node_drag: np.ndarray | None
    node_mass: np.ndarray
    node_position: np.ndarray
    node_velocity: np.ndarray
    node_pin: np.ndarray
    node_release: np.ndarray
    pin_paths: tuple[PinPath, ...]
    spring_ends: np.ndarray
    spring_rest: np.ndarray
    spring_stiffness: np.ndarray
    spring_damping: np.ndarray
    triangle_nodes: np.ndarray
    triangle_cd: np.ndarray

    @classmethod
    def from_networks(cls, networks, kinds, collides, drags=None) -> NetworkTopology:
        """Join ``networks`` (one or more), given per network its particle-kind index
        (``kinds``), whether its kind collides (``collides``) and its kind's point-drag
        factor ½ ρ c_d a [kg/m] (``drags``; ``None``: no kind has drag)."""
        networks = tuple(networks)
        offsets = np.cumsum([0] + [n.node_count for n in networks])

        def per_node(values, dtype):
            return _joined([np.full(n.node_count, value) for n, value in zip(networks, values)], (), dtype)

        node_pin, node_release, pin_paths = cls._pins(networks, offsets)
        return cls(
            networks=networks, offsets=offsets,
            node_kind=per_node(kinds, np.int32), node_collides=per_node(collides, np.uint8),
            node_drag=None if drags is None else per_node(drags, numpy_dtype()),
            node_mass=_joined([n.masses for n in networks], (), numpy_dtype()),
            node_position=_joined([n.positions for n in networks], (3,), numpy_dtype()),
            node_velocity=_joined([n.velocities for n in networks], (3,), numpy_dtype()),
            node_pin=node_pin, node_release=node_release, pin_paths=pin_paths,
            spring_ends=_joined([n.springs + o for n, o in zip(networks, offsets)], (2,), np.int32),
            spring_rest=_joined([n.rest_lengths for n in networks], (), numpy_dtype()),
            spring_stiffness=_joined([n.stiffness for n in networks], (), numpy_dtype()),
            spring_damping=_joined([n.damping for n in networks], (), numpy_dtype()),
            triangle_nodes=_joined([n.triangles + o for n, o in zip(networks, offsets)], (3,), np.int32),
            triangle_cd=_joined([np.full(len(n.triangles), n.drag_coefficient) for n in networks], (),
                                numpy_dtype()))

    @staticmethod
    def _pins(networks, offsets) -> tuple[np.ndarray, np.ndarray, tuple[PinPath, ...]]:
        """``(node_pin, node_release, pin_paths)``: every pin of every network, a path per moving pin."""
        count = int(offsets[-1])
        pin = np.full(count, FREE, np.int32)
        release = np.full(count, 3.0e38, numpy_dtype())
        paths = []
        for network, offset in zip(networks, offsets):
            for p in network.pins:
                index = np.asarray(p.indices, np.int64) + offset
                if p.path is None:
                    pin[index] = FIXED
                else:
                    pin[index] = len(paths)
                    paths.append(p.path)
                if p.release is not None:
                    release[index] = p.release
        return pin, release, tuple(paths)

    @property
    def node_count(self) -> int:
        return int(self.offsets[-1])

    @property
    def spring_count(self) -> int:
        return len(self.spring_ends)

    @property
    def triangle_count(self) -> int:
        return len(self.triangle_nodes)

    @property
    def has_self_collision(self) -> bool:
        return any(n.self_collision is not None for n in self.networks)

    def self_collision_nodes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n,) float64 thickness [m] and friction of each node (0 in networks without
        self-collision), and (n,) int64 the network each node belongs to."""
        def value(get):
            return np.concatenate([np.full(n.node_count, get(n.self_collision) if n.self_collision else 0.0)
                                   for n in self.networks])

        group = np.concatenate([np.full(n.node_count, k) for k, n in enumerate(self.networks)])
        return value(lambda c: c.thickness), value(lambda c: c.friction), group


def rope(kind: str, start, end, segments: int, mass: float, stretch: SpringLayer,
         bending: SpringLayer | None = None, end_mass: float = 0.0, pins=(), look=None,
         name: str = "rope") -> SpringNetwork:
    """A chain of ``segments`` links from ``start`` to ``end`` [m].

    Args:
        mass: total mass of the rope [kg], shared equally by its nodes.
        stretch: the links' springs.
        bending: springs spanning two links (stiffness against bending).
        end_mass: extra mass hung on the last node [kg] (a weight).
        pins: :class:`Pin` values; node 0 is the ``start`` end.
    """
    checks.count("rope.segments", segments, minimum=1)
    start, end = np.array(checks.vec3("rope.start", start)), np.array(checks.vec3("rope.end", end))
    nodes = segments + 1
    positions = start + np.linspace(0.0, 1.0, nodes)[:, None] * (end - start)
    masses = np.full(nodes, checks.positive("rope.mass", mass) / nodes)
    masses[-1] += checks.non_negative("rope.end_mass", end_mass)
    links = np.stack([np.arange(segments), np.arange(1, nodes)], axis=1)
    skips = np.stack([np.arange(nodes - 2), np.arange(2, nodes)], axis=1)
    springs, stiffness, damping = concatenate_layers((links, stretch), (skips, bending))
    return SpringNetwork(kind, positions, springs, stiffness, damping, masses=masses, segments=links,
                         pins=tuple(pins), look=look, name=name)


def grid_index(nx: int, i, j):
    """Node index of column ``i``, row ``j`` in a grid ``nx`` columns wide."""
    return np.asarray(j) * nx + np.asarray(i)


def cloth_grid(kind: str, origin, width_axis, height_axis, nx: int, ny: int, mass: float,
               structural: SpringLayer, shear: SpringLayer | None = None, bending: SpringLayer | None = None,
               drag_coefficient: float = 1.0, pins=(), look=None, name: str = "cloth",
               self_collision=None) -> SpringNetwork:
    """A rectangular sheet of ``nx`` × ``ny`` nodes.

    Node (i, j) sits at origin + width_axis · i/(nx−1) + height_axis · j/(ny−1)
    with index j·nx + i (see :func:`grid_index`) and uv (i/(nx−1), j/(ny−1)).

    Args:
        width_axis, height_axis: the sheet's edges as vectors [m].
        mass: total mass [kg].
        structural: springs to the 4-neighbours; shear: both diagonals of each
            cell; bending: springs two nodes apart along rows and columns.
        drag_coefficient: c_d of the sheet's triangles in the air.
        self_collision: a :class:`~engine.sim.springs.SelfCollision` (``None``: off).
    """
    checks.count("cloth.nx", nx, minimum=2)
    checks.count("cloth.ny", ny, minimum=2)
    origin = np.array(checks.vec3("cloth.origin", origin))
    u_axis = np.array(checks.vec3("cloth.width_axis", width_axis))
    v_axis = np.array(checks.vec3("cloth.height_axis", height_axis))
    if np.linalg.norm(np.cross(u_axis, v_axis)) < 1e-12:
        raise EmberError("cloth width_axis and height_axis must not be parallel")
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    i, j = i.ravel(), j.ravel()
    u, v = i / (nx - 1), j / (ny - 1)
    positions = origin + u[:, None] * u_axis + v[:, None] * v_axis
    at = lambda ii, jj: grid_index(nx, ii, jj)  # noqa: E731
    ci, cj = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    ci, cj = ci.ravel(), cj.ravel()
    rows = [(at(i[i < nx - 1], j[i < nx - 1]), at(i[i < nx - 1] + 1, j[i < nx - 1]))]
    cols = [(at(i[j < ny - 1], j[j < ny - 1]), at(i[j < ny - 1], j[j < ny - 1] + 1))]
    structural_pairs = np.concatenate([np.stack(p, axis=1) for p in rows + cols])
    shear_pairs = np.concatenate([np.stack([at(ci, cj), at(ci + 1, cj + 1)], axis=1),
                                  np.stack([at(ci + 1, cj), at(ci, cj + 1)], axis=1)])
    bend_rows = np.stack([at(i[i < nx - 2], j[i < nx - 2]), at(i[i < nx - 2] + 2, j[i < nx - 2])], axis=1)
    bend_cols = np.stack([at(i[j < ny - 2], j[j < ny - 2]), at(i[j < ny - 2], j[j < ny - 2] + 2)], axis=1)
    springs, stiffness, damping = concatenate_layers(
        (structural_pairs, structural), (shear_pairs, shear), (np.concatenate([bend_rows, bend_cols]), bending))
    triangles = np.concatenate([np.stack([at(ci, cj), at(ci + 1, cj), at(ci + 1, cj + 1)], axis=1),
                                np.stack([at(ci, cj), at(ci + 1, cj + 1), at(ci, cj + 1)], axis=1)])
    masses = np.full(nx * ny, checks.positive("cloth.mass", mass) / (nx * ny))
    return SpringNetwork(kind, positions, springs, stiffness, damping, masses=masses, triangles=triangles,
                         uvs=np.stack([u, v], axis=1), drag_coefficient=drag_coefficient, pins=tuple(pins),
                         look=look, name=name, self_collision=self_collision)


def soft_lattice(kind: str, origin, size, counts, mass: float, structural: SpringLayer,
                 shear: SpringLayer | None = None, bending: SpringLayer | None = None, pins=(), look=None,
                 name: str = "lattice") -> SpringNetwork:
    """A soft solid: an (nx, ny, nz) block of nodes filling ``size`` [m] from ``origin``.

    Structural springs join axis neighbours, shear springs every face and
    body diagonal of each cell, bending springs nodes two apart along an
    axis. The block's six faces are triangulated for drawing.
    """
    nx, ny, nz = (checks.count("lattice.counts", c, minimum=2) for c in counts)
    origin, size = np.array(checks.vec3("lattice.origin", origin)), np.array(checks.vec3("lattice.size", size))
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), axis=-1).reshape(-1, 3)
    positions = origin + grid / np.array([nx - 1, ny - 1, nz - 1]) * size
    index = lambda g: (g[:, 0] * ny + g[:, 1]) * nz + g[:, 2]  # noqa: E731  (meshgrid 'ij' order)
    shape = np.array([nx, ny, nz])

    def pairs(offset):
        offset = np.asarray(offset)
        other = grid + offset
        ok = np.all((other >= 0) & (other < shape), axis=1)
        return np.stack([index(grid[ok]), index(other[ok])], axis=1)

    axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
    diagonals = [(1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1), (0, 1, 1), (0, 1, -1),
                 (1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1)]
    springs, stiffness, damping = concatenate_layers(
        (np.concatenate([pairs(a) for a in axes]), structural),
        (np.concatenate([pairs(d) for d in diagonals]), shear),
        (np.concatenate([pairs(tuple(2 * c for c in a)) for a in axes]), bending))
    triangles = _box_surface(grid, shape, positions)
    masses = np.full(len(positions), checks.positive("lattice.mass", mass) / len(positions))
    return SpringNetwork(kind, positions, springs, stiffness, damping, masses=masses, triangles=triangles,
                         pins=tuple(pins), look=look, name=name)


def _box_surface(grid, shape, positions):
    """Triangles of the lattice's six faces, wound so their normals point outward."""
    lookup = {tuple(g): k for k, g in enumerate(grid)}
    triangles = []
    for axis in range(3):
        a, b = [d for d in range(3) if d != axis]
        for side in (0, shape[axis] - 1):
            for p in range(shape[a] - 1):
                for q in range(shape[b] - 1):
                    quad = []
                    for dp, dq in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        cell = [0, 0, 0]
                        cell[axis], cell[a], cell[b] = side, p + dp, q + dq
                        quad.append(lookup[tuple(cell)])
                    triangles += [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
    triangles = np.array(triangles, np.int64)
    corners = positions[triangles]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    inward = np.einsum("ij,ij->i", normals, corners.mean(axis=1) - positions.mean(axis=0)) < 0
    triangles[inward] = triangles[inward][:, ::-1]
    return triangles


__all__ = ["FIXED", "FREE", "NetworkTopology", "Pin", "adjacency", "cloth_grid", "grid_index", "rope",
           "soft_lattice"]
