"""Every preset, found by discovery, renders a few small frames that show its particles."""

import numpy as np
import pytest
from PIL import Image

import engine
from engine.app.discovery import load_scene, preset_names
from engine.app.frame_loop import render_sequence
from engine.render.camera import camera_at
from engine.render.looks import Hidden

WIDTH, HEIGHT = 128, 72
#: How far [px] drawn light may land from a projected particle or node: the
#: largest sprite, tube or triangle of the presets at this size.
REACH = 4


def drawn_positions(world) -> np.ndarray:
    """World positions of everything drawn: visible, born particles and nodes of visible networks."""
    pool, scene = world.pool, world.scene
    keep = pool.live_mask()
    if pool.age is not None:
        keep &= pool.age.to_numpy() >= 0
    kinds = pool.kind.to_numpy() if pool.kind is not None else np.zeros(pool.capacity, int)
    hidden = [i for i, k in enumerate(scene.kinds) if isinstance(k.look, Hidden)]
    sprites = keep & ~np.isin(kinds, hidden)
    if world.network_stage is not None:
        for network, offset in zip(scene.networks, world.network_stage.offsets):
            if not isinstance(network.look, Hidden):
                sprites[offset:offset + network.node_count] = keep[offset:offset + network.node_count]
    return pool.position.to_numpy()[sprites]


def near_mask(world, positions) -> np.ndarray:
    """Pixels within REACH of a projected position."""
    pixels, depth = camera_at(world.scene.camera, world.time).project(positions, WIDTH, HEIGHT)
    pixels = pixels[depth > 0].astype(int)
    inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < WIDTH) & (pixels[:, 1] >= 0) & (pixels[:, 1] < HEIGHT)
    mask = np.zeros((HEIGHT, WIDTH), bool)
    mask[pixels[inside, 1], pixels[inside, 0]] = True
    grown = mask.copy()
    for dy in range(-REACH, REACH + 1):
        for dx in range(-REACH, REACH + 1):
            grown |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return grown


def test_discovery_finds_the_presets():
    assert {"fireworks", "fountain", "cloth", "rope", "flag", "cloth_fold", "sparks", "dissolve"} <= set(preset_names())


@pytest.mark.parametrize("name", preset_names())
def test_preset_renders_frames_that_show_its_particles(name, tmp_path):
    scene = load_scene(name)
    world = engine.build(scene, WIDTH, HEIGHT)
    frames = max(3, round(0.4 * scene.duration * scene.fps))  # well into the effect
    summary = render_sequence(world, frames, tmp_path, progress=False)
    files = sorted(tmp_path.glob("frame_*.png"))
    assert [f.name for f in files] == [f"frame_{i:04d}.png" for i in range(frames)]
    assert not list(tmp_path.glob("*.tmp"))
    assert summary.stats["nonfinite"] == 0 and summary.stats["alive"] > 0

    last = [np.asarray(Image.open(f)).astype(int) for f in files[-3:]]
    for image in last:
        assert image.shape == (HEIGHT, WIDTH, 3)
        assert image.std() > 3, "the frame is all but uniform"
    assert all(np.abs(a - b).sum() > 0 for a, b in zip(last, last[1:])), "frames do not change"

    # What changes from one frame to the next is where the particles were or are.
    before = drawn_positions(world)
    world.step()
    after_image = world.render().astype(int)
    changed = np.abs(after_image - last[-1]).max(axis=2) > 24
    near = near_mask(world, before) | near_mask(world, drawn_positions(world))
    assert changed.sum() > 0, "nothing moved"
    assert (changed & near).sum() / changed.sum() > 0.98

    if world.geometry is None:  # additive scenes: the bright pixels are particles
        luma = last[-1].mean(axis=2)
        bright = luma > max(luma.max() * 0.5, 40)
        assert bright.sum() > 0 and (bright & near_mask(world, before)).sum() / bright.sum() > 0.98
