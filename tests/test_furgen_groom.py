"""Reading a groom as coat settings (furgen.groom, bpy-free): a flat grid of skin with curves on it."""

import numpy as np
import pytest

from furgen import groom as G

SIZE = 2.0


def plane(n=41, uv_turn=False):
    """An n x n grid of quads over [0, SIZE]^2, normal +Z, UV = position / SIZE (or U and V swapped)."""
    xs = np.linspace(0.0, SIZE, n)
    X, Y = np.meshgrid(xs, xs, indexing="xy")
    pos = np.stack([X.ravel(), Y.ravel(), np.zeros(n * n)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    corner_vertex = np.stack([a, b, c, d], axis=1).ravel()
    corners = np.arange(len(corner_vertex)).reshape(-1, 4)
    tris = np.concatenate([corners[:, [0, 1, 2]], corners[:, [0, 2, 3]]])
    edges = np.unique(np.sort(np.concatenate([np.stack(p, 1) for p in ((a, b), (b, c), (c, d), (d, a))]), axis=1), axis=0)
    uv = pos[corner_vertex, :2] / SIZE
    coat_uv = uv[:, ::-1] if uv_turn else uv
    return G.SurfaceMesh(pos, np.tile([0.0, 0.0, 1.0], (n * n, 1)), tris, corner_vertex,
                         np.arange(0, len(corner_vertex), 4), np.full(len(corners), 4), edges, uv, coat_uv)


def groom(density, length, tilt=30.0, azimuth=0.0, keep=None, seed=0, points=9, curl=None):
    """Straight (or helical) curves with roots uniform at ``density`` per unit area, ``length(uv)`` long,
    leaning ``tilt`` degrees towards ``azimuth`` (radians from +X = +U)."""
    rng = np.random.default_rng(seed)
    uv = rng.random((rng.poisson(density * SIZE * SIZE), 2))
    if keep is not None:
        uv = uv[keep(uv)]
    n = len(uv)
    root = np.concatenate([uv * SIZE, np.zeros((n, 1))], axis=1)
    pick = lambda v: np.asarray(v, np.float64)[:n] if np.ndim(v) else np.full(n, float(v))   # noqa: E731
    th, az = np.radians(pick(tilt)), pick(azimuth)
    axis = np.stack([np.sin(th) * np.cos(az), np.sin(th) * np.sin(az), np.cos(th)], axis=1) * length(uv)[:, None]
    t = np.linspace(0.0, 1.0, points)[None, :, None]
    pts = root[:, None, :] + t * axis[:, None, :]
    if curl is not None:
        radius, turns = curl
        phase = rng.uniform(0, 2 * np.pi, n)[:, None]
        angle = phase + 2 * np.pi * turns * t[..., 0]
        pts[..., 0] += radius * (np.cos(angle) - np.cos(phase))
        pts[..., 1] += radius * (np.sin(angle) - np.sin(phase))
    return G.Groom(pts.reshape(-1, 3), np.arange(n) * points, np.full(n, points), uv)


def test_locate_finds_each_point_in_its_triangle():
    s = plane(9)
    rng = np.random.default_rng(1)
    uv = rng.random((500, 2))
    tri, bary, found = G.locate(s.groom_uv[s.triangles], uv)
    assert found.all()
    np.testing.assert_allclose(np.einsum("nk,nkd->nd", bary, s.groom_uv[s.triangles][tri]), uv, atol=1e-9)
    _, _, outside = G.locate(s.groom_uv[s.triangles], uv + 2.0)
    assert not outside.any()


def test_a_uniform_groom_reads_as_its_density_height_and_lean():
    s = plane()
    result = G.read_groom(s, groom(20000, lambda uv: np.full(len(uv), 0.1), tilt=30.0, azimuth=0.0))
    assert result.density == pytest.approx(20000, rel=0.05)
    np.testing.assert_allclose(result.max_height * result.length_map, 0.1, rtol=0.03)
    assert result.params["tilt"].a == pytest.approx(30.0, abs=0.5)
    direction = result.comb[:, :2] * 2 - 1
    assert np.degrees(np.abs(np.arctan2(direction[:, 1], direction[:, 0]))).max() < 2.0
    assert result.comb_angle == pytest.approx(0.0, abs=0.01)


def test_the_comb_is_painted_in_the_coats_uv_map():
    """The same groom on a coat whose UV map has U and V swapped: the comb points along +V there."""
    result = G.read_groom(plane(uv_turn=True), groom(20000, lambda uv: np.full(len(uv), 0.1), azimuth=0.0))
    direction = result.comb[:, :2] * 2 - 1
    assert np.abs(direction[:, 1]).min() > 0.9 and np.abs(direction[:, 0]).max() < 0.1


def test_per_strand_spread_and_curl_are_measured():
    rng = np.random.default_rng(5)
    n = 50000
    tilt, azimuth = rng.normal(22, 8, n), np.radians(rng.normal(-90, 25, n))
    lengths = rng.uniform(0.65, 1.0, n) * 0.08
    g = groom(40000 / SIZE ** 2, lambda uv: lengths[:len(uv)], tilt=tilt, azimuth=azimuth, points=17, curl=(0.004, 2.0), seed=5)
    result = G.read_groom(plane(), g)
    p = result.params
    assert p["tilt"].a == pytest.approx(22.0, abs=1.0) and p["tilt"].b == pytest.approx(8.0, abs=1.0)
    assert p["azimuth"].a == pytest.approx(-90.0, abs=2.0) and p["azimuth"].b == pytest.approx(25.0, abs=3.0)
    assert p["length"].kind == "uniform" and p["length"].a == pytest.approx(0.65, abs=0.05)
    assert p["curl_radius"].a == pytest.approx(0.004, rel=0.15) and p["curl_turns"].a == pytest.approx(2.0, rel=0.1)
    assert result.max_height == pytest.approx(0.08, rel=0.05)


def test_straight_hair_reads_as_no_curl_and_radii_as_thickness():
    g = groom(5000, lambda uv: np.full(len(uv), 0.05))
    radius = np.tile(np.linspace(0.001, 0.0002, 9), len(g.first))
    result = G.read_groom(plane(), G.Groom(g.points, g.first, g.counts, g.root_uv, radius=radius))
    assert result.params["curl_radius"].a == 0.0 and result.params["curl_turns"].a == 0.0
    assert result.params["thickness_base"].a == pytest.approx(0.002) and result.params["thickness_tip"].a == pytest.approx(0.0004)


def test_a_length_gradient_and_a_bare_half_reach_the_maps():
    s = plane()
    x = s.positions[:, 0] / SIZE
    graded = G.read_groom(s, groom(20000, lambda uv: 0.05 + 0.1 * uv[:, 0]))
    assert np.corrcoef(graded.length_map, x)[0, 1] >= 0.99
    half = G.read_groom(s, groom(20000, lambda uv: np.full(len(uv), 0.1), keep=lambda uv: uv[:, 0] < 0.5))
    assert half.density_mask[x > 0.6].max() <= 0.1 and half.density_mask[x < 0.4].mean() >= 0.9
    assert half.density == pytest.approx(20000, rel=0.05)


def test_the_same_groom_reads_the_same_and_bad_input_is_refused():
    s, g = plane(), groom(3000, lambda uv: np.full(len(uv), 0.1))
    a, b = G.read_groom(s, g), G.read_groom(s, g)
    assert a.density == b.density and np.array_equal(a.comb, b.comb) and np.array_equal(a.length_map, b.length_map)
    with pytest.raises(ValueError, match="no curves"):
        G.read_groom(s, G.Groom(np.zeros((0, 3)), np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2))))
    with pytest.raises(ValueError, match="UV map"):
        G.read_groom(s, G.Groom(g.points, g.first, g.counts, g.root_uv + 5.0))
    with pytest.raises(ValueError, match="at least 2 points"):
        G.read_groom(s, G.Groom(g.points, g.first, np.ones_like(g.counts), g.root_uv))


def test_where_uv_islands_overlap_the_root_picks_the_triangle_it_stands_on():
    """A mirrored half: two triangles share their UVs; each root lands on the one nearest it in 3-D."""
    tri_uv = np.array([[[0, 0], [1, 0], [0, 1]], [[0, 0], [1, 0], [0, 1]]], np.float64)
    tri_pos = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 5], [1, 0, 5], [0, 1, 5]]], np.float64)
    uv = np.array([[0.2, 0.2], [0.3, 0.1], [0.1, 0.6]])
    near = np.array([[0.2, 0.2, 5.0], [0.3, 0.1, 0.0], [0.1, 0.6, 4.9]])
    tri, bary, found = G.locate(tri_uv, uv, tri_pos, near)
    assert found.all() and tri.tolist() == [1, 0, 1]
    assert G.locate(tri_uv, uv)[0].tolist() == [0, 0, 0]   # without positions: the first of equals
