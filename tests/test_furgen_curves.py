"""Strand roots carried onto a surface through its tile coordinates (bpy-free)."""

import numpy as np
import pytest

from furgen import curves as C


def quad(s0, s1, t0, t1):
    """Two triangles covering the tile-space rectangle [s0, s1] x [t0, t1]."""
    a, b, c, d = (s0, t0), (s1, t0), (s1, t1), (s0, t1)
    return np.array([[a, b, c], [a, c, d]], np.float64)


def test_every_tile_a_triangle_covers_gets_the_tiles_strands_once():
    rng = np.random.default_rng(0)
    roots = rng.random((500, 2))
    strand, tri, bary, tile = C.place_roots(quad(-1.0, 2.0, 0.0, 1.0), roots)   # three whole tiles
    assert len(strand) == 3 * 500
    pairs = set(zip(strand.tolist(), tile[:, 0].tolist()))
    assert len(pairs) == 1500 and {t for _, t in pairs} == {-1, 0, 1}
    assert (bary >= 0).all() and np.allclose(bary.sum(axis=1), 1.0)
    assert C.estimate_roots(quad(-1.0, 2.0, 0.0, 1.0), 500) == 1500


def test_part_of_a_tile_gets_the_strands_inside_it():
    rng = np.random.default_rng(1)
    roots = rng.random((4000, 2))
    tri_uv = quad(0.25, 0.75, 3.1, 3.6)                 # half a tile wide, in tile (0, 3)
    strand, tri, bary, tile = C.place_roots(tri_uv, roots)
    inside = (roots[:, 0] >= 0.25) & (roots[:, 0] <= 0.75) & (roots[:, 1] >= 0.1) & (roots[:, 1] <= 0.6)
    assert sorted(strand.tolist()) == np.flatnonzero(inside).tolist()
    assert (tile == [0, 3]).all()
    at = np.einsum("mk,mkd->md", bary, tri_uv[tri])      # the barycentric point is the strand's root
    np.testing.assert_allclose(at, roots[strand] + tile, atol=1e-9)


def test_placement_is_deterministic_and_independent_of_triangle_order():
    rng = np.random.default_rng(2)
    roots = rng.random((300, 2))
    tri_uv = np.concatenate([quad(0, 1.5, 0, 1), quad(1.5, 2.5, 0, 1)])
    a = C.place_roots(tri_uv, roots)
    b = C.place_roots(tri_uv[::-1], roots)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[3], b[3])


def test_density_keeps_the_same_hairs_each_time_in_proportion():
    strand = np.arange(20000)
    tile = np.zeros((20000, 2), np.int64)
    keep = C.keep_by_density(strand, tile, np.full(20000, 0.3), seed=5)
    assert keep.mean() == pytest.approx(0.3, abs=0.015)
    np.testing.assert_array_equal(keep, C.keep_by_density(strand, tile, np.full(20000, 0.3), seed=5))
    assert not C.keep_by_density(strand, tile, np.zeros(20000)).any()
    assert C.keep_by_density(strand, tile, np.ones(20000)).all()


def test_curve_points_follow_the_tile_frame_and_the_lift():
    centre = np.array([[[0.1, 0.2, 0.0], [0.15, 0.2, 0.05], [0.2, 0.2, 0.1]]])
    jac = np.array([[[2.0, 0.0, 0.0], [0.0, 2.0, 0.0]]])   # a tile of side 2 on the surface per tile unit
    pts = C.curve_points(centre, np.array([[0.1, 0.2]]), jac, tile_size=2.0, max_height=0.1,
                         origin=np.array([[1.0, 1.0, 0.0]]), lift=np.array([[0.0, 0.0, 0.1]]))
    np.testing.assert_allclose(pts[0], [[1.0, 1.0, 0.0], [1.05, 1.0, 0.05], [1.1, 1.0, 0.1]])


def test_a_curve_follows_a_mild_uv_stretch_but_not_a_sliver_across_the_body():
    centre = np.array([[[0.0, 0.0, 0.0], [0.02, 0.01, 0.05], [0.04, 0.02, 0.1]]])
    root = np.array([[0.0, 0.0]])
    lift = np.array([[0.0, 0.0, 0.1]])

    def side(stretch):
        jac = np.array([[[stretch, 0.0, 0.0], [0.0, 1.0, 0.0]]])   # tile side 1: dP/ds stretched
        pts = C.curve_points(centre, root, jac, tile_size=1.0, max_height=0.1, origin=np.zeros((1, 3)), lift=lift)
        return pts[0, :, :2]

    np.testing.assert_allclose(side(1.5), [[0, 0], [0.03, 0.01], [0.06, 0.02]], atol=1e-12)   # followed
    held = side(100.0)                          # a sliver: 100x along s would reach 4 units sideways
    surface_reach = np.hypot(0.04, 0.02)
    assert np.linalg.norm(held, axis=1).max() == pytest.approx(C.MAX_STRETCH * surface_reach)
    np.testing.assert_allclose(held[1], held[2] / 2, atol=1e-12)   # scaled whole: the same straight strand
    pts = C.curve_points(centre, root, np.array([[[100.0, 0, 0], [0, 1.0, 0]]]), 1.0, 0.1, np.zeros((1, 3)), lift)
    np.testing.assert_allclose(pts[0, :, 2], [0.0, 0.05, 0.1])   # the rise is the lift's, untouched


def test_bad_tile_coordinates_are_refused():
    with pytest.raises(ValueError, match="tri_uv"):
        C.place_roots(np.zeros((2, 3)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="NaN"):
        C.place_roots(np.full((1, 3, 2), np.nan), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="max_height"):
        C.curve_points(np.zeros((1, 2, 3)), np.zeros((1, 2)), np.zeros((1, 2, 3)), 1.0, 0.0, np.zeros((1, 3)), np.zeros((1, 3)))
