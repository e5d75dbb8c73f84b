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
   composite its own pixels, which no other thread touches, marking the
   row spans it reaches so that the resolve reads those alone.

The result is bit-identical for any thread count without a global sort or
any float atomics. A frame with more overlaps than the entry list holds
drops the excess and counts it (``dropped`` in :meth:`dropped_count`).

Big soft sprites are composited at half or quarter resolution and
upsampled against the opaque depth (:mod:`engine.render.reduced_layers`):
their tiles are binned into the same entry list and composited in the same
loop as the full layer's, so the pass is still one launch.
"""


import taichi as ti

from engine.render.appearance import Appearance
from engine.render.framebuffer import SPAN, Framebuffer
from engine.render.reduced_layers import HALF_FROM, QUARTER_FROM, ReducedLayers
from engine.render.self_shadow import SelfShadowing
from engine.render.sprites import disc_columns, max_radius
from engine.render.view import NEAR, Raster, View, project_at, view_depth
from engine.sim import fields
from engine.sim.kinds import dispatch
from engine.sim.pool import ParticlePool, SlotState
from engine.sim.schedule import deals, dealt, dealt_range, dealt_row, each_slot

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
#: How far the light of a lit sprite wraps past the terminator: diffuse = (n · l + w) / (1 + w), the
#: wrap lighting games use for scattering media, so a puff's shadow side falls off over 60° more
#: than a solid's would rather than ending at its silhouette's middle.
LIGHT_WRAP = 0.5


def tile_grid(width: int, height: int) -> tuple[int, int]:
    """Tiles across and down an image of ``width`` × ``height`` px, the last ones partly filled."""
    return -(-width // TILE), -(-height // TILE)


def reduced_size(width: int, height: int, factor: int) -> tuple[int, int]:
    """Pixels across and down the layer at 1 / ``factor`` of a ``width`` × ``height`` image."""
    return -(-width // factor), -(-height // factor)


def entry_capacity(capacity: int) -> int:
    return int(min(max(ENTRIES_PER_SLOT * capacity, MIN_ENTRIES), MAX_ENTRIES))


@ti.data_oriented
class TranslucentRenderer:
    """Composites every ``over`` kind into ``framebuffer.over``."""

    def __init__(self, pool: ParticlePool, appearance: Appearance, framebuffer: Framebuffer, geometry=None,
                 keeps_depth: bool = False, light=None):
        self.pool = pool
        self.appearance = appearance
        self.looks = appearance.looks
        self.over_looks = [(k, look) for k, look in enumerate(self.looks) if look.over]
        # The scene's light (engine.render.looks.Light) for lit sprites: toward it, its intensity, ambient.
        self.light = (tuple(light.direction), light.intensity, light.ambient) if light is not None else \
            ((0.0, 1.0, 0.0), 1.0, 1.0)
        self.framebuffer = framebuffer
        self.raster = Raster(framebuffer.width, framebuffer.height)
        self.geometry = geometry
        self.has_geometry = geometry is not None
        self.samples_per_side = geometry.ss if geometry is not None else 1  # opaque depth samples a pixel
        self.max_radius = max_radius(framebuffer.height)
        width, height = framebuffer.width, framebuffer.height
        self.half_from, self.quarter_from = HALF_FROM, QUARTER_FROM
        self.reduces = self.half_from < self.max_radius and any(look.reducible for _k, look in self.over_looks)
        self.levels = self.level_grids(width, height, self.reduces)
        self.tiles_x, self.tiles_y = self.levels[0][4], self.levels[0][5]
        self.tile_total = self.levels[-1][6] + self.levels[-1][4] * self.levels[-1][5]
        self.entry_count = entry_capacity(pool.capacity)
        # keeps_depth: each pixel's Σ T α z survives the pass, for a depth layer
        # (engine.render.depth) to read; the reduced layers need it within the pass.
        self.keeps_depth = keeps_depth
        self.tracks_depth = self.reduces or keeps_depth
        fields.allocate(self, self._own_layout(pool.capacity, self.levels, width, height, self.tracks_depth))
        self.reduced = ReducedLayers(framebuffer, geometry, self.levels, TILE) if self.reduces else None
        shadowing = [k for k, look in self.over_looks if look.self_shadows]
        self.shadow = SelfShadowing(appearance, shadowing, self.light[0]) if shadowing else None

    @staticmethod
    def level_grids(width: int, height: int, reduces: bool) -> list[tuple[int, ...]]:
        """Per layer (full, then half and quarter where sprites may be reduced): (factor, first row
        in its field, width, height [its px], tiles across, tiles down, index of its first tile)."""
        levels, base, row = [], 0, 0
        for factor in (1, 2, 4) if reduces else (1,):
            w, h = reduced_size(width, height, factor)
            tiles_x, tiles_y = tile_grid(w, h)
            levels.append((factor, row, w, h, tiles_x, tiles_y, base))
            base += tiles_x * tiles_y
            row += h if factor > 1 else 0
        return levels

    @staticmethod
    def layout(capacity: int, width: int, height: int, reduces: bool = False, keeps_depth: bool = False) -> list:
        """Every field of the pass over a pool of ``capacity`` slots, as (FieldSpec, shape) pairs.

        ``reduces``: whether some translucent kind may be drawn at reduced resolution
        (:attr:`engine.render.appearance.KindLook.reducible`), which adds the reduced layers'
        fields (:class:`engine.render.reduced_layers.ReducedLayers`).
        ``keeps_depth``: whether each pixel's opacity-weighted depth is kept for a depth layer.
        """
        levels = TranslucentRenderer.level_grids(width, height, reduces)
        own = TranslucentRenderer._own_layout(capacity, levels, width, height, reduces or keeps_depth)
        return own + (ReducedLayers.layout(levels) if reduces else [])

    @staticmethod
    def _own_layout(capacity: int, levels: list, width: int, height: int, tracks_depth: bool) -> list:
        """The pass's fields but the reduced layers': the tiles' counts and ranges, the entry list,
        and where depth is tracked, the full layer's opacity-weighted depth."""
        tiles, spec = sum(lv[4] * lv[5] for lv in levels), fields.FieldSpec
        layout = [(spec("tile_count", ti.i32), tiles), (spec("tile_start", ti.i32), tiles + 1),
                  (spec("tile_fill", ti.i32), tiles), (spec("entries", ti.u64), entry_capacity(capacity)),
                  (spec("dropped", ti.i64), ())]
        if tracks_depth:
            layout.append((spec("over_depth", float), (height, width)))  # full layer's Σ T α z [m]
        return layout

    def stage_names(self) -> list[str]:
        names = sorted({k.look.name for k in self.looks if k.over})
        out = [f"render: {n}s (premultiplied over, depth-sorted in {TILE} px tiles)" for n in names]
        if self.reduces:
            out.append(f"render: soft translucent sprites from {HALF_FROM:g} px radius at half, from "
                       f"{QUARTER_FROM:g} px at quarter resolution, upsampled against depth")
        if self.shadow is not None:
            out += self.shadow.stage_names()
        return out

    @ti.func
    def take_depth(self, y: ti.i32, x: ti.i32):
        """Pixel (y, x)'s opacity over the frame and the opacity-weighted mean view depth [m] of its
        sprites (0 where none), read once a frame (``keeps_depth``), then cleared."""
        opacity = 1.0 - self.framebuffer.over[y, x].w
        depth = self.over_depth[y, x] / ti.max(opacity, 1e-6)
        self.over_depth[y, x] = 0.0
        return opacity, depth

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
    def _level_of(self, kind: ti.template(), r: float) -> ti.i32:
        """The layer a sprite of drawn radius ``r`` [px] goes to: 0 full, 1 half, 2 quarter resolution."""
        level = 0
        if ti.static(self.reduces and kind.reducible):
            if r >= self.quarter_from:
                level = 2
            elif r >= self.half_from:
                level = 1
        return level

    @ti.func
    def _grid(self, level: ti.i32):
        """Layer ``level``'s (factor, first row, width, height, tiles across, first tile)."""
        f, row0, w, h, tiles_x, _ty, base = ti.static(self.levels[0])
        factor, row, width, height, across, first = f, row0, w, h, tiles_x, base
        for lv in ti.static(range(1, len(self.levels))):
            if level == lv:
                f, row0, w, h, tiles_x, _ty, base = ti.static(self.levels[lv])
                factor, row, width, height, across, first = f, row0, w, h, tiles_x, base
        return factor, row, width, height, across, first

    @ti.func
    def _pixel_range(self, centre: vec2, reach: float, level: ti.i32):
        """Layer ``level``'s pixels (x0, x1, y0, y1) a sprite reaches; layer 0's are the image's."""
        factor, _row, width, height, _across, _first = self._grid(level)
        lo_x, hi_x, lo_y, hi_y = centre.x - reach, centre.x + reach, centre.y - reach, centre.y + reach
        if level > 0:
            inv = 1.0 / factor
            lo_x, hi_x, lo_y, hi_y = lo_x * inv, hi_x * inv, lo_y * inv, hi_y * inv
        x0 = ti.max(ti.i32(ti.floor(lo_x)), 0)
        x1 = ti.min(ti.i32(ti.ceil(hi_x)), width - 1)
        y0 = ti.max(ti.i32(ti.floor(lo_y)), 0)
        y1 = ti.min(ti.i32(ti.ceil(hi_y)), height - 1)
        return x0, x1, y0, y1

    @ti.func
    def _tiles_of(self, i: ti.i32, view: ti.template()):
        """Tiles (tx0, tx1, ty0, ty1) of its layer a translucent particle ``i`` touches, the index of that
        layer's first tile and its tiles across, its sort key (view depth bits << 32 | slot: unique, so the
        order never depends on threads), and whether it is drawn."""
        tx0, tx1, ty0, ty1, first, across = 0, 0, 0, 0, 0, 0
        key = ti.u64(0)
        drawn = False
        if self.pool.state[i] == SlotState.ALIVE:
            tx0, tx1, ty0, ty1, first, across, key, drawn = dispatch(
                self.pool.kind_of(i), self.over_looks, self._tiles_of_kind, (i, view),
                (0, 0, 0, 0, 0, 0, ti.u64(0), False))
        return tx0, tx1, ty0, ty1, first, across, key, drawn

    @ti.func
    def _tiles_of_kind(self, kind: ti.template(), i: ti.i32, view: ti.template()):
        """:meth:`_tiles_of` for particle ``i`` of the translucent look ``kind``."""
        centre, z, r, reach, dim, shown = self._footprint(i, kind, view)
        level = self._level_of(kind, r)
        _factor, _row, _width, _height, across, first = self._grid(level)
        x0, x1, y0, y1 = self._pixel_range(centre, reach, level)
        key = (ti.cast(ti.bit_cast(ti.cast(z, ti.f32), ti.u32), ti.u64) << ti.u64(32)) | ti.cast(i, ti.u64)
        return x0 // TILE, x1 // TILE, y0 // TILE, y1 // TILE, first, across, key, shown and x0 <= x1 and y0 <= y1

    @ti.func
    def _seen(self, y: ti.i32, x: ti.i32, depth: float, soft: ti.template()) -> float:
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
    def _composite(self, kind: ti.template(), i: ti.i32, tx: ti.i32, ty: ti.i32, level: ti.i32,
                   view: ti.template()):
        """Composite sprite ``i`` under what its pixels of tile (ty, tx) of layer ``level`` already hold."""
        if ti.static(self.reduces and kind.reducible):
            if level > 0:
                self._composite_in(kind, i, tx, ty, level, view, True)
            else:
                self._composite_in(kind, i, tx, ty, level, view, False)
        else:
            self._composite_in(kind, i, tx, ty, level, view, False)

    @ti.func
    def _composite_in(self, kind: ti.template(), i: ti.i32, tx: ti.i32, ty: ti.i32, level: ti.i32,
                      view: ti.template(), reduced: ti.template()):
        """:meth:`_composite` into the full layer (``fb.over``) or a ``reduced`` one."""
        fb = self.framebuffer
        look = self.appearance
        centre, z, r, reach, dim, drawn = self._footprint(i, kind, view)
        a = look.life_fraction(i)
        color, opacity = look.light(i, kind, a)
        opacity *= dim
        theta = look.angle(i)
        c, s = ti.cos(theta), ti.sin(theta)
        first, second, w = look.frame(i, kind, a)
        toward = vec3(0.0)  # the light's direction in the sprite's frame: right, up, toward the camera
        if ti.static(kind.lit):
            d = vec3(self.light[0])
            toward = vec3(d.dot(view.right), d.dot(view.up), -d.dot(view.forward))
        factor, row, width, height, _across, _first = self._grid(level)
        x0, x1, y0, y1 = self._pixel_range(centre, reach, level)
        x0, x1 = ti.max(x0, tx * TILE), ti.min(x1, ti.min((tx + 1) * TILE, width) - 1)
        y0, y1 = ti.max(y0, ty * TILE), ti.min(y1, ti.min((ty + 1) * TILE, height) - 1)
        inv_r = 1.0 / r
        if ti.static(not reduced):  # the spans the resolve must read (a clear pixel in them resolves as clear)
            self._mark_rows(y0, y1 + 1, x0, x1)
        for py in range(y0, y1 + 1):
            first_x, last_x = x0, x1
            if ti.static(kind.round):
                first_x, last_x = disc_columns(centre.x, centre.y - (float(py) + 0.5) * factor, reach, x0, x1,
                                               float(factor))
            for px in range(first_x, last_x + 1):
                held = vec4(0.0)
                if ti.static(reduced):
                    held = self.reduced.over[row + py, px]
                else:
                    held = fb.over[py, px]
                if held.w > OPAQUE:
                    offset = vec2(float(px) + 0.5 - centre.x, centre.y - float(py) - 0.5) * inv_r
                    if ti.static(reduced):  # the reduced pixel's centre in image pixels
                        offset = vec2((float(px) + 0.5) * factor - centre.x,
                                      centre.y - (float(py) + 0.5) * factor) * inv_r
                    texel = look.coverage(kind, offset, c, s, first, second, w)
                    alpha = ti.min(texel.w * opacity, 1.0)
                    if alpha > 0.0:
                        seen = 1.0
                        if ti.static(self.has_geometry):
                            if ti.static(reduced):
                                seen = self.reduced.seen(row + py, px, z, kind.soft)
                            else:
                                seen = self._seen(py, px, z, kind.soft)
                        alpha *= seen
                        shade = 1.0
                        if ti.static(kind.lit):
                            reaching = 1.0  # the share of the direct light the puffs in front let through
                            if ti.static(kind.self_shadows):
                                reaching = self.shadow.transmittance[i]
                            shade = self._shade(offset, toward, reaching)
                        premultiplied = color * texel.xyz * (opacity * seen * shade)
                        # "under": what is already composited lies in front.
                        under = vec4(held.xyz + held.w * premultiplied, held.w * (1.0 - alpha))
                        if ti.static(reduced):
                            self.reduced.over[row + py, px] = under
                            self.reduced.layer_depth[row + py, px] += held.w * alpha * z
                        else:
                            fb.over[py, px] = under
                            if ti.static(self.tracks_depth):
                                self.over_depth[py, px] += held.w * alpha * z

    @ti.func
    def _shade(self, offset: vec2, toward: vec3, reaching: float) -> float:
        """The light on a lit sprite at ``offset`` (from its centre, in radii: x right, y up): the
        scene's ambient share plus its wrapped diffuse, on the normal of the sphere seen there, the
        diffuse times ``reaching`` (self-shadowing; 1 without). ``toward``: the direction to the light
        in the same frame (z toward the camera)."""
        _direction, intensity, ambient = ti.static(self.light)
        n = vec3(offset.x, offset.y, ti.sqrt(ti.max(1.0 - offset.dot(offset), 0.0))).normalized(1e-6)
        diffuse = ti.max((n.dot(toward) + LIGHT_WRAP) / (1.0 + LIGHT_WRAP), 0.0) * intensity
        return ambient + (1.0 - ambient) * diffuse * reaching

    @ti.func
    def _mark_rows(self, y0: ti.i32, y1: ti.i32, x0: ti.i32, x1: ti.i32):
        """Mark the spans holding columns ``x0`` to ``x1`` of rows ``y0`` to ``y1 − 1`` for the resolve."""
        fb = self.framebuffer
        for y in range(y0, y1):
            for span in range(fb.span_of(x0), fb.span_of(x1) + 1):
                fb.mark(y, span * SPAN)

    @ti.func
    def _bin(self, view: ti.template(), writes: ti.template()):
        """Every drawn sprite's tiles, the pool's slots dealt to the threads in blocks
        (:func:`engine.sim.schedule.each_slot`): counted into ``tile_count``, or with ``writes`` its
        key written into each tile's range of ``entries`` (the write order varies between runs,
        the set does not). A parallel loop at the top level of the kernel that calls it."""
        each_slot(self.pool.capacity, self._bin_slot, (view, writes))

    @ti.func
    def _bin_slot(self, i: ti.i32, view: ti.template(), writes: ti.template()):
        tx0, tx1, ty0, ty1, first, across, key, drawn = self._tiles_of(i, view)
        if drawn:
            for ty in range(ty0, ty1 + 1):
                for tx in range(tx0, tx1 + 1):
                    t = first + ty * across + tx
                    if ti.static(writes):
                        e = self.tile_start[t] + ti.atomic_add(self.tile_fill[t], 1)
                        if e < self.entry_count:
                            self.entries[e] = key
                        else:
                            ti.atomic_add(self.dropped[None], 1)
                    else:
                        ti.atomic_add(self.tile_count[t], 1)

    # -- the pass -----------------------------------------------------------

    def draw(self, view: View) -> None:
        """Composite every translucent particle seen from ``view`` (after the self-shadowing's march)."""
        if self.shadow is not None:
            self.shadow.update()
        self._draw(view)

    @ti.kernel
    def _draw(self, view: View):
        tiles = ti.static(self.tile_total)
        if ti.static(self.reduces):
            self.reduced.prepare()
        # 1. Count each tile's sprites.
        for t in range(tiles):
            self.tile_count[t] = 0
            self.tile_fill[t] = 0
        self._bin(view, False)
        # 2. Each tile's range of the entry list.
        ti.loop_config(serialize=True)
        for t in range(tiles + 1):
            if t == 0:
                self.tile_start[0] = 0
            else:
                self.tile_start[t] = self.tile_start[t - 1] + self.tile_count[t - 1]
        # 3. Write each sprite's key into its tiles.
        self._bin(view, True)
        # 4. Per tile of every layer: sort nearest first, then composite. The tiles are dealt to
        # the threads (engine.sim.schedule): a smoke column's tiles hold most of the work.
        for k in range(ti.static(dealt_range(tiles))):
            t = dealt(k, tiles)
            if t < 0:
                continue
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
            level = 0
            for lv in ti.static(range(1, len(self.levels))):
                if t >= self.levels[lv][6]:
                    level = lv
            _factor, _row, _width, _height, across, first = self._grid(level)
            tx, ty = (t - first) % across, (t - first) // across
            for e in range(start, end):
                i = ti.cast(self.entries[e] & ti.u64(0xFFFFFFFF), ti.i32)
                dispatch(self.pool.kind_of(i), self.over_looks, self._composite, (i, tx, ty, level, view))
        # 5. The reduced layers into the full one, in the full tiles they reach.
        if ti.static(self.reduces):
            for t in range(self.tiles_x * self.tiles_y):
                tx, ty = t % self.tiles_x, t // self.tiles_x
                joins = self.reduced.reaches(tx, ty, self.tile_count)
                self.reduced.tile_joins[t] = joins
                if joins:
                    # The resolve reads the whole tile's spans: marked per pixel in the join
                    # below, the store cost it 5 ms a 1280x720 smoke frame on one thread.
                    self._mark_rows(ty * TILE, ti.min(ty * TILE + TILE, self.framebuffer.height),
                                    tx * TILE, ti.min(tx * TILE + TILE, self.framebuffer.width) - 1)
            fb = self.framebuffer
            # Rows dealt to the threads, as the tiles, each row's spans in order; on a GPU, where
            # nothing is dealt, a pixel a thread (a span a thread cost the CPU nothing, 4 ms a
            # tornado frame less than a pixel an iteration).
            per = ti.static(SPAN if deals() else 1)
            runs = ti.static(-(-fb.width // per))
            for k in range(ti.static(dealt_range(fb.height, runs))):
                y, run = dealt_row(k, fb.height, runs)
                if y < 0:
                    continue
                for x in range(run * per, ti.min(run * per + per, fb.width)):
                    if self.reduced.tile_joins[(y // TILE) * self.tiles_x + x // TILE]:
                        self.reduced.join(y, x, self.over_depth, self.keeps_depth)
                    elif ti.static(not self.keeps_depth):
                        self.over_depth[y, x] = 0.0
