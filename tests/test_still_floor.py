"""The still floor: while the camera holds still, the floor lives in the backdrop and only the pixels a
primitive covers (or covered a frame before) are shaded and resolved; every frame is the same as when
everything is drawn anew."""

import numpy as np
import pytest

import engine
from engine.app.discovery import load_scene
from engine.render.camera import Camera
from engine.render.geometry import GeometryRenderer
from engine.sim.timing import NO_CLOCK

WIDTH, HEIGHT, FRAMES = 128, 72, 14


def frames(preset, monkeypatch, still: bool):
    """Each frame's opaque image, a transparent one every fourth frame, and one frame seen from another
    camera in the middle; ``still`` False draws every frame as if the camera had moved."""
    with monkeypatch.context() as patch:
        if not still:
            draw = GeometryRenderer.draw
            patch.setattr(GeometryRenderer, "draw", lambda self, view, clock=NO_CLOCK, moved=True:
                          draw(self, view, clock, True))
        world = engine.build(load_scene(preset), WIDTH, HEIGHT, seed=4)
        scene_camera = world.scene.camera
        aside = Camera(position=(2.0, 3.0, 7.0), look_at=(0.0, 1.0, 0.0), fov=45.0)
        images, cached = [], []
        for k in range(FRAMES):
            world.step()
            images.append(world.render(camera=aside if k == FRAMES // 2 else scene_camera).copy())
            cached.append(world.geometry.cached)
            if k % 4 == 3:
                images.append(world.render(transparent=True).copy())
    return images, cached


# A tube; a surface with a ball's shadow on the floor; smoke, whose translucent pass (at full and at
# reduced resolution) marks the spans the resolve must draw over the backdrop's floor.
@pytest.mark.parametrize("preset", ["rope", "cloth", "smoke"])
def test_frames_with_the_still_floor_are_the_frames_drawn_anew(preset, monkeypatch):
    still, cached = frames(preset, monkeypatch, still=True)
    anew, never = frames(preset, monkeypatch, still=False)
    assert not any(never)
    # The first frame and the one from the other camera draw everything; the rest use the backdrop
    # (the transparent image after the other camera's moves the camera back and draws everything).
    assert cached[0] is False and cached[FRAMES // 2] is False
    assert sum(cached) == FRAMES - 2
    for k, (a, b) in enumerate(zip(still, anew)):
        np.testing.assert_array_equal(a, b, err_msg=f"{preset} image {k}")


def test_the_still_floor_shades_only_what_moves():
    world = engine.build(load_scene("rope"), WIDTH, HEIGHT, seed=4)
    for _ in range(3):
        world.step()
        world.render()
    geometry = world.geometry
    assert geometry.cached
    # Pixels a primitive covered in the last frame are the only ones marked to get their floor back.
    dirty = geometry.floor_dirty.to_numpy()
    assert 0 < dirty.sum() < 0.2 * dirty.size
