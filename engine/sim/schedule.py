"""Dealing a parallel loop's work evenly to the CPU's threads.

Taichi's CPU backend runs a top-level ``for`` loop as tasks of at least 512
consecutive iterations (its adaptive block size, min(1024, max(512,
n / (32 · threads)))), which the threads take in turn. A loop of 512
iterations or fewer therefore runs on one thread, and a loop whose work is
uneven along its range runs mostly on the thread that takes the heavy
tasks: the tiles where a smoke column stands, the rows of an image a cloud
covers, the low slots of a pool where the living particles are. Measured on
the 2-core machine, a loop of 1,220 items whose first third held the work
took 0.27 s with two threads and with one; with its items dealt, 0.14 s.

:func:`dealt` maps a loop's k-th iteration to the item it works on so that
any contiguous run of iterations visits every part of the range alike: the
items are cut into ``LANES`` equal segments, and the j-th non-empty
iteration works on row j // ``LANES`` of segment j % ``LANES`` (a transpose). Taichi
hands the threads tasks of at least 512 consecutive iterations, so a loop
over few items gives each item several iterations, all but one empty
(:data:`MIN_ITERATIONS`): every task then holds items from as many segments
as it holds items (all of them where it holds 64 or more), and there are
enough tasks for the threads to share them out as they finish.

Each item is worked on by the same code whatever its iteration, so what a
loop writes does not change, only which thread writes it: frames stay bit
for bit the same for any thread count. Consecutive iterations of one thread
land far apart, so an item should be work that lies together in memory: a
block of pool slots (:func:`each_slot`), a tile, or an image row of spans
(:func:`dealt_row`; dealing the 32-pixel spans singly made a tornado frame's
shade and resolve, where every span is busy, twice as slow as dealing their
rows). On a GPU, where every item has a thread of its own, nothing is
dealt: the maps are the identity and a slot block is one slot.
"""

import taichi as ti

#: Segments a dealt range is cut into (see above): work confined to 1/64 of the range still goes
#: to two threads alike.
LANES = 64
#: Iterations a dealt loop has at least. Taichi runs a CPU loop as tasks of at least 512
#: consecutive iterations that the threads take in turn, so a loop of 512 iterations or fewer
#: runs on one thread whatever its work (measured: 64 to 512 heavy iterations took the same
#: time with two threads as with one, 1,024 half of it). A dealt loop over fewer items than this
#: gives each item several iterations, all but one empty (a few nanoseconds each), so that its
#: tasks number 16 or more; as each holds items from all over the range, that balances 16 threads.
MIN_ITERATIONS = 1 << 13


def deals() -> bool:
    """Whether loops are dealt: on the CPU backends of the running Taichi program."""
    return ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)


#: Pool slots one dealt item holds on the CPU, at least: a block's slots lie together in every
#: attribute's array, so a thread reads each attribute in runs of cache lines. Dealt slot by
#: slot, the ballistic bench's full pool of 1e6 particles took 15.9 ms a motion launch against
#: 7.0 undealt; in blocks of 64, 8.4 to 9.4; in blocks of capacity / 4096 (244 slots), 6.8.
CPU_SLOTS_PER_BLOCK = 64
#: Blocks a large pool is dealt in, at most (:func:`slots_per_block`): 64 to a segment.
MAX_SLOT_BLOCKS = 64 * 64


def slots_per_block(capacity: int) -> int:
    """Pool slots one dealt item of a loop over a pool of ``capacity`` slots holds: at least
    :data:`CPU_SLOTS_PER_BLOCK`, more in a pool of over :data:`MAX_SLOT_BLOCKS` such blocks, so
    the runs a thread reads grow with the pool (one slot on a GPU)."""
    if not deals():
        return 1
    return max(CPU_SLOTS_PER_BLOCK, -(-capacity // MAX_SLOT_BLOCKS))


def slot_blocks(capacity: int) -> int:
    """Dealt items of a loop over a pool of ``capacity`` slots. Such a loop runs
    ``for k in range(ti.static(dealt_range(blocks)))``, takes ``b = dealt(k, blocks)`` and walks
    slots ``b * per`` to ``min(b * per + per, capacity) - 1`` in order (``per``:
    :func:`slots_per_block` of the capacity)."""
    return -(-capacity // slots_per_block(capacity))


def _stride(count: int, columns: int = 1) -> int:
    """Iterations per item of a dealt loop over ``count`` items of ``columns`` iterations each."""
    return max(1, -(-MIN_ITERATIONS // max(count * columns, 1)))


def dealt_range(count: int, columns: int = 1) -> int:
    """Iterations of a loop that deals ``count`` items (:func:`dealt`), or ``count`` rows of
    ``columns`` each (:func:`dealt_row`); on a GPU, ``count * columns``."""
    if not deals():
        return count * columns
    return -(-count // LANES) * LANES * _stride(count, columns) * columns


@ti.func
def _item(j: ti.i32, count: ti.template()) -> ti.i32:
    """Position ``j`` of the transposed order over ``count`` items, -1 past the last."""
    rows = ti.static(-(-count // LANES))
    item = (j % LANES) * rows + j // LANES
    if item >= count:
        item = -1
    return item


@ti.func
def dealt(k: ti.i32, count: ti.template()) -> ti.i32:
    """The item (0 .. ``count`` − 1) that iteration ``k`` of ``range(dealt_range(count))`` works
    on, or -1 for an empty iteration."""
    item = k
    if ti.static(deals()):
        stride = ti.static(_stride(count))
        item = -1
        if k % stride == 0:
            item = _item(k // stride, count)
    return item


@ti.func
def dealt_row(k: ti.i32, rows: ti.template(), columns: ti.template()):
    """The (row, column) that iteration ``k`` of ``range(dealt_range(rows, columns))`` works on:
    the rows dealt (-1 for an empty iteration), the columns of a row in order, so that a thread
    walks whole rows of a ``rows`` x ``columns`` grid (an image's row spans)."""
    row, column = k // columns, k % columns
    if ti.static(deals()):
        stride = ti.static(_stride(rows, columns))
        dealt_row_index = -1
        if row % stride == 0:
            dealt_row_index = _item(row // stride, rows)
        row = dealt_row_index
    return row, column


@ti.func
def each_slot(capacity: ti.template(), body: ti.template(), args: ti.template() = ()):
    """``body(i, *args)`` for every slot ``i`` of a pool of ``capacity`` slots, the slots dealt in
    blocks (:func:`slot_blocks`) and walked in order within each: a parallel loop at the top
    level of the kernel that calls it. ``body`` is a ``@ti.func``, inlined; ``args`` passed as
    they stand (a template stays a template)."""
    blocks, per = ti.static(slot_blocks(capacity), slots_per_block(capacity))
    for k in range(ti.static(dealt_range(blocks))):
        b = dealt(k, blocks)
        if b >= 0:
            for i in range(b * per, ti.min(b * per + per, capacity)):
                body(i, *args)
