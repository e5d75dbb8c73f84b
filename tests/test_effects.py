"""Every preset, found by discovery, renders a few small frames that show its particles."""

import numpy as np
import pytest
from PIL import Image

import engine
from engine.discovery import load_scene, preset_names
from engine.render.looks import Hidden
from engine.run import render_sequence

WIDTH, HEIGHT = 128, 72


def visible_projection_mask(world, radius_px: int) -> np.ndarray:
    """Pixels within ``radius_px`` of a living, born, visible particle's projection."""
    pool, scene = world.pool, world.scene
    live = pool.live_mask()
    if pool.age is not None:
        live &= pool.age.to_numpy() >= 0
    if pool.kind is not None:
        hidden = [i for i, k in enumerate(scene.kinds) if isinstance(k.look, Hidden)]
        live &= ~np.isin(pool.kind.to_numpy(), hidden)
    pixels, depth = scene.camera.project(pool.position.to_numpy()[live], WIDTH, HEIGHT)
    pixels = pixels[depth > 0].astype(int)
    mask = np.zeros((HEIGHT, WIDTH), bool)
    inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < WIDTH) & (pixels[:, 1] >= 0) & (pixels[:, 1] < HEIGHT)
    mask[pixels[inside, 1], pixels[inside, 0]] = True
    grown = mask.copy()
    for dy in range(-radius_px, radius_px + 1):
        for dx in range(-radius_px, radius_px + 1):
            grown |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return grown


def test_discovery_finds_the_presets():
    assert {"fireworks", "fountain"} <= set(preset_names())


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
        assert image.max() >= 120, "the frame is all but blank"
    assert all(np.abs(a - b).sum() > 0 for a, b in zip(last, last[1:])), "frames do not change"

    # Bright pixels lie where living particles project (within the largest sprite footprint).
    luma = last[-1].mean(axis=2)
    bright = luma > luma.max() * 0.5
    near = visible_projection_mask(world, radius_px=4)
    assert bright.sum() > 0 and (bright & near).sum() / bright.sum() > 0.98
