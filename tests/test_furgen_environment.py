"""The world's dominant lights from an equirectangular image (furgen.environment), without Blender."""

import math

import numpy as np
import pytest

from furgen.environment import dominant_lights, texel_directions


def sky(height=64, width=128, ambient=0.1, suns=()):
    """An equirectangular image: a uniform ambient level plus discs of (direction, radius in degrees, radiance)."""
    dirs, _ = texel_directions(height, width)
    img = np.full((height, width, 3), ambient, np.float32)
    for direction, radius, radiance in suns:
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        inside = dirs @ d >= math.cos(math.radians(radius))
        img[inside] += np.asarray(radiance, np.float32)
    return img


def angle(a, b):
    return math.degrees(math.acos(np.clip(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)))


def test_texel_directions_follow_blenders_environment_mapping():
    # u = 1/2 - atan2(d.y, d.x) / 2 pi, v = 1/2 + atan2(d.z, |d.xy|) / pi, row 0 at the bottom (Cycles'
    # equirectangular mapping; tests/test_world_light.py checks it against a render)
    dirs, solid = texel_directions(32, 64)
    u = np.mod(0.5 - np.arctan2(dirs[..., 1], dirs[..., 0]) / (2 * math.pi), 1.0)
    v = np.arctan2(dirs[..., 2], np.hypot(dirs[..., 0], dirs[..., 1])) / math.pi + 0.5
    np.testing.assert_allclose(u, ((np.arange(64) + 0.5) / 64)[None, :].repeat(32, 0), atol=1e-9)
    np.testing.assert_allclose(v, ((np.arange(32) + 0.5) / 32)[:, None].repeat(64, 1), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0)
    assert solid.sum() == pytest.approx(4 * math.pi, rel=1e-3)


def test_a_sun_is_found_where_it_is_with_its_irradiance():
    sun = (0.3, -0.8, 0.5)
    radius, radiance = 4.0, np.array([40.0, 30.0, 20.0])
    lights = dominant_lights(sky(128, 256, suns=[(sun, radius, radiance)]))
    assert len(lights) == 1
    direction, irradiance = lights[0]
    assert angle(direction, sun) < 1.5
    # a small disc facing the surface: its radiance times its solid angle, 2 pi (1 - cos r)
    expected = radiance * 2 * math.pi * (1 - math.cos(math.radians(radius)))
    np.testing.assert_allclose(irradiance, expected, rtol=0.15)
    assert irradiance[0] > irradiance[1] > irradiance[2]                # in the sun's own colour


def test_a_plain_world_has_no_lights_and_two_suns_come_brightest_first():
    assert dominant_lights(sky(ambient=0.7)) == []
    assert dominant_lights(np.zeros((16, 32, 4), np.float32)) == []
    bright, dim = (0.0, -1.0, 0.3), (-0.7, 0.5, 0.4)
    lights = dominant_lights(sky(suns=[(dim, 6.0, 10.0), (bright, 6.0, 30.0)]), count=3)
    assert len(lights) == 2
    assert angle(lights[0][0], bright) < 3 and angle(lights[1][0], dim) < 3
    assert lights[0][1].sum() == pytest.approx(3 * lights[1][1].sum(), rel=0.2)
    # a light under min_share of the first is left out
    assert len(dominant_lights(sky(suns=[(dim, 6.0, 2.0), (bright, 6.0, 30.0)]), count=3)) == 1


def test_the_same_image_gives_the_same_lights_and_a_large_image_is_filtered_first():
    img = sky(512, 1024, suns=[((0.2, 0.9, 0.4), 3.0, 50.0)])
    a, b = dominant_lights(img), dominant_lights(img.copy())
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a, b))
    assert angle(a[0][0], (0.2, 0.9, 0.4)) < 1.5


@pytest.mark.parametrize("bad, name", [
    (np.zeros((8, 8)), "radiance"), (np.zeros((1, 8, 3)), "radiance"), (np.zeros((8, 8, 2)), "radiance"),
    (np.full((8, 8, 3), np.nan), "radiance"), ("sky", "radiance"),
])
def test_bad_images_are_refused_by_name(bad, name):
    with pytest.raises(ValueError, match=name):
        dominant_lights(bad)


@pytest.mark.parametrize("kw, name", [({"count": 0}, "count"), ({"count": 9}, "count"), ({"cone_degrees": 0.5}, "cone_degrees"),
                                      ({"cone_degrees": 120}, "cone_degrees"), ({"min_share": -0.1}, "min_share")])
def test_bad_settings_are_refused_by_name(kw, name):
    with pytest.raises(ValueError, match=name):
        dominant_lights(sky(), **kw)
