"""Self-shadowing of lit smoke: how much of the scene's light reaches each puff through the others.

Each frame the puffs of the self-shadowing kinds are summed into a density
grid of :data:`CELLS`³ cells over their bounding box: a puff of radius r whose
middle has optical depth τ₀ (``Sprite.self_shadow`` times its opacity at its
age) is a ball of extinction σ = τ₀ / 2r [1/m], added to every cell whose
centre lies inside it. Then each puff marches from its rim toward the light
through the grid, summing density times step, and keeps exp(−Σ), the share
of the light that reaches it (Beer-Lambert: through the middle of one puff
in the way, exp(−τ₀)); the translucent pass scales the puff's direct light
by it (its ambient share stays). This is the per-particle volumetric shadow
games use for smoke, one march a puff rather than one a pixel; the grid is
coarse (a puff spans a few cells), as the shadows of smoke are soft.

The box's bounds are float minima and maxima and the densities fixed-point
integer sums, both the same whatever the threads' order, so the frames are.
"""


import taichi as ti

from engine.sim import fields
from engine.sim.kinds import dispatch
from engine.sim.schedule import each_slot

vec3 = ti.math.vec3

#: Cells of the density grid along each axis of the puffs' bounding box.
CELLS = 16
#: Most steps of a puff's march toward the light (half of the narrowest cell side each, until it leaves
#: the box).
MAX_STEPS = 1024
#: Fixed-point units per unit of a cell's extinction density [1/m].
EXTINCTION_ONE = 65536.0


@ti.data_oriented
class SelfShadowing:
    """The light reaching each puff of the kinds whose ``Sprite.self_shadow`` is above 0.

    Args:
        appearance: the pool's :class:`~engine.render.appearance.Appearance`.
        kind_indices: the self-shadowing kinds' indices in the scene's kinds.
        toward: the unit direction toward the scene's light.
    """

    def __init__(self, appearance, kind_indices, toward):
        self.appearance = appearance
        self.pool = appearance.pool
        self.toward = tuple(float(c) for c in toward)
        self.shadowing = [(k, appearance.looks[k]) for k in kind_indices]
        fields.allocate(self, self.layout(self.pool.capacity))

    @staticmethod
    def layout(capacity: int) -> list:
        """The grid, the box and each slot's transmittance."""
        spec = fields.FieldSpec
        return [(spec("extinction", ti.i32), (CELLS, CELLS, CELLS)), (spec("box", float, (6,)), ()),
                (spec("transmittance", ti.f32), capacity)]

    def stage_names(self) -> list[str]:
        return [f"render: self-shadowing of lit smoke (a density grid of {CELLS}³ cells, a march a puff)"]

    @ti.kernel
    def update(self):
        """This frame's grid, and each self-shadowing puff's transmittance."""
        self.box[None] = ti.Vector([3.0e38, 3.0e38, 3.0e38, -3.0e38, -3.0e38, -3.0e38])
        each_slot(self.pool.capacity, self._bound_slot)
        for c in ti.grouped(self.extinction):
            self.extinction[c] = 0
        each_slot(self.pool.capacity, self._add_slot)
        each_slot(self.pool.capacity, self._march_slot)

    @ti.func
    def _each_puff(self, i: ti.i32, func: ti.template()):
        if self.pool.shown(i):
            dispatch(self.pool.kind_of(i), self.shadowing, func, (i,))

    @ti.func
    def _bound_slot(self, i: ti.i32):
        self._each_puff(i, self._bound)

    @ti.func
    def _add_slot(self, i: ti.i32):
        self._each_puff(i, self._add)

    @ti.func
    def _march_slot(self, i: ti.i32):
        self._each_puff(i, self._march)

    @ti.func
    def _radius_and_depth(self, kind: ti.template(), i: ti.i32):
        """The puff's radius [m] and the optical depth through its middle."""
        look = self.appearance
        a = look.life_fraction(i)
        _color, opacity = look.light(i, kind, a)
        return look.radius(i, kind, a), kind.look.self_shadow * ti.min(opacity, 1.0)

    @ti.func
    def _bound(self, kind: ti.template(), i: ti.i32):
        x = self.pool.position[i]
        r, _depth = self._radius_and_depth(kind, i)
        for axis in ti.static(range(3)):  # minima and maxima: the same in any order
            ti.atomic_min(self.box[None][axis], x[axis] - r)
            ti.atomic_max(self.box[None][axis + 3], x[axis] + r)

    @ti.func
    def _grid(self):
        """The box's low corner [m] and its cells' sides [m] (at least a millimetre)."""
        box = self.box[None]
        low = vec3(box[0], box[1], box[2])
        side = ti.max((vec3(box[3], box[4], box[5]) - low) / CELLS, 1e-3)
        return low, side

    @ti.func
    def _add(self, kind: ti.template(), i: ti.i32):
        r, depth = self._radius_and_depth(kind, i)
        if r > 0.0 and depth > 0.0:
            low, side = self._grid()
            x = self.pool.position[i]
            first = ti.max(ti.cast(ti.floor((x - r - low) / side), ti.i32), 0)
            last = ti.min(ti.cast(ti.floor((x + r - low) / side), ti.i32), CELLS - 1)
            units = ti.cast(depth / (2.0 * r) * EXTINCTION_ONE + 0.5, ti.i32)  # σ = τ₀ / 2r
            for cx, cy, cz in ti.ndrange((first.x, last.x + 1), (first.y, last.y + 1), (first.z, last.z + 1)):
                centre = low + (ti.Vector([cx, cy, cz]) + 0.5) * side
                if (centre - x).norm_sqr() <= r * r:
                    ti.atomic_add(self.extinction[cx, cy, cz], units)

    @ti.func
    def _march(self, kind: ti.template(), i: ti.i32):
        """The share of the light that reaches puff ``i`` through the others, from its rim on: its own
        extinction is left out of the cells it fills (it is the puff's opacity, which its image draws)."""
        r, depth = self._radius_and_depth(kind, i)
        own = 0
        if r > 0.0:
            own = ti.cast(depth / (2.0 * r) * EXTINCTION_ONE + 0.5, ti.i32)
        low, side = self._grid()
        step = 0.5 * side.min()
        toward = vec3(self.toward)
        home = self.pool.position[i]
        x = home + toward * r
        optical = 0.0
        across = (side * CELLS).norm()  # no march leaves the box later than this
        for _k in range(ti.min(ti.i32(across / step) + 1, MAX_STEPS)):
            g = (x - low) / side
            if all(g >= 0.0) and all(g < float(CELLS)):
                c = ti.cast(g, ti.i32)
                units = self.extinction[c]
                if (low + (ti.cast(c, float) + 0.5) * side - home).norm_sqr() <= r * r:
                    units -= own
                optical += ti.cast(units, float) * (step / EXTINCTION_ONE)
            x += toward * step
        self.transmittance[i] = ti.exp(-optical)
