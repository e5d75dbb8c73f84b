"""Dealt loops (engine.sim.schedule): every item once, every task a share of the whole range."""

import numpy as np
import pytest
import taichi as ti

import engine
from engine.app.discovery import load_scene
from engine.sim import schedule
from engine.sim.schedule import LANES, dealt, dealt_range, dealt_row

#: Iterations of one task of Taichi's CPU loops (its smallest).
TASK = 512


def dealt_items(count: int) -> np.ndarray:
    """The item of each iteration of a dealt loop over ``count`` items, as a kernel computes it."""
    out = ti.field(ti.i32, dealt_range(count))

    @ti.kernel
    def fill():
        for k in range(ti.static(dealt_range(count))):
            out[k] = dealt(k, count)

    fill()
    return out.to_numpy()


@pytest.mark.parametrize("count", [1, 2, 63, 720, 1220, 50_000])
def test_every_item_is_dealt_once(count):
    items = dealt_items(count)
    assert np.array_equal(np.sort(items[items >= 0]), np.arange(count))


@pytest.mark.parametrize("count", [1220, 50_000])
def test_each_task_spans_the_range(count):
    """What makes the threads share uneven work: the items of every task of 512 iterations come
    from as many of the segments of the range as the task holds items (every segment where it
    holds more; the last segment's rows run out first, hence one fewer), so work confined to one
    part of the range is spread over all tasks."""
    items = dealt_items(count)
    assert len(items) // TASK >= 16  # enough tasks for the threads to balance as they take them
    rows = -(-count // LANES)
    filled = len(np.unique(np.arange(count) // rows))  # segments holding items (1220 = 61 x 20: 61)
    for start in range(0, len(items) - TASK + 1, TASK):
        task = items[start:start + TASK]
        held = task[task >= 0]
        segments = len(np.unique(held // rows))
        assert segments >= min(len(held), filled - 1)


def test_rows_are_dealt_whole():
    rows, columns = 720, 40
    out = ti.Vector.field(2, ti.i32, dealt_range(rows, columns))

    @ti.kernel
    def fill():
        for k in range(ti.static(dealt_range(rows, columns))):
            row, column = dealt_row(k, rows, columns)
            out[k] = ti.Vector([row, column])

    fill()
    cells = out.to_numpy()
    cells = cells[cells[:, 0] >= 0]
    assert len({tuple(c) for c in cells}) == rows * columns == len(cells)
    # A row's columns come one after another, in order.
    assert np.array_equal(cells[:columns, 1], np.arange(columns))
    assert len(set(cells[:columns, 0])) == 1


def test_nothing_is_dealt_off_the_cpu(monkeypatch):
    monkeypatch.setattr(schedule, "deals", lambda: False)
    assert dealt_range(1220) == 1220
    assert dealt_range(720, 40) == 720 * 40


def rendered(name: str, frames: int = 8) -> list[np.ndarray]:
    world = engine.build(load_scene(name), 96, 54, seed=3)
    images = []
    for _ in range(frames):
        world.step()
        images.append(world.render().copy())
    return images


# fountain: the motion, the additive and translucent passes with their reduced layers, the
# lifecycle; confetti: mesh particles through the rasteriser, the shade and the resolve.
@pytest.mark.parametrize("preset", ["fountain", "confetti"])
def test_frames_are_the_same_dealt_or_not(preset, monkeypatch):
    """The loops as a GPU runs them (nothing dealt, a slot block one slot) draw the very frames the
    dealt ones do: the maps only choose which thread works on an item."""
    dealt_frames = rendered(preset)
    monkeypatch.setattr(schedule, "deals", lambda: False)
    plain_frames = rendered(preset)
    for k, (a, b) in enumerate(zip(dealt_frames, plain_frames)):
        assert np.array_equal(a, b), f"frame {k} differs"
