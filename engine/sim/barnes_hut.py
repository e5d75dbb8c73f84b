"""A Barnes-Hut octree over the bodies of the gravitation stage, rebuilt every force pass.

Barnes & Hut, "A hierarchical O(N log N) force-calculation algorithm",
Nature 324, 446 (1986): a group of bodies far enough away acts as one body
of their total mass at their centre of mass (the monopole; the dipole about
the centre of mass vanishes, so the first neglected term is the quadrupole,
of relative size about (b/d)² for bodies within b of it, seen from d).

The build is serial and deterministic (one task of one thread, in the same
launch as the force pass), the traversal a parallel gather with no atomics:

1. the bodies of positive mass in body order, and their bounding box;
2. Morton codes of the bodies quantised to 2^20 cells an axis in the box's
   bounding cube (Warren & Salmon, "A parallel hashed oct-tree N-body
   algorithm", 1993), two 30-bit words so every backend has the integers;
3. a stable least-significant-digit radix sort of the codes, 10 bits a pass;
4. the octree, top down from the sorted codes with an explicit stack, laid
   out depth first (children in Morton order): a node covers a contiguous
   run of sorted bodies; a run whose bodies share the next octant digit is
   not split (no single-child nodes); a run of at most ``LEAF_BODIES``, or
   at the deepest level, is a leaf;
5. in reverse order, every node's mass, centre of mass and tight bounding
   box from its leaf's bodies or its children, always summed in the same
   order, and its skip pointer (the next node outside its subtree).

A body then visits the nodes in one stackless loop: a node whose centre of
mass is farther than ``size / θ + δ`` (``size`` the longest edge of its
bodies' box, δ the distance from the box's centre to the centre of mass:
Barnes, J. Comput. Phys. 87, 161, 1990, the "b_max" criterion that
Salmon & Warren 1994 recommend against the exploding-galaxy failure of the
plain size/distance test) acts as its monopole and is skipped; otherwise a
leaf's bodies act one by one and an inner node is opened (the next node is
its first child). With θ ≤ 1 a body is never inside a node it accepts
(d > size + δ exceeds δ plus half the box's diagonal), so no body feels its
own mass through a monopole. Each body sums its terms in the tree's fixed
order, so the result does not depend on the number of threads.
"""

import numpy as np
import taichi as ti

from engine.errors import EmberError
from engine.sim import fields
from engine.sim.precision import numpy_dtype

vec3 = ti.math.vec3
vec4 = ti.math.vec4
ivec4 = ti.types.vector(4, ti.i32)

#: Most bodies of a leaf: a leaf's bodies act one by one, so small leaves spend
#: the traversal on node tests and large ones on pairs.
LEAF_BODIES = 8
#: Bodies of a group, the run of consecutive sorted bodies that walk the tree
#: together (Barnes, J. Comput. Phys. 87, 161, 1990): the walk accepts a node
#: only if it is far enough from every point of the group's box, so each
#: body would have accepted it on its own.
GROUP_BODIES = 16
#: Morton bits an axis in each of the two code words; the tree is at most 2 x this deep.
WORD_BITS = 10
LEVELS = 2 * WORD_BITS
#: Radix-sort digit [bits]: three passes a 30-bit word.
DIGIT_BITS = 10
#: Pending children on the build stack: at most 7 siblings per level, plus the root.
STACK = 8 * (LEVELS + 1)
#: Sources a group's walk collects before it pulls them in one tight loop, which
#: pipelines where a pull between two unpredictable node tests would not.
BATCH = 64
#: Larger than any finite float32 coordinate.
FAR = 3.0e38


def node_capacity(capacity: int) -> int:
    """Most nodes of a tree of ``capacity`` bodies."""
    return max(2 * capacity - 1, 1)


