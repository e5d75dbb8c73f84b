"""The Barnes-Hut build on the host in NumPy, against the engine's build in Taichi.

The same tree as :mod:`engine.sim.barnes_hut` builds (the same Morton codes,
the same stable order, the same nodes in the same depth-first order, the
same skip pointers), vectorised as an expert writes it: one ``argsort`` of
the 60-bit codes, then one pass per level over the bodies still in inner
nodes, where the runs of equal code prefix are that level's nodes and
``reduceat`` sums their masses and boxes; the depth-first order is the
nodes sorted by (first body, last body descending), and a node's skip
pointer is the first node that starts at or after its end. A host build
also pays for the round trip: the positions down, the tree up.

:func:`compare` times both per force pass; ``python -m bench.tree_build_numpy``
prints the table the engine's choice rests on.
"""

import statistics
import sys
import time

import numpy as np
import taichi as ti

from engine.sim.barnes_hut import GROUP_BODIES, LEAF_BODIES, LEVELS, WORD_BITS, BarnesHutTree

F32 = np.float32


def spread_bits(v: np.ndarray) -> np.ndarray:
    """The 10 low bits of each value moved to every third bit, uint64."""
    x = v.astype(np.uint64) & np.uint64(0x3FF)
    for shift, mask in ((16, 0x030000FF), (8, 0x0300F00F), (4, 0x030C30C3), (2, 0x09249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def morton_codes(points: np.ndarray) -> np.ndarray:
    """60-bit codes (uint64) of (n, 3) float32 points in their bounding cube, as the engine quantises."""
    low, high = points.min(axis=0), points.max(axis=0)
    extent = F32((high - low).max())
    cells = F32((1 << LEVELS) - 1)
    scale = cells / extent if extent > 0 else F32(0.0)
    cell = np.minimum((points - low) * scale, cells).astype(np.uint32)
    words = []
    for part in (cell >> WORD_BITS, cell & np.uint32((1 << WORD_BITS) - 1)):
        words.append((spread_bits(part[:, 0]) << np.uint64(2)) | (spread_bits(part[:, 1]) << np.uint64(1))
                     | spread_bits(part[:, 2]))
    return (words[0] << np.uint64(3 * WORD_BITS)) | words[1]


def build(points: np.ndarray, theta: float) -> dict:
    """The tree of (n, 4) float32 bodies (x, m): the arrays the engine's walk reads."""
    order = np.flatnonzero(points[:, 3] > 0)
    codes = morton_codes(points[order, :3])
    sort = np.argsort(codes, kind="stable")
    order, codes = order[sort], codes[sort]
    body = points[order]
    n = len(order)
    weighted = np.concatenate([body[:, :3] * body[:, 3:], body[:, 3:]], axis=1)
    active = np.arange(n)  # bodies whose run at this level is a node or inside one
    found = []  # (first, end, leaf, mass sums (4,), low (3,), high (3,)) per level
    for level in range(LEVELS + 1):
        if active.size == 0:
            break
        prefix = codes[active] >> np.uint64(3 * (LEVELS - level))
        breaks = np.flatnonzero((prefix[1:] != prefix[:-1]) | (active[1:] != active[:-1] + 1)) + 1
        starts = np.concatenate([[0], breaks])
        first, end = active[starts], active[np.concatenate([breaks, [active.size]]) - 1] + 1
        count = end - first
        leaf = (count <= LEAF_BODIES) | (level == LEVELS)
        emit = leaf.copy()
        if level < LEVELS:  # an inner run is a node where its bodies part at the next digit
            shift = np.uint64(3 * (LEVELS - 1 - level))
            emit |= (codes[first] >> shift) != (codes[end - 1] >> shift)
        sums = np.add.reduceat(weighted[active], starts)
        low = np.minimum.reduceat(body[active, :3], starts)
        high = np.maximum.reduceat(body[active, :3], starts)
        found.append((first[emit], end[emit], np.where(leaf[emit], count[emit], 0), sums[emit], low[emit],
                      high[emit]))
        inner = np.repeat(~leaf, count)
        active = active[inner]
    first, end, leaf, sums, low, high = (np.concatenate(parts) for parts in zip(*found))
    node = np.lexsort((-end, first))  # depth first: parents before children, octants in order
    first, end, leaf, sums, low, high = first[node], end[node], leaf[node], sums[node], low[node], high[node]
    skip = np.searchsorted(first, end, side="left")
    centre = (sums[:, :3] / sums[:, 3:]).astype(F32)
    size = (high - low).max(axis=1)
    radius = size * F32(1.0 / theta) + np.linalg.norm(centre - F32(0.5) * (low + high), axis=1).astype(F32)
    starts = np.arange(0, n, GROUP_BODIES)
    return {"order": order.astype(np.int32), "body": body,
            "node_point": np.concatenate([centre, sums[:, 3:].astype(F32)], axis=1),
            "node_link": np.stack([skip, first, leaf, (radius * radius).astype(F32).view(np.int32)],
                                  axis=1).astype(np.int32),
            "node_low": low, "node_high": high,
            "group_low": np.minimum.reduceat(body[:, :3], starts),
            "group_high": np.maximum.reduceat(body[:, :3], starts)}


def upload(tree: BarnesHutTree, built: dict) -> None:
    """Copy a host-built tree into the engine's fields (what a host build would do every force pass)."""
    nodes, bodies = len(built["node_link"]), len(built["order"])
    source = np.zeros((tree.tree_source.shape[0], 4), F32)
    source[:nodes] = built["node_point"]
    source[tree.first_body:tree.first_body + bodies] = built["body"]
    tree.tree_source.from_numpy(source)
    for name in ("node_link", "node_low", "node_high", "group_low", "group_high"):
        field = getattr(tree, name)
        padded = np.zeros(field.shape + (field.n,), built[name].dtype)
        padded[:len(built[name])] = built[name]
        field.from_numpy(padded)
    order = np.zeros(tree.capacity, np.int32)
    order[:bodies] = built["order"]
    tree.tree_order.from_numpy(order)
    tree.tree_counts[None] = [bodies, nodes]


def plummer_cloud(n: int, seed: int = 0) -> np.ndarray:
    """(n, 4) float32 bodies of a Plummer sphere of scale 1 (Aarseth, Hénon & Wielen 1974), equal masses."""
    rng = np.random.default_rng(seed)
    radius = 1.0 / np.sqrt(rng.uniform(1e-3, 1.0, n) ** (-2.0 / 3.0) - 1.0)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return np.concatenate([direction * radius[:, None], np.full((n, 1), 1.0 / n)], axis=1).astype(F32)


def compare(sizes=(1_000, 10_000, 100_000), repeats: int = 7, theta: float = 0.5) -> list[dict]:
    """Median ms per force pass of the tree build: Taichi (one serial loop in the force kernel,
    timed alone) against NumPy on the host with the download and upload; and whether both
    build the same nodes."""
    rows = []
    for n in sizes:
        points = ti.Vector.field(4, ti.f32, n)
        acceleration = ti.Vector.field(3, ti.f32, n)
        cloud = plummer_cloud(n)
        points.from_numpy(cloud)
        tree = BarnesHutTree(n, theta)

        @ti.kernel
        def build_in_taichi(count: ti.i32):
            tree.build(points, count, acceleration)

        def build_on_host():
            upload(tree, build(points.to_numpy(), theta))

        timings = {}
        for name, run in (("taichi", lambda: build_in_taichi(n)), ("numpy", build_on_host)):
            run()
            ti.sync()
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                run()
                ti.sync()
                times.append(time.perf_counter() - start)
            timings[name] = statistics.median(times) * 1e3
        build_in_taichi(n)
        nodes = int(tree.tree_counts[None][1])
        same = np.array_equal(tree.node_link.to_numpy()[:nodes, :3], build(cloud, theta)["node_link"][:, :3])
        rows.append({"bodies": n, "taichi_ms": timings["taichi"], "numpy_ms": timings["numpy"], "nodes": nodes,
                     "same_tree": bool(same)})
    return rows


if __name__ == "__main__":
    ti.init(arch=ti.cpu)
    sizes = tuple(int(float(s)) for s in sys.argv[1:]) or (1_000, 10_000, 100_000)
    print("| bodies | Taichi build [ms] | NumPy build + transfers [ms] | nodes | same tree |")
    print("|---|---|---|---|---|")
    for row in compare(sizes):
        print(f"| {row['bodies']} | {row['taichi_ms']:.2f} | {row['numpy_ms']:.2f} | {row['nodes']} | "
              f"{row['same_tree']} |")
