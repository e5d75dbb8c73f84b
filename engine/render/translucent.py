"""Translucent sprites: premultiplied-alpha compositing in depth order.

Smoke, spray and dust hide what lies behind them, so unlike additive light
their order matters: drawn out of order a frame flickers as particles pass
each other. The pass sorts every translucent sprite by view depth and
composites them with the Porter-Duff operators on premultiplied colour
(Porter and Duff 1984). It walks each pixel's sprites nearest first with
"under", C += T · c and T *= 1 − α (T the transmittance so far), which gives
exactly the back-to-front "over" result C = c + (1 − α) C, and lets a pixel
stop once it is opaque.

Sorting and compositing are binned into square tiles, all in one launch:

1. count how many sprites overlap each tile (integer atomics: exact);
2. scan the counts into each tile's range of an entry list (serial, tiny);
3. write each sprite's key, view depth bits << 32 | slot, into every tile
   it overlaps (the order of the writes varies between runs, the set does not);
4. per tile, in parallel: sort its keys (Shell sort in place; the keys are
   unique, so the order is the same whatever the write order was) and
   composite its own pixels, which no other thread touches.

The result is bit-identical for any thread count without a global sort or
any float atomics. A frame with more overlaps than the entry list holds
drops the excess and counts it (``dropped`` in :meth:`dropped_count`).
"""


import taichi as ti

from engine.render.appearance import Appearance
from engine.render.framebuffer import Framebuffer
from engine.render.sprites import max_radius
from engine.render.view import NEAR, Raster, View, project_at, view_depth
from engine.sim import fields
from engine.sim.kinds import dispatch
from engine.sim.pool import ParticlePool, SlotState

vec2 = ti.math.vec2
vec3 = ti.math.vec3
vec4 = ti.math.vec4

#: Tile side [px]: small enough that tiles outnumber threads, large enough
#: that few sprites straddle many tiles.
TILE = 32
#: Entries the list holds per pool slot (a sprite of radius r px overlaps
#: about (2r / TILE + 1)² tiles), and its bounds.
ENTRIES_PER_SLOT = 6
MIN_ENTRIES, MAX_ENTRIES = 1 << 16, 1 << 23
#: Below this transmittance a pixel counts as opaque and takes no more sprites.
OPAQUE = 1.0 / 1024.0