def layout(capacity: int) -> list:
    """The tree's fields for up to ``capacity`` bodies, as (FieldSpec, shape) pairs.

    A tree of n bodies has at most 2n − 1 nodes: at most n leaves and, as no
    inner node has a single child, fewer inner nodes than leaves.
    """
    nodes = node_capacity(capacity)
    per_body = [
        fields.FieldSpec("tree_order", ti.i32),  # body index of sorted body s
    ]
    per_node = [
        fields.FieldSpec("node_link", ti.i32, (4,)),  # (skip, first body, leaf bodies or 0, opening radius² bits)
        fields.FieldSpec("node_parent", ti.i32),  # build scratch
        fields.FieldSpec("node_low", float, (3,)),  # its bodies' box [m]
        fields.FieldSpec("node_high", float, (3,)),
    ]
    per_group = [
        fields.FieldSpec("group_low", float, (3,)),  # its bodies' box [m]
        fields.FieldSpec("group_high", float, (3,)),
    ]
    groups = max((capacity + GROUP_BODIES - 1) // GROUP_BODIES, 1)
    # (Morton code's top 10 bits an axis, bottom 10 bits an axis, body index), and the radix sort's
    # second buffer: sorted body s at [0, s]
    sort = [(fields.FieldSpec("tree_sort", ti.u32, (3,)), (2, capacity))]
    return (sort + [(spec, capacity) for spec in per_body] + [(spec, nodes) for spec in per_node]
            + [(spec, groups) for spec in per_group]
            # (x [m], m [kg]) of the point masses the walk meets: each node's centre of mass and
            # mass at its index, sorted body s at index nodes + s, so one loop serves both
            + [(fields.FieldSpec("tree_source", float, (4,)), nodes + capacity + 1)]
            + [(fields.FieldSpec("tree_histogram", ti.i32), 1 << DIGIT_BITS),
               (fields.FieldSpec("tree_stack", ti.i32, (4,)), STACK),
               (fields.FieldSpec("tree_counts", ti.i32, (2,)), ()),  # (bodies, nodes)
               (fields.FieldSpec("tree_opening_angle", float), ())])  # θ


@ti.func
def spread_bits(v: ti.u32) -> ti.u32:
    """The 10 low bits of ``v`` moved to every third bit (bit i to bit 3i)."""
    x = v & ti.u32(0x3FF)
    x = (x | (x << 16)) & ti.u32(0x030000FF)
    x = (x | (x << 8)) & ti.u32(0x0300F00F)
    x = (x | (x << 4)) & ti.u32(0x030C30C3)
    x = (x | (x << 2)) & ti.u32(0x09249249)
    return x


@ti.func
def interleave(cx: ti.u32, cy: ti.u32, cz: ti.u32) -> ti.u32:
    return (spread_bits(cx) << 2) | (spread_bits(cy) << 1) | spread_bits(cz)


@ti.data_oriented
class BarnesHutTree:
    """The octree of up to ``capacity`` bodies with opening angle ``theta`` (0 < θ ≤ 1).

    θ lives in a field, read by the build, so one compiled kernel serves any
    θ (:meth:`set_opening_angle`).

    :meth:`build` and :meth:`accelerate` are ``ti.func``s for the stage's
    kernels: the build is one serial top-level loop, the force pass one
    parallel loop.
    """

    def __init__(self, capacity: int, theta: float):
        self.capacity = capacity
        fields.allocate(self, layout(capacity))
        fields.fill(self.tree_opening_angle, np.array(theta, numpy_dtype()))
        self.first_body = node_capacity(capacity)  # index of sorted body 0 in tree_source

    def set_opening_angle(self, theta: float) -> None:
        """θ in (0, 1] for the builds from now on."""
        if not 0.0 < theta <= 1.0:
            raise EmberError(f"opening angle must be in (0, 1], got {theta:g}")
        self.tree_opening_angle[None] = theta

    # -- build ----------------------------------------------------------------

    @ti.func
    def _digit(self, s: ti.i32, level: ti.i32) -> ti.i32:
        """Octant (0..7) of sorted body ``s`` among the children of its node at ``level`` (0: the root)."""
        key = self.tree_sort[0, s]
        d = ti.u32(0)
        if level < WORD_BITS:
            d = key[0] >> ti.u32(3 * (WORD_BITS - 1 - level))
        else:
            d = key[1] >> ti.u32(3 * (LEVELS - 1 - level))
        return ti.i32(d & ti.u32(7))

    @ti.func
    def _radix_pass(self, n: ti.i32, p: ti.i32):
        """Pass ``p`` (0..5) of the stable LSD radix sort of ``tree_sort`` from buffer p % 2 into the
        other: digit p % 3 (DIGIT_BITS wide) of the low word for p < 3, then of the high word."""
        source, word, shift = p % 2, ti.select(p < 3, 1, 0), ti.u32(DIGIT_BITS * (p % 3))
        mask = ti.u32((1 << DIGIT_BITS) - 1)
        for d in range(1 << DIGIT_BITS):
            self.tree_histogram[d] = 0
        for s in range(n):
            key = self.tree_sort[source, s]
            self.tree_histogram[ti.i32((ti.select(word == 1, key[1], key[0]) >> shift) & mask)] += 1
        total = 0
        for d in range(1 << DIGIT_BITS):
            c = self.tree_histogram[d]
            self.tree_histogram[d] = total
            total += c
        for s in range(n):
            key = self.tree_sort[source, s]
            d = ti.i32((ti.select(word == 1, key[1], key[0]) >> shift) & mask)
            t = self.tree_histogram[d]
            self.tree_histogram[d] = t + 1
            self.tree_sort[1 - source, t] = key

    @ti.func
    def build(self, points: ti.template(), n: ti.i32, acceleration: ti.template()):
        """The tree of bodies ``points[0:n]`` ((x [m], m [kg]) each); one serial top-level loop.

        Bodies of mass ≤ 0 are left out (they exert no force) and get
        ``acceleration[k] = 0``, as the direct sum gives them.
        """
        ti.loop_config(serialize=True)
        for _ in range(1):
            # 1. the bodies that attract, and their bounding box
            low, high = vec3(FAR), vec3(-FAR)
            count = 0
            for k in range(n):
                q = points[k]
                if q[3] > 0.0:
                    self.tree_order[count] = k
                    count += 1
                    low, high = ti.min(low, q.xyz), ti.max(high, q.xyz)
                else:
                    acceleration[k] = vec3(0.0)
            # 2. Morton codes in the bounding cube, 2^20 cells an axis
            extent = ti.max(high[0] - low[0], high[1] - low[1], high[2] - low[2])
            cells = float((1 << LEVELS) - 1)
            scale = 0.0
            if extent > 0.0:
                scale = cells / extent
            for s in range(count):
                k = self.tree_order[s]
                c = ti.min((points[k].xyz - low) * scale, cells)
                cx, cy, cz = ti.u32(c[0]), ti.u32(c[1]), ti.u32(c[2])
                self.tree_sort[0, s] = ti.Vector([interleave(cx >> WORD_BITS, cy >> WORD_BITS, cz >> WORD_BITS),
                                                  interleave(cx, cy, cz), ti.u32(k)], ti.u32)
            # 3. stable LSD radix sort: the low word, then the high word (six passes end in buffer 0)
            for p in range(6):
                self._radix_pass(count, p)
            for s in range(count):
                k = ti.i32(self.tree_sort[0, s][2])
                self.tree_order[s] = k
                self.tree_source[self.first_body + s] = points[k]
            # 4. nodes depth first; 5. their masses, centres, boxes and skip pointers
            nodes = self._build_nodes(count)
            self._sum_nodes(nodes)
            self._group_boxes(count)
            self.tree_counts[None] = ti.Vector([count, nodes])

    @ti.func
    def _build_nodes(self, count: ti.i32) -> ti.i32:
        """Step 4: the nodes over the ``count`` sorted bodies, depth first from a stack of
        (first, end, level, parent) runs; returns how many."""
        nodes, top = 0, 0
        if count > 0:
            self.tree_stack[0] = ivec4(0, count, 0, -1)
            top = 1
        while top > 0:
            top -= 1
            run = self.tree_stack[top]
            first, end, level = run[0], run[1], run[2]
            while level < LEVELS and end - first > LEAF_BODIES and \
                    self._digit(first, level) == self._digit(end - 1, level):
                level += 1  # all in one octant: no single-child node
            node = nodes
            nodes += 1
            self.node_parent[node] = run[3]
            self.tree_source[node] = vec4(0.0)
            self.node_low[node], self.node_high[node] = vec3(FAR), vec3(-FAR)
            leaf = 0
            if end - first <= LEAF_BODIES or level == LEVELS:
                leaf = end - first
            else:  # push the octants last first, so the first is built next
                stop = end
                for back in range(8):
                    octant = 7 - back
                    lo, hi = first, stop  # first sorted body of digit >= octant in [first, stop)
                    while lo < hi:
                        mid = (lo + hi) // 2
                        if self._digit(mid, level) < octant:
                            lo = mid + 1
                        else:
                            hi = mid
                    if lo < stop:
                        self.tree_stack[top] = ivec4(lo, stop, level + 1, node)
                        top += 1
                    stop = lo
            self.node_link[node] = ivec4(1, first, leaf, 0)  # skip holds the subtree's size until step 5
        return nodes

    @ti.func
    def _sum_nodes(self, nodes: ti.i32):
        """Step 5: every node's mass, centre of mass, box and skip pointer, children before parents."""
        inverse_theta = 1.0 / self.tree_opening_angle[None]
        for back in range(nodes):
            node = nodes - 1 - back
            link = self.node_link[node]
            acc, lo, hi = self.tree_source[node], self.node_low[node], self.node_high[node]
            for s in range(link[1], link[1] + link[2]):  # a leaf's bodies (none for an inner node)
                q = self.tree_source[self.first_body + s]
                acc += vec4(q[3] * q.xyz, q[3])
                lo, hi = ti.min(lo, q.xyz), ti.max(hi, q.xyz)
            parent = self.node_parent[node]
            if parent >= 0:
                self.tree_source[parent] += acc
                self.node_low[parent] = ti.min(self.node_low[parent], lo)
                self.node_high[parent] = ti.max(self.node_high[parent], hi)
                self.node_link[parent][0] += link[0]
            centre = acc.xyz / acc[3]
            size = ti.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
            radius = size * inverse_theta + (centre - 0.5 * (lo + hi)).norm()
            self.tree_source[node] = vec4(centre, acc[3])
            self.node_low[node], self.node_high[node] = lo, hi
            # The opening radius² rides in the link's fourth int as float32 bits, whatever the precision:
            # rounding it moves the acceptance test by 1e-7 of the radius.
            opening = ti.bit_cast(ti.cast(radius * radius, ti.f32), ti.i32)
            self.node_link[node] = ivec4(node + link[0], link[1], link[2], opening)

    @ti.func
    def _group_boxes(self, count: ti.i32):
        """The box of each group of ``GROUP_BODIES`` consecutive sorted bodies."""
        for group in range((count + GROUP_BODIES - 1) // GROUP_BODIES):
            lo, hi = vec3(FAR), vec3(-FAR)
            for s in range(group * GROUP_BODIES, ti.min(group * GROUP_BODIES + GROUP_BODIES, count)):
                x = self.tree_source[self.first_body + s].xyz
                lo, hi = ti.min(lo, x), ti.max(hi, x)
            self.group_low[group], self.group_high[group] = lo, hi

    # -- force ----------------------------------------------------------------

    @ti.func
    def group_count(self) -> ti.i32:
        return (self.tree_counts[None][0] + GROUP_BODIES - 1) // GROUP_BODIES

    @ti.func
    def group_acceleration(self, group: ti.i32, g: ti.template(), eps2: ti.template()):
        """(first sorted body, bodies, accelerations [m/s²] as three GROUP_BODIES-vectors) of ``group``:
        a_i = Σ G m_j r / (|r|² + ε²)^{3/2} over the accepted nodes' monopoles and the
        opened leaves' bodies, in tree order (a body adds r = 0 for itself)."""
        first = group * GROUP_BODIES
        count = ti.min(GROUP_BODIES, self.tree_counts[None][0] - first)
        low, high = self.group_low[group], self.group_high[group]
        ax, ay, az = ti.Vector.zero(float, GROUP_BODIES), ti.Vector.zero(float, GROUP_BODIES), \
            ti.Vector.zero(float, GROUP_BODIES)
        # the sources met, (x, y, z, m) each, pulled on every body once the batch is full
        sx, sy, sz, sm = ti.Vector.zero(float, BATCH), ti.Vector.zero(float, BATCH), \
            ti.Vector.zero(float, BATCH), ti.Vector.zero(float, BATCH)
        nodes = self.tree_counts[None][1]
        j = 0
        while j < nodes:
            queued = 0
            while j < nodes and queued <= BATCH - LEAF_BODIES:
                q, link = self.tree_source[j], self.node_link[j]
                gap = ti.max(low - q.xyz, q.xyz - high, 0.0)  # from the centre of mass to the group's box
                if ti.bit_cast(link[3], ti.f32) < gap.dot(gap):  # far enough from every body: the monopole
                    sx[queued], sy[queued], sz[queued], sm[queued] = q[0], q[1], q[2], q[3]
                    queued += 1
                    j = link[0]
                elif link[2] > 0:  # an opened leaf: its bodies one by one
                    for b in range(link[2]):
                        p = self.tree_source[self.first_body + link[1] + b]
                        sx[queued], sy[queued], sz[queued], sm[queued] = p[0], p[1], p[2], p[3]
                        queued += 1
                    j = link[0]
                else:
                    j += 1  # open it: its first child is next
            for t in range(queued, BATCH):  # massless padding: a fixed trip count pipelines better
                sx[t], sy[t], sz[t], sm[t] = 0.0, 0.0, 0.0, 0.0
            for u in range(count):
                x = self.tree_source[self.first_body + first + u]
                fx, fy, fz = 0.0, 0.0, 0.0
                for t in range(BATCH):
                    rx, ry, rz = sx[t] - x[0], sy[t] - x[1], sz[t] - x[2]
                    s2 = rx * rx + ry * ry + rz * rz + eps2
                    inv = 1.0 / ti.sqrt(s2)
                    w = ti.select(s2 > 0.0, g * sm[t] * (inv * inv * inv), 0.0)  # 0 on itself when ε = 0
                    fx += w * rx
                    fy += w * ry
                    fz += w * rz
                ax[u] += fx
                ay[u] += fy
                az[u] += fz
        return first, count, ax, ay, az
