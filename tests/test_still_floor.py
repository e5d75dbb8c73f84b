"""The still floor: while the camera holds still, the floor lives in the backdrop and only the pixels a
primitive covers (or covered a frame before) are shaded and resolved; every frame is the same as when
everything is drawn anew."""

import numpy as np
import pytest

from engine import Emitter, Floor, Mesh, ParticleKind, Plane, Point, Scene, Uniform
from engine.app import resident
from engine.app.discovery import load_scene
from engine.render.camera import Camera
from engine.render.framebuffer import SPAN
from engine.render.geometry import GeometryRenderer
from engine.sim.timing import NO_CLOCK

WIDTH, HEIGHT, FRAMES = 128, 72, 14


def tumbling_cubes() -> Scene:
    """Mesh particles thrown up from a floor that they fall back onto, for a still camera."""
    cube = ParticleKind("cube", look=Mesh("cube"), color=(0.8, 0.3, 0.2), size=0.15, rotation=Uniform(0.0, 6.0),
                        spin=Uniform(2.0, 6.0))
    return Scene(name="cubes", description="", kinds=(cube,), capacity=64,
                 emitters=(Emitter("cube", shape=Point((0.0, 0.2, 0.0)), rate=40.0,
                                   velocity=Uniform((-1.5, 2.0, -1.0), (1.5, 4.0, 1.0))),),
                 colliders=(Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), elasticity=0.3),),
                 camera=Camera(position=(0.0, 1.5, 6.0), look_at=(0.0, 0.8, 0.0), fov=50.0),
                 floor=Floor(tile=1.0, extent=10.0))


def world_of(preset):
    """A world of ``preset`` (seed 4) at its start, and whether it is new (has drawn nothing yet): the
    resident world rewound where the last one built was the same (:mod:`engine.app.resident`)."""
    return resident.world_for(tumbling_cubes() if preset == "cubes" else load_scene(preset), WIDTH, HEIGHT, seed=4)


def frames(world, monkeypatch, still: bool):
    """Each frame's opaque image, a transparent one every fourth frame, and one frame seen from another
    camera in the middle; ``still`` False draws every frame as if the camera had moved."""
    with monkeypatch.context() as patch:
        if not still:
            draw = GeometryRenderer.draw
            patch.setattr(GeometryRenderer, "draw", lambda self, view, clock=NO_CLOCK, moved=True:
                          draw(self, view, clock, True))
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


# A tube; a surface with a ball's shadow on the floor; mesh particles; smoke, whose translucent pass
# (at full and at reduced resolution) marks the spans the resolve must draw over the backdrop's floor.
# Every kind of primitive marks the row spans it rasterises into, and the shade passes over the others.
@pytest.mark.parametrize("preset", ["rope", "cloth", "cubes", "smoke", "waterfall", "sparks"])
def test_frames_with_the_still_floor_are_the_frames_drawn_anew(preset, monkeypatch):
    world, fresh = world_of(preset)
    assert fresh  # the still frames start from a renderer that has drawn nothing
    still, cached = frames(world, monkeypatch, still=True)
    world, _ = world_of(preset)  # rewound: the same frames again, each drawn anew
    anew, never = frames(world, monkeypatch, still=False)
    assert not any(never)
    # The first frame and the one from the other camera draw everything; the rest use the backdrop
    # (the transparent image after the other camera's moves the camera back and draws everything).
    assert cached[0] is False and cached[FRAMES // 2] is False
    assert sum(cached) == FRAMES - 2
    for k, (a, b) in enumerate(zip(still, anew)):
        np.testing.assert_array_equal(a, b, err_msg=f"{preset} image {k}")


def test_the_still_floor_shades_only_what_moves():
    world, _ = world_of("rope")
    for _ in range(3):
        world.step()
        world.render()
    geometry = world.geometry
    assert geometry.cached
    # Pixels a primitive covered in the last frame are the only ones marked to get their floor back.
    dirty = geometry.floor_dirty.to_numpy()
    assert 0 < dirty.sum() < 0.2 * dirty.size
    # The shade reads only the row spans the rasteriser reached in the last two frames: every dirty
    # pixel lies in one of them, and they are a small part of the frame.
    reached = geometry.raster_marks_before.to_numpy()
    assert 0 < reached.sum() < 0.3 * reached.size
    rows, columns = np.nonzero(dirty)
    assert reached[rows, columns // SPAN].all()
