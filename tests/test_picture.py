"""An image as a surface pattern: box-filtered means from its summed-area table, bilinear up close."""

import numpy as np
import pytest
import taichi as ti
from PIL import Image

import engine
from engine import Box, Camera, EmberError, Floor, Hidden, Light, ParticleKind, Picture, Scene

vec2 = ti.math.vec2


def srgb(linear):
    """8-bit sRGB of linear values (IEC 61966-2-1), as an image stores them."""
    linear = np.asarray(linear, float)
    encoded = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
    return np.round(np.clip(encoded, 0, 1) * 255).astype(np.uint8)


@pytest.fixture(scope="module")
def picture(tmp_path_factory):
    """A 16 x 8 image of random colours; the Picture of it and its texels (linear, row 0 at the bottom)."""
    rng = np.random.default_rng(5)
    stored = rng.integers(0, 256, (8, 16, 3), dtype=np.uint8)
    path = tmp_path_factory.mktemp("picture") / "wall.png"
    Image.fromarray(stored).save(path)
    pattern = Picture(path)
    return pattern, pattern.texels()


def means(pattern, boxes):
    """The pattern's filtered colour over each (lo, hi) of ``boxes``, from a kernel of the test's."""
    filtered = pattern.filtered_func()
    out = ti.Vector.field(3, float, len(boxes))
    corners = ti.Vector.field(4, float, len(boxes))
    corners.from_numpy(np.asarray([[*lo, *hi] for lo, hi in boxes], np.float32))

    count = len(boxes)

    @ti.kernel
    def read():
        for k in range(count):
            c = corners[k]
            out[k] = filtered(vec2(c[0], c[1]), vec2(c[2], c[3]))

    read()
    return out.to_numpy().astype(np.float64)


def test_box_means_are_the_image_s_over_whole_tiles_texel_blocks_and_across_the_seam(picture):
    pattern, texels = picture
    height, width = texels.shape[:2]
    boxes = [((0.0, 0.0), (1.0, 1.0)),  # one whole tile: the image's mean
             ((-2.0, 3.0), (1.0, 5.0)),  # three by two tiles, anywhere
             ((0.25, 0.0), (0.75, 0.5)),  # a block of 8 x 4 texels
             ((0.875, 0.5), (1.125, 1.0))]  # 4 x 4 texels, half of them past the right edge
    got = means(pattern, boxes)
    wrapped = np.concatenate([texels, texels], axis=1)
    expected = [texels.mean(axis=(0, 1)), texels.mean(axis=(0, 1)), texels[0:4, 4:12].mean(axis=(0, 1)),
                wrapped[4:8, 14:18].mean(axis=(0, 1))]
    # float32 sums of colours less their mean, a few units at most: 1e-5 of a unit over boxes of 16 texels.
    np.testing.assert_allclose(got, expected, atol=1e-5)


def test_a_small_box_is_the_bilinear_sample_at_its_centre(picture):
    pattern, texels = picture
    height, width = texels.shape[:2]
    # At a texel's centre, the texel; halfway between two, their mean; at the corner of four, theirs.
    at = [((2.5 / width, 3.5 / height),) * 2, ((3.0 / width, 3.5 / height),) * 2,
          ((0.0, 0.0),) * 2]
    got = means(pattern, [(lo, hi) for lo, hi in at])
    corner = (texels[0, 0] + texels[0, -1] + texels[-1, 0] + texels[-1, -1]) / 4.0  # wraps at (0, 0)
    np.testing.assert_allclose(got, [texels[3, 2], (texels[3, 2] + texels[3, 3]) / 2.0, corner], atol=1e-6)


def test_a_pictured_floor_shows_the_image_s_colour(tmp_path):
    """A one-colour image on a floor lit by ambient light alone: the floor is that colour times the ambient
    share, as a Solid of the same colour."""
    colour = np.array([0.2, 0.5, 0.1])
    Image.fromarray(np.tile(srgb(colour), (4, 4, 1))).save(tmp_path / "green.png")
    decoded = Picture(tmp_path / "green.png").texels()[0, 0]  # what the 8-bit file holds, decoded

    def floor_light(pattern):
        scene = Scene(name="f", description="", kinds=(ParticleKind("p", look=Hidden()),), emitters=(),
                      floor=Floor(pattern=pattern, extent=1e4), light=Light(intensity=0.0, ambient=0.5),
                      camera=Camera(position=(0.0, 3.0, 0.0), look_at=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0)))
        world = engine.build(scene, 32, 32)
        world.step()
        return world.render_linear().rgba[..., :3]

    pictured = floor_light(Picture(tmp_path / "green.png"))
    np.testing.assert_allclose(pictured, np.broadcast_to(0.5 * decoded, pictured.shape), atol=1e-5)
    with pytest.raises(EmberError, match="Picture: no image file"):
        Picture(tmp_path / "none.png")
    Box(pattern=Picture(tmp_path / "green.png"))  # a prop takes it as any pattern
