"""Surface Map variants without Blender: how many strand sets a map needs and at which levels, how each
point blends them, and that a variant is its coat with the mapped values fixed (furgen.variants)."""

import json

import numpy as np
import pytest

import furgen
from furgen import Param
from furgen import variants as V

SMALL = furgen.PRESETS["bear"].replace(resolution=32, shells=4, density=20000.0, tile_size=0.25)


def test_a_constant_map_needs_one_level_at_its_exact_value():
    levels = V.axis_levels(np.full(50, 0.3))
    assert levels.tolist() == [0.3]


def test_a_painted_map_gets_exactly_its_values_and_a_smooth_map_its_range_in_three():
    painted = np.r_[np.zeros(10), np.full(7, 0.5), np.ones(3)]
    assert V.axis_levels(painted).tolist() == [0.0, 0.5, 1.0]
    smooth = np.linspace(0.2, 0.8, 200)
    np.testing.assert_allclose(V.axis_levels(smooth), [0.2, 0.5, 0.8])
    # two maps: a grid of two levels each (four variants), and a third map is refused by name
    grid = V.plan([painted, smooth], ["a", "b"])
    assert grid.shape == (2, 2) and grid.count == 4 and grid.levels[0].tolist() == [0.0, 1.0]
    with pytest.raises(ValueError, match="3 different surface maps"):
        V.plan([painted, smooth, smooth], ["a", "b", "c"])


@pytest.mark.parametrize("bad, message", [(np.array([0.2, 1.5]), "must lie in"), (np.array([np.nan]), "NaN"), (np.array([]), "no values")])
def test_map_values_outside_zero_to_one_are_refused_by_name(bad, message):
    with pytest.raises(ValueError, match=message):
        V.axis_levels(bad, what="vertex group 'Thick'")


def test_each_point_blends_the_two_levels_around_its_value_and_the_weights_sum_to_one():
    grid = V.plan([np.array([0.0, 0.5, 1.0])])
    index = grid.index([np.array([0.0, 0.25, 0.5, 1.0])])
    np.testing.assert_allclose(index[:, 0], [0.0, 0.5, 1.0, 2.0])
    w = V.blend_weights(index, grid.shape)
    np.testing.assert_allclose(w, [[1, 0, 0], [0.5, 0.5, 0], [0, 1, 0], [0, 0, 1]])
    two = V.plan([np.array([0.0, 1.0]), np.array([0.0, 1.0])])
    w = V.blend_weights(two.index([np.array([0.25]), np.array([0.5])]), two.shape)
    np.testing.assert_allclose(w, [[0.375, 0.375, 0.125, 0.125]])   # k = i * Kb + j
    assert two.level(2) == (1.0, 0.0)


def test_a_variant_is_its_coat_with_the_mapped_values_fixed_and_shares_every_other_draw():
    mapped = SMALL.replace(thickness_base=Param.surface(0.0006, 0.0024, "group:Thick"), thickness_tip=Param.surface(0.0002, 0.0008, "group:Thick"))
    grid = V.plan([np.array([0.0, 1.0])])
    axes = {"thickness_base": 0, "thickness_tip": 0}
    thin, thick = (V.variant_params(mapped, axes, grid, k) for k in range(2))
    assert (thin.thickness_base.a, thick.thickness_base.a, thick.thickness_tip.a) == (0.0006, 0.0024, 0.0008)
    a, b = furgen.place_strands(thin, rng=3), furgen.place_strands(thick, rng=3)
    np.testing.assert_array_equal(a.root, b.root)
    np.testing.assert_array_equal(a.azimuth, b.azimuth)
    np.testing.assert_array_equal(a.curl_phase, b.curl_phase)
    assert (b.thickness_base == 0.0024).all() and (a.thickness_base == 0.0006).all()
    # thicker strands, more coverage in every slice
    ta, tb = furgen.generate(thin, rng=3), furgen.generate(thick, rng=3)
    thin_depth, thick_depth = furgen.slice_depths(ta.shells[..., 3]), furgen.slice_depths(tb.shells[..., 3])
    reached = thin_depth > 0   # (the top slice is above every hair)
    assert reached.sum() >= 3 and (thick_depth[reached] > 2 * thin_depth[reached]).all()


def test_a_constant_map_bakes_the_very_bytes_of_the_same_coat_with_a_fixed_value():
    mapped = SMALL.replace(thickness_base=Param.surface(0.001, 0.002, "group:Even"))
    grid = V.plan([np.full(30, 0.5, np.float32)])
    assert grid.count == 1
    one = V.variant_params(mapped, {"thickness_base": 0}, grid, 0)
    fixed = SMALL.replace(thickness_base=0.0015)
    a, b = furgen.generate(one, rng=5), furgen.generate(fixed, rng=5)
    for field in ("shells", "fin", "color"):
        assert getattr(a, field).tobytes() == getattr(b, field).tobytes(), field


def test_variants_of_a_mapped_tilt_take_out_one_common_lean():
    mapped = SMALL.replace(tilt=Param.surface(10.0, 50.0, "image:Tilt"))
    grid = V.plan([np.array([0.0, 1.0])])
    sets = [V.variant_params(mapped, {"tilt": 0}, grid, k) for k in range(2)]
    shear = V.common_shear(sets, 2)
    own = [furgen.place_strands(v, rng=2).shear for v in sets]
    assert shear is not None and np.linalg.norm(own[0]) < np.linalg.norm(shear) < np.linalg.norm(own[1])
    tex = [furgen.generate(v, rng=2, shear=shear) for v in sets]
    np.testing.assert_array_equal(tex[0].lean, tex[1].lean)
    # unmapped tilt: the variants lean alike and keep their own lean
    same = [V.variant_params(SMALL.replace(curl_turns=Param.surface(0.0, 2.0, "group:Curl")), {"curl_turns": 0}, grid, k) for k in range(2)]
    assert V.common_shear(same, 2) is None


def test_a_surface_map_is_saved_by_the_maps_name_and_cannot_be_drawn_as_one_strand_set():
    p = SMALL.replace(curl_radius=Param.surface(0.0, 0.004, "group:Curly"))
    data = json.loads(json.dumps(p.to_json()))
    assert data["curl_radius"] == {"kind": "surface", "a": 0.0, "b": 0.004, "source": "group:Curly"}
    assert furgen.FurParams.from_json(data).curl_radius == p.curl_radius
    with pytest.raises(ValueError, match="curl_radius is read from the surface map 'group:Curly'"):
        furgen.generate(p, rng=0)
    with pytest.raises(ValueError, match="curl_radius"):
        Param.surface(-1.0, 0.004).validate("curl_radius", furgen.SPECS["curl_radius"])
