"""Particles that light the floor and the props: a grid of clustered point lights, rebuilt every frame.

Each frame the living particles of the lighting kinds are summed into a grid
of cubic cells ``reach`` metres a side: per cell, their light (each
particle's drawn colour and brightness at its age, times ``intensity``) and
its light-weighted mean position, so a cell stands for one point light at the
centroid of its particles. Sums are fixed-point integers added with integer
atomics, so the grid, and every frame, is the same whatever the thread order
(float atomics are not; ``shared/NOTES.md``).

A surface point x with normal n gathers the cells around its own (3 × 3 × 3,
which hold every light within ``reach``): each light I at distance d adds
I · max(n · l, 0) / (d² + ε²) · (1 − d²/reach²)², the inverse-square law
with a softened core (ε = reach / 10, so a spark on the floor does not burn
a white point into it) and a window that takes it smoothly to nothing at
``reach``. The geometry pass adds that times the albedo where it shades the
floor, a prop or a ball (:mod:`engine.render.geometry`); cloth and mesh
particles are not lit by it. A cell marks whether any light lies in its
neighbourhood, so a point far from every particle pays one read.

The still scene (:meth:`engine.render.geometry.GeometryRenderer.draw`) keeps
the floor and props in the backdrop without this light; each frame the pixels
whose surface point lies where light reaches (:meth:`ParticleLighting.reaches`,
within :meth:`ParticleLighting.lit_bounds` on screen) are shaded with it,
and given the unlit backdrop back the frame after.
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from engine import checks
from engine.errors import EmberError
from engine.sim import fields
from engine.sim.kinds import dispatch
from engine.sim.schedule import each_slot

vec3 = ti.math.vec3

#: Most cells along a side of the grid.
MAX_CELLS = 96
#: Fixed-point units per unit of light.
LIGHT_ONE = 4096.0
#: Fixed-point units per cell of a particle's offset in its cell (times its light's units).
OFFSET_ONE = 1024.0
#: Largest light one particle adds (so sums of thousands stay inside an i32 per cell).
MAX_PARTICLE_LIGHT = 64.0


@checks.suggest_keywords
@dataclass(frozen=True)
class ParticleLight:
    """The particles of ``kinds`` light the floor, the props and the balls around them.

    Attributes:
        kinds: names of the particle kinds that cast light.
        intensity: each particle's light as a point light's, per unit of its drawn light
            (colour × brightness at its age); lit surfaces take intensity / d² [× albedo].
        reach: [m] how far a particle's light goes (it falls to nothing there); the grid's cells
            are this size.
        low, high: the box [m] the grid covers; particles outside it cast no light.
    """

    kinds: tuple[str, ...]
    intensity: float = 0.02
    reach: float = 0.5
    low: tuple[float, float, float] = (-4.0, -0.5, -4.0)
    high: tuple[float, float, float] = (4.0, 3.0, 4.0)

    def __post_init__(self):
        object.__setattr__(self, "kinds", checks.names("particle_light.kinds", self.kinds, "particle kind"))
        if not self.kinds:
            raise EmberError("particle_light.kinds must name at least one particle kind")
        checks.non_negative("particle_light.intensity", self.intensity)
        checks.positive("particle_light.reach", self.reach)
        low, high = checks.vec3("particle_light.low", self.low), checks.vec3("particle_light.high", self.high)
        if any(a >= b for a, b in zip(low, high)):
            raise EmberError(f"particle_light.low must be below particle_light.high in every axis, "
                             f"got {low} and {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        cells = self.cells
        if max(cells) > MAX_CELLS:
            raise EmberError(f"particle_light: a reach of {self.reach:g} m makes {'x'.join(map(str, cells))} cells "
                             f"over the box; at most {MAX_CELLS} a side: widen the reach or shrink the box")

    @property
    def cells(self) -> tuple[int, int, int]:
        """Cells of the grid along x, y, z."""
        return tuple(max(1, math.ceil((b - a) / self.reach)) for a, b in zip(self.low, self.high))

    def layout(self) -> list:
        """The grid's fields: the fixed-point sums, and each cell's light, centre and neighbourhood mark."""
        spec, cells = fields.FieldSpec, self.cells
        return [(spec("light_sum", ti.i32, (3,)), cells), (spec("weight_sum", ti.i32), cells),
                (spec("offset_sum", ti.i64, (3,)), cells), (spec("cell_light", float, (3,)), cells),
                (spec("cell_centre", float, (3,)), cells), (spec("lit_near", ti.u8), cells),
                (spec("lit_box", ti.i32, (6,)), ())]


@ti.data_oriented
class ParticleLighting:
    """The grid of :class:`ParticleLight` over a pool, made each frame by :meth:`gather`.

    Args:
        spec: the scene's :class:`ParticleLight`.
        appearance: the pool's :class:`~engine.render.appearance.Appearance` (a particle's light).
        kind_indices: the indices, in the scene's kinds, of the kinds that cast light.
    """

    def __init__(self, spec: ParticleLight, appearance, kind_indices):
        self.spec = spec
        self.appearance = appearance
        self.pool = appearance.pool
        self.cells = spec.cells
        self.low, self.cell = spec.low, spec.reach
        self.intensity = spec.intensity
        self.reach2 = spec.reach * spec.reach
        self.softening2 = (0.1 * spec.reach) ** 2
        self.lighting_looks = [(k, appearance.looks[k]) for k in kind_indices]
        fields.allocate(self, spec.layout())
        fields.fill(self.lit_near, np.zeros(self.cells, np.uint8))

    def stage_names(self) -> list[str]:
        return [f"render: particle light from {', '.join(self.spec.kinds)} onto the floor and props "
                f"({'x'.join(map(str, self.cells))} cells of {self.cell:g} m)"]

    @ti.kernel
    def gather(self):
        """Sum this frame's lighting particles into the grid, and make each cell's light."""
        for c in ti.grouped(self.weight_sum):
            self.light_sum[c] = ti.Vector([0, 0, 0])
            self.weight_sum[c] = 0
            self.offset_sum[c] = ti.Vector([0, 0, 0], dt=ti.i64)
        self.lit_box[None] = ti.Vector([MAX_CELLS, MAX_CELLS, MAX_CELLS, -1, -1, -1])
        each_slot(self.pool.capacity, self._add_slot)
        for c in ti.grouped(self.weight_sum):
            weight = self.weight_sum[c]
            light, centre = vec3(0.0), vec3(0.0)
            if weight > 0:
                light = ti.cast(self.light_sum[c], float) / LIGHT_ONE
                offset = ti.cast(self.offset_sum[c], float) / (OFFSET_ONE * ti.cast(weight, float))
                centre = vec3(self.low) + (ti.cast(c, float) + offset) * self.cell
            self.cell_light[c] = light
            self.cell_centre[c] = centre
        for c in ti.grouped(self.weight_sum):
            near = 0
            for o in range(27):
                k = c + self._neighbour(o)
                if all(k >= 0) and all(k < ti.Vector(self.cells)):
                    if self.weight_sum[k] > 0:
                        near = 1
            self.lit_near[c] = ti.u8(near)

    @ti.func
    def _neighbour(self, o: ti.i32):
        """The offset of neighbour ``o`` (0 to 26) of a cell's 3 × 3 × 3 block: a loop, not 27 copies of it."""
        return ti.Vector([o % 3 - 1, (o // 3) % 3 - 1, o // 9 - 1])

    @ti.func
    def _add_slot(self, i: ti.i32):
        if self.pool.shown(i):
            dispatch(self.pool.kind_of(i), self.lighting_looks, self._add_kind, (i,))

    @ti.func
    def _add_kind(self, kind: ti.template(), i: ti.i32):
        look = self.appearance
        color, opacity = look.light(i, kind, look.life_fraction(i))
        light = ti.min(color * (opacity * self.intensity), MAX_PARTICLE_LIGHT)
        g = (self.pool.position[i] - vec3(self.low)) / self.cell
        c = ti.cast(ti.floor(g), ti.i32)
        if all(c >= 0) and all(c < ti.Vector(self.cells)) and light.max() > 0.0:
            units = ti.cast(light * LIGHT_ONE + 0.5, ti.i32)
            weight = units.sum()  # the centroid weighs each particle by its light
            if weight > 0:
                offset = ti.cast((g - ti.cast(c, float)) * (OFFSET_ONE * ti.cast(weight, float)) + 0.5, ti.i64)
                ti.atomic_add(self.light_sum[c], units)
                ti.atomic_add(self.weight_sum[c], weight)
                ti.atomic_add(self.offset_sum[c], offset)
                for axis in ti.static(range(3)):  # minima and maxima: the same whatever the order
                    ti.atomic_min(self.lit_box[None][axis], c[axis])
                    ti.atomic_max(self.lit_box[None][axis + 3], c[axis])

    @ti.func
    def lit_bounds(self):
        """The world box [m] (low, high) outside which no surface point gets the particles' light this
        frame, and whether there is any: the cells holding light, widened by the reach."""
        box = self.lit_box[None]
        low = vec3(self.low) + (ti.cast(ti.Vector([box[0], box[1], box[2]]), float) - 1.0) * self.cell
        high = vec3(self.low) + (ti.cast(ti.Vector([box[3], box[4], box[5]]), float) + 2.0) * self.cell
        return low, high, box[3] >= 0

    @ti.func
    def reaches(self, x: vec3) -> bool:
        """Whether any particle's light may reach the point ``x`` [m] this frame."""
        out = False
        c = ti.cast(ti.floor((x - vec3(self.low)) / self.cell), ti.i32)
        if all(c >= 0) and all(c < ti.Vector(self.cells)):
            out = self.lit_near[c] != 0
        return out

    @ti.func
    def irradiance(self, x: vec3, n: vec3) -> vec3:
        """The particles' light falling on a surface at ``x`` [m] with unit normal ``n`` (× albedo to shade)."""
        out = vec3(0.0)
        c = ti.cast(ti.floor((x - vec3(self.low)) / self.cell), ti.i32)
        if all(c >= 0) and all(c < ti.Vector(self.cells)):
            if self.lit_near[c]:
                for o in range(27):
                    k = c + self._neighbour(o)
                    if all(k >= 0) and all(k < ti.Vector(self.cells)):
                        light = self.cell_light[k]
                        if light.max() > 0.0:
                            d = self.cell_centre[k] - x
                            distance2 = d.dot(d)
                            if distance2 < self.reach2:
                                window = (1.0 - distance2 / self.reach2) ** 2
                                soft2 = distance2 + self.softening2
                                facing = ti.max(n.dot(d), 0.0) / ti.sqrt(soft2)
                                out += light * (window * facing / soft2)
        return out
