"""FurGen's export textures (bpy-free): the same coverage and colour the live materials compute."""

import math

import numpy as np
import pytest

import furgen
from furgen import export as X


def test_srgb_encoding_matches_the_standard():
    # IEC 61966-2-1: linear 0.0031308 -> 0.04045 (the joint), 0.18 -> 0.4614, 1 -> 1; clamped outside
    got = X.srgb_encode(np.array([-1.0, 0.0, 0.0031308, 0.18, 1.0, 2.0]))
    assert got == pytest.approx([0.0, 0.0, 0.04045, 0.46135, 1.0, 1.0], abs=2e-5)
    # and back (the environment and surface images' reading)
    assert X.srgb_decode(np.array([0.0, 0.04045, 0.46135, 1.0])) == pytest.approx([0.0, 0.0031308, 0.18, 1.0], abs=2e-5)


def test_shell_textures_keep_the_coats_coverage_per_texel_at_any_count():
    # The drawn shells' alphas composite to the full coat's coverage texel by texel, with the weights
    # and fills Pelt's geometry gives them. Exact with one shell a slice and with one shell for all;
    # in between a shell stands for the other slices by their mean share of the union, so a texel
    # may differ: measured on this coat at most 0.058 (8 and 5 shells), 99 % of texels within 0.037,
    # the mean within 0.16 %. The bounds below are those with about 10 % to spare.
    tex = furgen.generate(furgen.PRESETS["shaggy"].replace(resolution=32, shells=16), rng=3)
    a = tex.shells[..., 3].astype(np.float64)
    union, bright = tex.color[..., 3], tex.color[..., 0]
    full = 1.0 - np.prod(1.0 - a, axis=0)
    look = dict(root=(0.1, 0.05, 0.02), tip=(0.5, 0.4, 0.3), self_shadow=0.4)
    for count in (16, 8, 5, 2, 1):
        order = furgen.draw_order(16)[:count]
        weights = furgen.shell_weights(count, count, 16)
        fills = furgen.shell_fills(count, count, 16, furgen.slice_depths(a))
        alphas = [X.shell_texture(a[k], union, bright, weight=w, fill=f, height=(k + 1) / 16, slices=16, **look)[..., 3]
                  for k, w, f in sorted(zip(order, weights, fills))]
        together = 1.0 - np.prod([1.0 - x for x in alphas], axis=0)
        err = np.abs(together - full)
        if count == 16:
            np.testing.assert_allclose(alphas, a, atol=1e-6)
        if count in (16, 1):
            assert err.max() < 1e-6, count
        else:
            assert err.max() < 0.065 and np.quantile(err, 0.99) < 0.041, (count, err.max(), np.quantile(err, 0.99))
            assert abs((together - full).mean()) < 0.002 * full.mean() + 1e-9, count


def test_shell_texture_colour_is_the_materials():
    a = np.full((4, 4), 0.5)
    rgba = X.shell_texture(a, a, np.full((4, 4), 0.8), weight=3.0, fill=0.0, height=0.5, slices=8,
                           root=(0.0, 0.0, 0.0), tip=(1.0, 0.5, 0.25), self_shadow=0.2, sheen=0.1)
    middle = 0.5 - 2.0 / 16.0                        # the middle of the three slices it stands for
    shade = 0.2 + 0.8 * middle
    expected = np.array([1.0, 0.5, 0.25]) * middle * shade * 0.8 + 0.1 * shade
    np.testing.assert_allclose(rgba[0, 0, :3], X.srgb_encode(expected), atol=1e-6)
    assert rgba[0, 0, 3] == pytest.approx(0.5)
    faded = X.shell_texture(a, a, a, weight=0.0, fill=0.0, height=0.5, slices=8, root=(0, 0, 0), tip=(1, 1, 1), self_shadow=0.2)
    assert (faded[..., 3] == 0.0).all()              # a shell faded out is exactly clear


def test_sheen_average_weighs_lights_and_views_above_the_skin():
    lut = furgen.anisotropic_lut(64, 60.0)
    constant = np.zeros((16, 16, 4))
    constant[..., 1] = 0.3
    assert X.sheen_average(constant, 0.7) == pytest.approx(0.3)          # a flat lobe averages to itself
    # against a brute-force integral over random lights and views (N.L and N.V weighted)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(2, 200_000, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    d[..., 2] = np.abs(d[..., 2])
    for tilt in (0.3, 1.2):
        t = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
        idx = np.clip(np.floor((d @ t + 1.0) * 32).astype(int), 0, 63)
        lobe = lut[..., 1] + 0.5 * lut[..., 2]
        w = d[0, :, 2] * d[1, :, 2]
        brute = (lobe[idx[1], idx[0]] * w).sum() / w.sum()
        assert X.sheen_average(lut, tilt) == pytest.approx(brute, rel=0.05)
    # standing hairs see little highlight, lying hairs much more
    assert X.sheen_average(lut, 0.1) < 0.1 * X.sheen_average(lut, 1.4)


@pytest.mark.parametrize("call, name", [
    (lambda: X.shell_texture(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)), weight=-1, fill=0, height=0.5,
                             slices=4, root=(0, 0, 0), tip=(1, 1, 1), self_shadow=0.5), "weight"),
    (lambda: X.shell_texture(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)), weight=1, fill=0, height=1.5,
                             slices=4, root=(0, 0, 0), tip=(1, 1, 1), self_shadow=0.5), "height"),
    (lambda: X.fin_texture(np.zeros((4, 4, 4)), 0.5, root=(0, 0, 0), tip=(1, 1, 1), self_shadow=2.0), "self_shadow"),
    (lambda: X.sheen_average(np.zeros((8, 8, 4)), tilt=3.0), "tilt"),
])
def test_bad_export_input_names_the_parameter(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_fin_texture_colours_rows_root_to_tip():
    fin = np.zeros((8, 4, 4))
    fin[..., 3] = 0.7
    rgba = X.fin_texture(fin, 1.0, root=(0.0, 0.0, 0.0), tip=(1.0, 1.0, 1.0), self_shadow=1.0)
    rows = rgba[:, 0, 0]
    assert (np.diff(rows) > 0).all()                 # row 0 is the skin: darkest
    assert rgba[..., 3] == pytest.approx(0.7)