def tile_grid(width: int, height: int) -> tuple[int, int]:
    """Tiles across and down an image of ``width`` × ``height`` px, the last ones partly filled."""
    return -(-width // TILE), -(-height // TILE)


def entry_capacity(capacity: int) -> int:
    return int(min(max(ENTRIES_PER_SLOT * capacity, MIN_ENTRIES), MAX_ENTRIES))


@ti.data_oriented
class TranslucentRenderer:
    """Composites every ``over`` kind into ``framebuffer.over``."""

    def __init__(self, pool: ParticlePool, appearance: Appearance, framebuffer: Framebuffer, geometry=None):
        self.pool = pool
        self.appearance = appearance
        self.looks = appearance.looks
        self.over_looks = [(k, look) for k, look in enumerate(self.looks) if look.over]
        self.framebuffer = framebuffer
        self.raster = Raster(framebuffer.width, framebuffer.height)
        self.geometry = geometry
        self.has_geometry = geometry is not None
        self.max_radius = max_radius(framebuffer.height)
        self.tiles_x, self.tiles_y = tile_grid(framebuffer.width, framebuffer.height)
        self.entry_count = entry_capacity(pool.capacity)
        fields.allocate(self, self.layout(pool.capacity, framebuffer.width, framebuffer.height))

    @staticmethod
    def layout(capacity: int, width: int, height: int) -> list:
        """Every field of the pass over a pool of ``capacity`` slots, as (FieldSpec, shape) pairs."""
        tiles_x, tiles_y = tile_grid(width, height)
        tiles, spec = tiles_x * tiles_y, fields.FieldSpec
        return [(spec("tile_count", ti.i32), tiles), (spec("tile_start", ti.i32), tiles + 1),
                (spec("tile_fill", ti.i32), tiles), (spec("entries", ti.u64), entry_capacity(capacity)),
                (spec("dropped", ti.i64), ())]

    def stage_names(self) -> list[str]:
        names = sorted({k.look.name for k in self.looks if k.over})
        return [f"render: {n}s (premultiplied over, depth-sorted in {TILE} px tiles)" for n in names]

    def dropped_count(self) -> int:
        """Sprite-tile overlaps left out since the start for lack of entries."""
        return int(self.dropped[None])

    # -- one sprite's footprint ---------------------------------------------

    @ti.func
    def _footprint(self, i: ti.i32, kind: ti.template(), view: ti.template()):
        """Screen centre [px], view depth [m], drawn radius [px], dimming, and whether it is drawn."""
        p = self.pool
        x = p.position[i]
        z = view_depth(view, x)
        drawn = z > NEAR
        if ti.static(p.has_age):
            drawn = drawn and p.age[i] >= 0.0
        zz = ti.max(z, NEAR)
        centre = project_at(view, self.raster, x, zz)
        radius = self.appearance.radius(i, kind, self.appearance.life_fraction(i)) * view.focal / zz
        r = ti.min(ti.max(radius, 1.0), self.max_radius)
        dim = ti.min(radius / r, 1.0) ** 2  # sub-pixel sprites: widened to a pixel and made fainter
        reach = r * kind.reach
        if radius <= 0.0:
            drawn = False
        return centre, zz, r, reach, dim, drawn

    @ti.func
    def _tile_range(self, centre: vec2, reach: ti.f32):
        fb = self.framebuffer
        x0 = ti.max(ti.i32(ti.floor(centre.x - reach)), 0)
        x1 = ti.min(ti.i32(ti.ceil(centre.x + reach)), fb.width - 1)
        y0 = ti.max(ti.i32(ti.floor(centre.y - reach)), 0)
        y1 = ti.min(ti.i32(ti.ceil(centre.y + reach)), fb.height - 1)
        return x0 // TILE, x1 // TILE, y0 // TILE, y1 // TILE, x0 <= x1 and y0 <= y1

    @ti.func
    def _tiles_of(self, i: ti.i32, view: ti.template()):
        """Tiles (tx0, tx1, ty0, ty1) a translucent particle ``i`` touches, its sort key
        (view depth bits << 32 | slot: unique, so the order never depends on threads), and whether it is drawn."""
        tx0, tx1, ty0, ty1 = 0, 0, 0, 0
        key = ti.u64(0)
        drawn = False
        if self.pool.state[i] == SlotState.ALIVE:
            tx0, tx1, ty0, ty1, key, drawn = dispatch(self.pool.kind_of(i), self.over_looks, self._tiles_of_kind,
                                                      (i, view), (0, 0, 0, 0, ti.u64(0), False))
        return tx0, tx1, ty0, ty1, key, drawn

    @ti.func
    def _tiles_of_kind(self, kind: ti.template(), i: ti.i32, view: ti.template()):
        """:meth:`_tiles_of` for particle ``i`` of the translucent look ``kind``."""
        centre, z, r, reach, dim, shown = self._footprint(i, kind, view)
        tx0, tx1, ty0, ty1, on_screen = self._tile_range(centre, reach)
        key = (ti.cast(ti.bit_cast(z, ti.u32), ti.u64) << ti.u64(32)) | ti.cast(i, ti.u64)
        return tx0, tx1, ty0, ty1, key, shown and on_screen

    @ti.func
    def _seen(self, y: ti.i32, x: ti.i32, depth: ti.f32, soft: ti.template()) -> ti.f32:
        """Share of the pixel in front of opaque geometry (soft: fading over ``soft`` m of depth)."""
        seen = 1.0
        if ti.static(self.has_geometry):
            g = self.geometry
            s = ti.static(g.ss)
            total = 0.0
            for sy, sx in ti.static(ti.ndrange(s, s)):
                behind = g.sample_depth[y * s + sy, x * s + sx] - depth
                if ti.static(soft > 0.0):
                    total += ti.math.clamp(behind / soft, 0.0, 1.0)
                else:
                    total += 1.0 if behind > 0.0 else 0.0
            seen = total / (s * s)
        return seen

    @ti.func
    def _composite(self, kind: ti.template(), i: ti.i32, tx: ti.i32, ty: ti.i32, view: ti.template()):
        """Composite sprite ``i`` under what its pixels of tile (ty, tx) already hold."""
        fb = self.framebuffer
        look = self.appearance
        centre, z, r, reach, dim, drawn = self._footprint(i, kind, view)
        a = look.life_fraction(i)
        color, opacity = look.light(i, kind, a)
        opacity *= dim
        theta = look.angle(i)
        c, s = ti.cos(theta), ti.sin(theta)
        first, second, w = look.frame(i, kind, a)
        x0 = ti.max(ti.i32(ti.floor(centre.x - reach)), tx * TILE)
        x1 = ti.min(ti.i32(ti.ceil(centre.x + reach)), ti.min((tx + 1) * TILE, fb.width) - 1)
        y0 = ti.max(ti.i32(ti.floor(centre.y - reach)), ty * TILE)
        y1 = ti.min(ti.i32(ti.ceil(centre.y + reach)), ti.min((ty + 1) * TILE, fb.height) - 1)
        inv_r = 1.0 / r
        for py in range(y0, y1 + 1):
            for px in range(x0, x1 + 1):
                held = fb.over[py, px]
                if held.w > OPAQUE:
                    offset = vec2(ti.f32(px) + 0.5 - centre.x, centre.y - ti.f32(py) - 0.5) * inv_r
                    texel = look.coverage(kind, offset, c, s, first, second, w)
                    alpha = ti.min(texel.w * opacity, 1.0)
                    if alpha > 0.0:
                        seen = 1.0
                        if ti.static(self.has_geometry):
                            seen = self._seen(py, px, z, kind.soft)
                        alpha *= seen
                        premultiplied = color * texel.xyz * (opacity * seen)
                        # "under": what is already composited lies in front.
                        fb.over[py, px] = vec4(held.xyz + held.w * premultiplied, held.w * (1.0 - alpha))

    # -- the pass -----------------------------------------------------------

    def draw(self, view: View) -> None:
        """Composite every translucent particle seen from ``view``."""
        self._draw(view)

    @ti.kernel
    def _draw(self, view: View):
        p = self.pool
        tiles = self.tiles_x * self.tiles_y
        # 1. Count each tile's sprites.
        for t in range(tiles):
            self.tile_count[t] = 0
            self.tile_fill[t] = 0
        for i in range(p.capacity):
            tx0, tx1, ty0, ty1, key, drawn = self._tiles_of(i, view)
            if drawn:
                for ty in range(ty0, ty1 + 1):
                    for tx in range(tx0, tx1 + 1):
                        ti.atomic_add(self.tile_count[ty * self.tiles_x + tx], 1)
        # 2. Each tile's range of the entry list.
        ti.loop_config(serialize=True)
        for t in range(tiles + 1):
            if t == 0:
                self.tile_start[0] = 0
            else:
                self.tile_start[t] = self.tile_start[t - 1] + self.tile_count[t - 1]
        # 3. Write each sprite's key into its tiles.
        for i in range(p.capacity):
            tx0, tx1, ty0, ty1, key, drawn = self._tiles_of(i, view)
            if drawn:
                for ty in range(ty0, ty1 + 1):
                    for tx in range(tx0, tx1 + 1):
                        t = ty * self.tiles_x + tx
                        e = self.tile_start[t] + ti.atomic_add(self.tile_fill[t], 1)
                        if e < self.entry_count:
                            self.entries[e] = key
                        else:
                            ti.atomic_add(self.dropped[None], 1)
        # 4. Per tile: sort nearest first, then composite.
        for t in range(tiles):
            start = ti.min(self.tile_start[t], self.entry_count)
            end = ti.min(self.tile_start[t + 1], self.entry_count)
            n = end - start
            gap = 1
            while gap < n // 3:
                gap = 3 * gap + 1  # Knuth's gaps 1, 4, 13, 40, ...
            while gap >= 1:
                for j in range(start + gap, end):
                    key = self.entries[j]
                    m = j
                    while m >= start + gap and self.entries[m - gap] > key:
                        self.entries[m] = self.entries[m - gap]
                        m -= gap
                    self.entries[m] = key
                gap //= 3
            tx, ty = t % self.tiles_x, t // self.tiles_x
            for e in range(start, end):
                i = ti.cast(self.entries[e] & ti.u64(0xFFFFFFFF), ti.i32)
                dispatch(self.pool.kind_of(i), self.over_looks, self._composite, (i, tx, ty, view))
