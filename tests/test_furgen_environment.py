"""The world's dominant lights from an equirectangular image (furgen.environment), without Blender."""

import math

import numpy as np
import pytest

from furgen.export import srgb_decode
from furgen.environment import dominant_lights, irradiance, rotate_ambient, texel_directions, uniform_ambient, world_light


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


def test_a_large_image_is_read_a_band_at_a_time_and_gives_what_the_whole_image_gives(monkeypatch):
    # an 8K HDRI is 400 MB as float32 RGB: a float64 copy of it (or two) would be 0.8-1.6 GB more. The
    # image is box-filtered a band at a time, to the same numbers as filtering it whole (the band made
    # small here, so that this image holds many)
    import tracemalloc
    from furgen import environment as E
    monkeypatch.setattr(E, "BAND_TEXELS", 1 << 16)
    img = sky(1024, 4096, ambient=0.2, suns=[((0.2, 0.9, 0.4), 3.0, 50.0)])   # 48 MB
    img[3, 5, 1] = -2.0                                            # negatives count as 0, before filtering
    tracemalloc.start()
    try:
        lights, ambient = world_light(img)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 0.1 * img.nbytes, peak   # a band's float64 copies, and the filtered image
    factor = 4096 // E.MAX_WIDTH
    whole = np.maximum(img.astype(np.float64), 0.0).reshape(1024 // factor, factor, E.MAX_WIDTH, factor, 3).mean(axis=(1, 3))
    expect_lights, expect_ambient = world_light(whole)            # (already MAX_WIDTH across: read as it is)
    assert np.array_equal(ambient, expect_ambient)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(lights, expect_lights))
    assert len(lights) == len(expect_lights) == 1
    # a byte image's values are decoded before they are averaged, band by band too
    encoded = np.clip(img, 0.0, 1.0) ** (1 / 2.2)
    decoded = srgb_decode(encoded)
    got, want = world_light(encoded, srgb=True), world_light(decoded)
    assert np.array_equal(got[1], want[1]) and np.array_equal(got[0][0][1], want[0][0][1])
    # a NaN in the rows the filter drops is refused as anywhere else
    img[1020, 7, 0] = np.nan                                       # 1023 rows: blocks of 16 drop the last 15
    with pytest.raises(ValueError, match="radiance"):
        world_light(img[:1023])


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


def brute_irradiance(img, normals):
    """The irradiance of an equirectangular image on surfaces of unit ``normals``, summed texel by texel."""
    dirs, solid = texel_directions(*img.shape[:2])
    cosines = np.maximum(np.asarray(normals, float) @ dirs.reshape(-1, 3).T, 0.0)   # (normals, texels)
    return cosines @ (img[..., :3].reshape(-1, 3) * solid.reshape(-1, 1))


NORMALS = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, -1, 0], [0.6, 0.0, 0.8], [-0.48, 0.6, -0.64]])


def test_a_uniform_world_gives_pi_times_its_radiance_on_every_surface():
    lights, ambient = world_light(sky(ambient=0.4))
    assert lights == []
    np.testing.assert_allclose(irradiance(ambient, NORMALS), math.pi * 0.4, rtol=2e-3)
    np.testing.assert_allclose(uniform_ambient((0.4, 0.4, 0.4)), ambient, atol=2e-3)


def test_the_ambient_light_is_a_smooth_skys_irradiance_within_a_few_per_cent():
    # a sky brighter overhead and a dim ground, coloured: bands 0-2 keep the cosine lobe to a few per cent.
    # (Its brightest part above the median counts as a light: the two together are the sky's irradiance.)
    dirs, _ = texel_directions(64, 128)
    up = np.clip(dirs[..., 2:3], 0.0, 1.0)
    img = (0.2 + 1.5 * up ** 2 + 0.3 * np.clip(dirs[..., :1], 0, 1)) * np.array([0.6, 0.8, 1.0])
    lights, ambient = world_light(img.astype(np.float32))
    normals = NORMALS / np.linalg.norm(NORMALS, axis=1)[:, None]
    total = irradiance(ambient, normals) + sum(e[None] * np.maximum(normals @ d, 0.0)[:, None] for d, e in lights)
    truth = brute_irradiance(img, normals)
    np.testing.assert_allclose(total, truth, rtol=0.06, atol=0.03 * truth.max())


def test_the_ambient_light_is_what_the_dominant_lights_leave():
    # the sun's excess goes to its light, not to the ambient: facing the sun, light plus ambient is the
    # whole image's irradiance there, and the ambient alone is the sky's
    sun = np.array([0.3, -0.8, 0.5]) / np.linalg.norm([0.3, -0.8, 0.5])
    img = sky(128, 256, ambient=0.3, suns=[(sun, 4.0, 40.0)])
    lights, ambient = world_light(img)
    assert len(lights) == 1
    facing = sun[None]
    np.testing.assert_allclose(irradiance(ambient, facing)[0] + lights[0][1], brute_irradiance(img, facing)[0], rtol=0.05)
    np.testing.assert_allclose(irradiance(ambient, NORMALS), math.pi * 0.3, rtol=0.05)


def test_turned_ambient_light_is_the_same_light_seen_from_the_turn():
    dirs, _ = texel_directions(64, 128)
    img = (0.1 + np.clip(dirs @ np.array([0.3, 0.2, 0.9]), 0, 1) ** 2)[..., None] * np.array([1.0, 0.5, 0.25])
    _, ambient = world_light(img.astype(np.float32), count=1, min_share=1.0)
    c, s = math.cos(0.7), math.sin(0.7)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[1.0, 0, 0], [0, 0.6, -0.8], [0, 0.8, 0.6]])
    turned = rotate_ambient(ambient, turn)
    normals = NORMALS / np.linalg.norm(NORMALS, axis=1)[:, None]
    np.testing.assert_allclose(irradiance(turned, normals @ turn.T), irradiance(ambient, normals), rtol=1e-4, atol=1e-5)
    with pytest.raises(ValueError, match="rotation"):
        rotate_ambient(ambient, np.eye(2))
