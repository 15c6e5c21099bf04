"""FurGen: strand model, rasterisation, extremes and bad input. Pure numpy: no bpy needed."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import furgen
from furgen import FurParams, Param

ROOT = Path(__file__).resolve().parents[1]


def small(**kw):
    base = dict(shells=4, resolution=64, max_height=0.05, tile_size=1.0, density=200.0,
                thickness_base=0.02, thickness_tip=0.01, memory_limit=furgen.GIB)
    base.update(kw)
    return FurParams(**base)


def test_furgen_never_imports_bpy():
    for path in (ROOT / "furgen").rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n.split(".")[0] in ("bpy", "mathutils", "bmesh") for n in names), path
    code = ("import sys; sys.modules['bpy'] = None; import furgen; "
            "furgen.generate(furgen.PRESETS['velvet'].replace(resolution=16, shells=2), rng=0); "
            "assert 'bpy' not in [m for m in sys.modules if sys.modules[m] is not None]")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


# --- strand model ---------------------------------------------------------------------------------

def test_strands_have_requested_count_and_lie_in_tile():
    p = small(density=500.0, tile_size=2.0)
    s = furgen.place_strands(p, rng=3)
    assert len(s) == p.strand_count == 2000
    assert (s.root >= 0).all() and (s.root < 2.0).all()


def _nearest_neighbour(points):
    d = np.abs(points[:, None, :] - points[None, :, :])
    d = np.minimum(d, 1.0 - d)
    d = np.sqrt((d ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def test_blue_noise_has_no_clumps_and_no_grid():
    n = 1500
    pts = furgen.blue_noise(n, np.random.SeedSequence(7))
    nn = _nearest_neighbour(pts)
    spacing = 1.0 / np.sqrt(n)
    assert nn.min() > 0.6 * spacing          # uniform random points would have pairs at ~0
    rand = _nearest_neighbour(np.random.default_rng(7).random((n, 2)))
    assert rand.min() < 0.05 * spacing
    assert nn.std() / nn.mean() > 0.05       # a lattice would have every neighbour at the same distance
    # no preferred frequency: the periodogram's largest non-DC peak is modest
    k = np.arange(-20, 21)
    kx, ky = np.meshgrid(k, k)
    phase = np.exp(-2j * np.pi * (np.outer(pts[:, 0], kx.ravel()) + np.outer(pts[:, 1], ky.ravel())))
    power = np.abs(phase.sum(0)) ** 2 / n
    power[len(power) // 2] = 0
    assert power.max() < 12.0                # a jittered grid peaks at hundreds


def test_centerline_starts_at_root_and_rises_to_reach():
    p = small(tilt=Param.uniform(0, 60), curl_radius=0.01, curl_turns=2.0, length=Param.uniform(0.3, 1))
    s = furgen.place_strands(p, rng=1)
    line = s.center(np.linspace(0, 1, 9))
    np.testing.assert_allclose(line[:, 0, :2], s.root, atol=1e-12)
    np.testing.assert_allclose(line[:, 0, 2], 0.0, atol=1e-15)
    np.testing.assert_allclose(line[:, -1, 2], s.reach, rtol=1e-12)
    assert (np.diff(line[..., 2], axis=1) >= 0).all()


def test_seeds_reproduce_and_differ():
    p = small(tilt=Param.normal(20, 5), shade=Param.uniform(0, 1))
    a = furgen.generate(p, rng=11)
    b = furgen.generate(p, rng=11)
    c = furgen.generate(p, rng=12)
    for x, y in ((a.shells, b.shells), (a.fin, b.fin), (a.color, b.color), (a.strands.root, b.strands.root)):
        assert x.tobytes() == y.tobytes()
    assert not np.array_equal(a.strands.root, c.strands.root)
    assert not np.array_equal(a.strands.tilt, c.strands.tilt)


# --- parameters -----------------------------------------------------------------------------------

@pytest.mark.parametrize("kind,args", [("uniform", (5, 30)), ("normal", (20, 40)), ("lognormal", (10, 1.5))])
def test_random_parameters_are_clipped_to_range(kind, args):
    s = furgen.place_strands(small(density=400, tilt=getattr(Param, kind)(*args)), rng=2)
    tilt = np.degrees(s.tilt)
    assert tilt.min() >= 0 and tilt.max() <= 90 + 1e-9
    assert tilt.std() > 1


def test_texture_parameter_sampled_at_roots_with_wrapping():
    m = np.zeros((8, 8))
    m[:, 4:] = 1.0   # right half of the tile: long hair
    s = furgen.place_strands(small(density=400, length=Param.texture(m, 0.2, 1.0)), rng=5)
    u = s.root[:, 0]
    # texel centres at (i + 0.5) / 8: the 0 -> 1 ramps sit around u = 7/16 and wrap around u = 15/16 -> 1/16
    inner_left = (u > 1 / 16) & (u < 7 / 16)
    inner_right = (u > 9 / 16) & (u < 15 / 16)
    np.testing.assert_allclose(s.length[inner_left], 0.2 * 0.05)
    np.testing.assert_allclose(s.length[inner_right], 1.0 * 0.05)
    near_edge = u < 1 / 32   # halfway between texel 7 (=1) and texel 0 (=0) across the wrap
    assert ((s.length[near_edge] > 0.011) & (s.length[near_edge] < 0.049)).all()


@pytest.mark.parametrize("bad,msg", [
    (np.full((4, 4), np.nan), "NaN"), (np.full((4, 4), np.inf), "NaN or infinite"), (np.zeros(16), "2-D"),
    (np.zeros((4, 4, 3)), "2-D"), (np.full((4, 4), 2.0), r"\[0, 1\]"),
])
def test_bad_texture_map_names_parameter(bad, msg):
    with pytest.raises(ValueError, match="thickness_base") as e:
        small(thickness_base=Param.texture(bad, 0, 0.01))
    assert e.match(msg)


@pytest.mark.parametrize("name,value", [
    ("shells", 0), ("shells", 257), ("resolution", 8), ("resolution", 8192), ("resolution", 100),
    ("max_height", -1), ("density", -5), ("tilt", 91), ("tilt", -1), ("length", 1.5),
    ("thickness_base", -0.1), ("curl_turns", float("nan")), ("root_color", (1, 2, 0)), ("shininess", 0.5),
])
def test_out_of_range_names_value_and_range(name, value):
    with pytest.raises(ValueError) as e:
        small(**{name: value})
    text = str(e.value)
    assert name in text and ("allowed" in text or "power of two" in text or "[0, 1]" in text)


def test_memory_limit_refused_before_allocation():
    p = FurParams(shells=256, resolution=4096, memory_limit=furgen.GIB)
    assert furgen.estimate_bytes(p) > furgen.GIB
    with pytest.raises(ValueError, match="memory_limit") as e:
        furgen.generate(p, rng=0)
    assert "MiB" in str(e.value)


def test_params_roundtrip_json():
    p = furgen.PRESETS["sheep"].replace(length=Param.texture(np.eye(4), 0.1, 0.9))
    q = FurParams.from_json(json.loads(json.dumps(p.to_json())))
    assert q == p


# --- rasterisation --------------------------------------------------------------------------------

def one_hair(res, diameter_texels, seed=3, **kw):
    """A tile holding one straight hair, its coverage rolled so that the hair sits mid-tile (no wrap),
    and its position in texel coordinates (texel i spans [i, i + 1))."""
    d = diameter_texels / res
    p = FurParams(shells=1, resolution=res, max_height=0.01, tile_size=1.0, density=1.0,
                  thickness_base=d, thickness_tip=d, memory_limit=4 * furgen.GIB, **kw)
    tex = furgen.generate(p, rng=seed)
    root = tex.strands.root[0] * res
    shift = (res // 2 - np.floor(root)).astype(int)
    shells = np.roll(tex.shells[0, ..., 3].astype(np.float64), (shift[1], shift[0]), axis=(0, 1))
    fin = np.roll(tex.fin[..., 3].astype(np.float64), shift[0], axis=1)
    return shells, fin, root + shift


def exact_disc(res, cx, cy, r, ss=8):
    """Fraction of each texel inside the disc, supersampled ss x ss on the boundary band."""
    ys, xs = np.mgrid[0:res, 0:res] + 0.5
    d = np.hypot(xs - cx, ys - cy)
    cov = (d < r).astype(np.float64)
    iy, ix = np.nonzero(np.abs(d - r) < 1.5)
    o = (np.arange(ss) + 0.5) / ss - 0.5
    sub = np.hypot(ix[:, None, None] + 0.5 + o[None, None, :] - cx, iy[:, None, None] + 0.5 + o[None, :, None] - cy)
    cov[iy, ix] = (sub < r).mean(axis=(1, 2))
    return cov


@pytest.mark.parametrize("diameter", [0.1, 0.3, 0.9, 3.0, 12.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_hair_lands_where_it_is(diameter, seed):
    # the coverage's centroid is the hair's position: exactly for sub-texel hairs (bilinear splat),
    # to a twentieth of a texel for wider ones; a half-texel convention slip would be 0.5 off
    a, _fin, where = one_hair(64, diameter, seed)
    ys, xs = np.mgrid[0:64, 0:64] + 0.5
    centroid = np.array([(a * xs).sum(), (a * ys).sum()]) / a.sum()
    np.testing.assert_allclose(centroid, where, atol=1e-6 if diameter < 1.1 else 0.06)
    # and its area: exactly, but for wide hairs whose renormalised interior is clipped at full coverage
    np.testing.assert_allclose(a.sum(), np.pi * (diameter / 2) ** 2, rtol=1e-5 if diameter < 1.1 else 5e-3)
    assert (a > 0).sum() <= (4 if diameter < 1.1 else (diameter + 3) ** 2)        # nowhere else


@pytest.mark.parametrize("res,diameter", [(64, 12.0), (256, 40.0), (2048, 1300.0)])
def test_wide_hair_has_the_disc_profile(res, diameter):
    # 1300 texels: footprints above 1 M elements take the row-block path (no renormalisation)
    a, _fin, (cx, cy) = one_hair(res, diameter)
    exact = exact_disc(res, cx, cy, diameter / 2)
    err = np.abs(a - exact)
    assert err.max() < 0.15
    assert err.sum() / (np.pi * diameter) < 0.05           # per texel of perimeter
    np.testing.assert_allclose(a.sum(), exact.sum(), rtol=2e-3)
    ys, xs = np.mgrid[0:res, 0:res] + 0.5
    d = np.hypot(xs - cx, ys - cy)
    assert (a[d < diameter / 2 - 1.5] > 0.99).all() and (a[d > diameter / 2 + 1.5] == 0.0).all()


@pytest.mark.parametrize("res,diameter", [(64, 6.0), (2048, 700.0)])
def test_fin_strip_draws_a_hair_its_width(res, diameter):
    # in the fin strip (seen from the side) a straight hair is a band of its width in every row it
    # reaches; 700 texels takes the wide 1-D path (no renormalisation)
    _a, fin, (cx, _cy) = one_hair(res, diameter)
    x = np.arange(res) + 0.5
    exact = np.clip(np.minimum(x + 0.5, cx + diameter / 2) - np.maximum(x - 0.5, cx - diameter / 2), 0.0, 1.0)
    for row in fin:
        assert np.abs(row - exact).max() < 0.02
        np.testing.assert_allclose(row.sum(), diameter, rtol=2e-3)


def test_hair_thinner_than_a_texel_keeps_fractional_coverage():
    a, _fin, _ = one_hair(64, 0.1)
    area = np.pi * 0.05 ** 2
    np.testing.assert_allclose(a.sum(dtype=np.float64), area, rtol=1e-5)
    assert 0 < a.max() <= area and 1 <= (a > 0).sum() <= 4


def test_outputs_tile_seamlessly():
    # Hairs that cross the tile's edge continue on the other side: the step across the seam is no
    # larger than between any two neighbouring columns or rows inside the tile.
    p = small(resolution=64, density=600, thickness_base=0.03, thickness_tip=0.03, tilt=Param.uniform(0, 60),
              azimuth=Param.uniform(-180, 180))
    tex = furgen.generate(p, rng=8)
    a = tex.shells[0, ..., 3]
    for img in (a, a.T):
        inner = np.abs(np.diff(img, axis=1)).mean()
        seam = np.abs(img[:, 0] - img[:, -1]).mean()
        assert seam < 1.5 * inner
    fin = tex.fin[..., 3]
    assert np.abs(fin[:, 0] - fin[:, -1]).mean() < 1.5 * np.abs(np.diff(fin, axis=1)).mean()
    # hairs do reach across the edge: coverage sits in the first and last columns
    assert a[:, 0].sum() > 0 and a[:, -1].sum() > 0


def test_short_strand_absent_from_higher_slices():
    p = small(shells=8, length=0.5, tilt=0.0)
    a = furgen.generate(p, rng=0).shells[..., 3]
    assert (a[:4].max(axis=(1, 2)) > 0).all()
    assert (a[4:] == 0).all()


def test_fin_shows_strands_up_to_their_length():
    p = small(shells=4, density=400, tilt=Param.normal(20, 10), azimuth=Param.uniform(-180, 180))
    fin = furgen.generate(p, rng=0).fin
    assert fin.shape == (furgen.fin_height_texels(p), 64, 4)
    rows = fin[..., 3].mean(axis=1)
    assert rows[0] > 1.5 * rows[-1] > 0                      # thinner and fewer towards the tips
    # the slab is one optical depth deep: seen edge-on, about 1 - 1/e of the roots' row is covered
    assert 0.35 < rows[0] < 0.85
    half = furgen.generate(p.replace(length=0.5, tilt=0.0), rng=0).fin[..., 3]
    top = (np.arange(len(half)) + 0.5) / len(half) > 0.5
    assert (half[top] == 0).all() and (half[~top].mean(axis=1) > 0.1).all()


# --- extremes: every output finite and in [0, 1] --------------------------------------------------

EXTREMES = {
    "1 shell": dict(shells=1), "256 shells": dict(shells=256, resolution=16),
    "res 16": dict(resolution=16), "res 4096": dict(resolution=4096, shells=1, density=50),
    "density 0": dict(density=0.0), "more hairs than texels": dict(resolution=16, density=5000.0),
    "thickness 0": dict(thickness_base=0.0, thickness_tip=0.0), "tip thicker": dict(thickness_base=0.001, thickness_tip=0.05),
    "length 0": dict(length=0.0), "length 1": dict(length=1.0),
    "curl 0": dict(curl_radius=0.0, curl_turns=5), "curl beyond tile": dict(curl_radius=3.0, curl_turns=2),
    "tilt 0": dict(tilt=0.0), "tilt 90": dict(tilt=90.0), "height 0": dict(max_height=0.0),
}


@pytest.mark.parametrize("case", EXTREMES)
def test_extremes_finite_and_in_unit_range(case):
    tex = furgen.generate(small(**EXTREMES[case]), rng=1)
    for arr in (tex.shells, tex.fin, tex.color, tex.lut):
        assert arr.dtype == np.float32
        assert np.isfinite(arr).all()
        assert arr.min() >= 0 and arr.max() <= 1


def test_density_zero_is_transparent_and_saturation_is_full():
    assert (furgen.generate(small(density=0.0), rng=0).shells[..., 3] == 0).all()
    dense = furgen.generate(small(resolution=16, density=5000.0, thickness_base=0.1, thickness_tip=0.1), rng=0)
    assert dense.shells[0, ..., 3].min() == 1.0


# --- mip maps -------------------------------------------------------------------------------------

def test_mip_chain_preserves_coverage_and_colour():
    tex = furgen.generate(small(resolution=64, density=300), rng=2)
    chain = furgen.mip_chain(tex.shells)
    assert [lvl.shape[1] for lvl in chain] == [64, 32, 16, 8, 4, 2, 1]
    base = tex.shells[..., 3].astype(np.float64).mean(axis=(1, 2))
    for lvl in chain:
        np.testing.assert_allclose(lvl[..., 3].astype(np.float64).mean(axis=(1, 2)), base, rtol=1e-5, atol=1e-7)
        assert np.isfinite(lvl).all() and lvl.min() >= 0 and lvl.max() <= 1
    # opaque red next to transparent black: filtered colour stays red (no dark fringe)
    img = np.zeros((4, 4, 4), np.float32)
    img[:, :2] = (1, 0, 0, 1)
    low = furgen.mip_chain(img)[-1]
    np.testing.assert_allclose(low[0, 0], (1, 0, 0, 0.5), atol=1e-6)
    # slices are filtered independently
    assert not np.allclose(chain[-1][0], chain[-1][-1])


def test_mip_chain_wraps_and_handles_strips():
    img = np.zeros((8, 8, 4), np.float32)
    img[:, 0] = (0, 1, 0, 1)          # a column at the left edge bleeds to the right edge when wrapping
    lvl = furgen.mip_chain(img)[1]
    assert lvl[0, -1, 3] > 0 and lvl[0, 1, 3] == 0
    fin = np.ones((4, 16, 4), np.float32)
    assert [l.shape[:2] for l in furgen.mip_chain(fin)] == [(4, 16), (2, 8), (1, 4), (1, 2), (1, 1)]
    with pytest.raises(ValueError, match="power of two"):
        furgen.mip_chain(np.ones((6, 6, 4)))


# --- anisotropic lookup ---------------------------------------------------------------------------

@pytest.mark.parametrize("shininess", [1.0, 7.5, 100.0, 10000.0])
@pytest.mark.parametrize("size", [8, 1024])
def test_lut_matches_closed_form(size, shininess):
    lut = furgen.anisotropic_lut(size=size, shininess=shininess)
    assert lut.shape == (size, size, 4) and lut.dtype == np.float32
    assert np.isfinite(lut).all() and lut.min() >= 0 and lut.max() <= 1
    c = 2 * (np.arange(size) + 0.5) / size - 1
    u, v = np.meshgrid(c, c)  # u varies along columns, v along rows
    diffuse = np.sqrt(1 - u ** 2)
    spec = np.maximum(0, np.sqrt(1 - u ** 2) * np.sqrt(1 - v ** 2) - u * v) ** shininess
    np.testing.assert_allclose(lut[..., 0], diffuse, atol=1e-5)
    np.testing.assert_allclose(lut[..., 1], spec, atol=1e-5)
    assert (lut[..., 3] == 1).all()


@pytest.mark.parametrize("shininess", [1.0, 10000.0])
def test_kajiya_kay_exact_at_the_edges(shininess):
    u, v = np.meshgrid([-1.0, 0.0, 1.0, 1 + 1e-12], [-1.0, 0.0, 1.0, -1 - 1e-12])
    diffuse, spec = furgen.kajiya_kay(u, v, shininess)
    assert np.isfinite(diffuse).all() and np.isfinite(spec).all()
    np.testing.assert_array_equal(diffuse[:, [0, 2, 3]], 0.0)       # T parallel to L
    np.testing.assert_array_equal(diffuse[:, 1], 1.0)
    assert spec[0, 2] == 1.0 and spec[0, 0] == 0.0 and spec[2, 2] == 0.0   # mirror, and lobe closed
    assert spec[1, 2] == 0.0 and spec[1, 1] == 1.0                           # base 0 gives 0, not 0^0 = 1
    assert spec[3, 3] == 1.0                                                 # rounding past 1 is clamped


def test_lut_samples_the_closed_form_at_texel_centres():
    # texel centres sit at +-(1 - 1/size): the corner texels hold the closed form there, never NaN
    from furgen.lut import anisotropic_lut
    lut = anisotropic_lut(size=8, shininess=10000)
    c = 7 / 8
    assert np.isfinite(lut).all()
    _, spec = furgen.kajiya_kay(np.array([-c, c]), np.array([-c, -c]), 10000)
    assert lut[0, 0, 1] == pytest.approx(spec[0], abs=1e-6) and lut[0, 0, 1] < 1e-6   # T.L T.V > 0: lobe closed
    assert lut[0, 7, 1] == pytest.approx(spec[1], abs=1e-5) and lut[0, 7, 1] > 0.999   # mirror direction
    with pytest.raises(ValueError, match="size"):
        anisotropic_lut(size=4)
    with pytest.raises(ValueError, match="shininess"):
        anisotropic_lut(shininess=0)


@pytest.mark.parametrize("shininess", [4.0, 60.0])
def test_lut_secondary_highlight_is_shifted_towards_the_root(shininess):
    # B: the lobe with both angles shifted by SECONDARY_SHIFT, i.e. cos(theta_L + theta_V - 2 shift),
    # and a broader exponent; its peak sits at theta_L + theta_V = pi + 2 shift, past the primary's
    from furgen.lut import SECONDARY_SHIFT, anisotropic_lut
    size = 256
    lut = anisotropic_lut(size=size, shininess=shininess)
    c = 2 * (np.arange(size) + 0.5) / size - 1
    tl, tv = np.meshgrid(np.arccos(c), np.arccos(c))
    expected = np.clip(-np.cos(tl + tv - 2 * SECONDARY_SHIFT), 0, 1) ** (shininess / 4)
    np.testing.assert_allclose(lut[..., 2], expected, atol=1e-5)
    row = size // 2                                          # v = T.V ~ 0: theta_V = pi / 2
    primary = np.arccos(c[np.argmax(lut[row, :, 1])])
    secondary = np.arccos(c[np.argmax(lut[row, :, 2])])
    assert primary == pytest.approx(np.pi / 2, abs=0.02)
    assert secondary - primary == pytest.approx(2 * SECONDARY_SHIFT, abs=0.02)   # the sign: later, not earlier


# --- presets and command line ---------------------------------------------------------------------

def test_presets_all_generate():
    assert set(furgen.PRESETS) == {"bear", "velvet", "shaggy", "sheep"}
    for name, p in furgen.PRESETS.items():
        tex = furgen.generate(p.replace(resolution=32, shells=4, density=p.density / 64), rng=0)
        assert tex.shells[0, ..., 3].mean() > 0, name


# sha256 of the bear's and the shaggy preset's shells, fin, colour map and lookup texture at seed 0, as
# generated on 2026-12-17 (numpy 1.26): a faster FurGen must give the very same bytes.
PINNED = {"bear": "fe53a4bd38ee1a48", "shaggy": "28150cc987d6d9d8"}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_the_presets_textures_stay_byte_identical(name):
    import hashlib
    tex = furgen.generate(furgen.PRESETS[name], rng=0)
    digest = hashlib.sha256()
    for a in (tex.shells, tex.fin, tex.color, tex.lut):
        digest.update(np.ascontiguousarray(a).tobytes())
    assert digest.hexdigest()[:16] == PINNED[name]


def test_the_textures_do_not_depend_on_how_many_threads_draw_them(monkeypatch):
    from furgen import raster
    p = furgen.PRESETS["shaggy"].replace(resolution=128, shells=12)
    outputs = []
    for workers in (1, 3):
        monkeypatch.setattr(raster, "WORKERS", workers)
        tex = furgen.generate(p, rng=4)
        outputs.append([np.ascontiguousarray(a).tobytes() for a in (tex.shells, tex.fin, tex.color)])
    assert outputs[0] == outputs[1]


def test_cli_reproduces_byte_identical_images(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    base = [sys.executable, "-m", "furgen", "--preset", "velvet", "--resolution", "32", "--shells", "3", "--seed", "9"]
    subprocess.run(base + ["--out", str(a)], cwd=ROOT, check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "furgen", "--params", str(a / "params.json"), "--out", str(b)],
                   cwd=ROOT, check=True, capture_output=True)
    files = sorted(f.name for f in a.iterdir())
    assert "shell_000.png" in files and "fin.png" in files and "shell_000_mip5.png" in files and "lut.png" in files
    assert files == sorted(f.name for f in b.iterdir())
    for name in files:
        if name.endswith(".png"):
            assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_cli_starts_from_a_preset_file_and_refuses_a_file_it_cannot_read(tmp_path):
    preset = tmp_path / "mine.json"
    preset.write_text(furgen.preset_text("Mine", furgen.PRESETS["velvet"].replace(resolution=32, shells=2)), encoding="utf-8")
    r = subprocess.run([sys.executable, "-m", "furgen", "--params", str(preset), "--out", str(tmp_path / "a"), "--no-mips"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0 and (tmp_path / "a" / "shell_001.png").exists(), r.stderr
    for text, message in (("{not json", "Expecting property name"), ('{"A": {"params": {"shells": 0}}}', "shells=0")):
        preset.write_text(text, encoding="utf-8")
        r = subprocess.run([sys.executable, "-m", "furgen", "--params", str(preset), "--out", str(tmp_path / "b")],
                           cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert not (tmp_path / "b").exists()


def test_cli_help_documents_every_parameter_and_rejects_bad_values(tmp_path):
    import os
    env = dict(os.environ, COLUMNS="1000")   # one line a parameter: argparse wraps at the terminal width
    out = subprocess.run([sys.executable, "-m", "furgen", "--help"], cwd=ROOT, check=True, env=env,
                         capture_output=True, text=True).stdout
    # each option's entry: its line and the indented lines under it, up to the next option
    entries = {}
    for block in out.split("\n  --")[1:]:
        flag = "--" + block.split()[0]
        entries[flag] = " ".join(block.split())
    for name, spec in furgen.SPECS.items():
        entry = entries.get("--" + name.replace("_", "-"))
        assert entry is not None, name
        assert spec.help in entry and f"[{spec.low:g} to {spec.high:g} {spec.unit}]" in entry, entry
    bad = subprocess.run([sys.executable, "-m", "furgen", "--tilt", "120", "--out", str(tmp_path)],
                         cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "tilt=120" in bad.stderr and "allowed 0 to 90" in bad.stderr


# --- which shells a coat draws --------------------------------------------------------------------

@pytest.mark.parametrize("slices", [1, 2, 3, 7, 8, 32, 41, 48, 256])
def test_draw_order_is_nested_and_spreads_shells(slices):
    order = furgen.draw_order(slices)
    assert sorted(order) == list(range(slices))            # every slice once
    assert order[0] == slices - 1                          # the full height shows at any count
    heights = (order + 1) / slices
    for m in range(1, slices + 1):
        # the largest gap between the first m shells (and the skin) stays within 3x the even spacing
        # (greedy farthest-point order; 2.9x at worst for these counts, 1x for powers of two)
        gaps = np.diff(np.concatenate([[0.0], np.sort(heights[:m])]))
        assert gaps.max() <= 3.0 / m + 1e-9, (m, gaps.max())
    if slices & (slices - 1) == 0:                         # powers of two: prefixes are evenly spaced
        for m in (1, 2, 4):
            if m <= slices:
                np.testing.assert_allclose(np.sort(heights[:m]), np.arange(1, m + 1) / m)


def test_draw_order_rejects_bad_slice_counts():
    for bad in (0, 257, 2.5, "x"):
        with pytest.raises(ValueError, match="slices"):
            furgen.draw_order(bad)


@pytest.mark.parametrize("slices", [1, 7, 32, 256])
def test_shell_weights_are_exact_and_continuous(slices):
    counts = np.linspace(1.0, slices, 997)
    drawn = slices
    previous = None
    for c in counts:
        w = furgen.shell_weights(c, drawn, slices)
        assert w.shape == (drawn,) and np.isfinite(w).all() and (w >= 0).all()
        np.testing.assert_allclose(w.sum(), slices, rtol=1e-12)   # the coat's optical depth, at every count
        assert (w[int(np.ceil(c)):] == 0).all()                      # shells past the count are faded out
        if previous is not None:
            # a small change of count moves every weight a little: nothing pops
            step = c - previous[0]
            assert np.abs(w - previous[1]).max() <= slices * step * 2.0 + 1e-9
        previous = (c, w)
    # the shell coming in starts at 0 and ramps up
    assert furgen.shell_weights(3.0, 4, slices if slices >= 4 else 4)[3] == 0.0
    with pytest.raises(ValueError, match="count"):
        furgen.shell_weights(0.0, 4, 8)


def test_needed_and_stable_counts():
    # 0.1 high fur, 1000 px focal length, 5 units away: 20 px of fur, one shell every 2 px
    assert furgen.needed_shells(0.1, 1.0, 1000.0, 5.0, 2.0, 4, 32) == pytest.approx(10.0)
    assert furgen.needed_shells(0.1, 1.0, 1000.0, 1e-9, 2.0, 4, 32) == 32        # clamped, never infinite
    assert furgen.needed_shells(0.1, 1.0, 1000.0, 1e6, 2.0, 4, 32) == 4
    assert furgen.stable_count([3.2, 9.0, 7.5], 32) == 9 and furgen.stable_count([9.0001], 8) == 8
    assert furgen.stable_count([0.2], 8) == 1
    with pytest.raises(ValueError):
        furgen.stable_count([], 8)


# --- one hair direction: the mean lean leaves the textures --------------------------------------------

def test_mean_lean_is_taken_out_of_the_textures_and_reported():
    p = small(density=800, tilt=30.0, azimuth=-90.0, length=1.0, max_height=0.2, thickness_base=0.02, thickness_tip=0.02)
    tex = furgen.generate(p, rng=4)
    np.testing.assert_allclose(tex.lean, [0.0, -np.tan(np.radians(30))], atol=1e-12)
    tips = tex.strands.center(np.array([1.0]))[:, 0]
    lateral = tips[:, :2] - tex.strands.root
    np.testing.assert_allclose(lateral.mean(axis=0), 0.0, atol=1e-12)       # straight up on average
    # the spread stays: tilts drawn from a distribution still lean each hair its own way
    q = p.replace(tilt=Param.normal(30, 8), azimuth=Param.normal(-90, 25))
    s = furgen.generate(q, rng=4).strands
    spread = s.center(np.array([1.0]))[:, 0, :2] - s.root
    assert np.abs(spread.mean(axis=0)).max() < 1e-9 and spread.std(axis=0).min() > 0.01
    # a higher slice repeats the lowest where the hairs were: stacked slices draw straight hairs
    a = tex.shells[..., 3]                   # slices at 0.05 and 0.15; the hairs reach 0.173
    assert np.abs(a[0] - a[2]).mean() < 0.05 * np.abs(a[0] - np.roll(a[0], 3, axis=0)).mean()


def test_mean_lean_stays_finite_for_hairs_lying_flat():
    s = furgen.place_strands(small(tilt=90.0), rng=0)
    assert np.isfinite(s.shear).all() and (s.shear == 0).all()
    # one steep hair among flat ones: capped at tan 80 degrees, not tan 89.9
    from furgen.strands import MAX_LEAN
    np.testing.assert_allclose(furgen.mean_lean(np.ones(3), np.radians([89.9, 90, 90]), np.zeros(3)), [MAX_LEAN, 0.0])
    np.testing.assert_allclose(furgen.mean_lean(np.ones(2), np.radians([20, 40]), np.radians([90, 90])),
                               [0.0, (np.sin(np.radians(20)) + np.sin(np.radians(40))) / (np.cos(np.radians(20)) + np.cos(np.radians(40)))], atol=1e-12)


def test_slice_depths_of_8bit_codes_equal_the_texel_by_texel_mean():
    rng = np.random.default_rng(3)
    codes = rng.integers(0, 256, (5, 32, 24), dtype=np.uint8)
    codes[2] = 255   # fully covered: the floor at 1e-4 transmittance
    codes[3] = 0
    np.testing.assert_allclose(furgen.slice_depths_8bit(codes), furgen.slice_depths(codes / 255.0), rtol=1e-12)
    with pytest.raises(ValueError, match="uint8"):
        furgen.slice_depths_8bit(codes.astype(np.int32))


def test_generating_in_steps_gives_the_very_same_textures():
    p = furgen.PRESETS["bear"].replace(resolution=512, shells=24, density=20000)   # 8 slices a chunk at 512
    steps = furgen.generate_steps(p, rng=5)
    progress = []
    while True:
        try:
            progress.append(next(steps))
        except StopIteration as done:
            stepped = done.value
            break
    whole = furgen.generate(p, rng=5)
    assert len(progress) >= 4 and progress == sorted(progress) and 0 < progress[0] and progress[-1] <= 1
    for name in ("shells", "fin", "color", "lut"):
        assert np.array_equal(getattr(stepped, name), getattr(whole, name)), name
    assert whole.shells.tobytes() == furgen.generate(p, rng=5).shells.tobytes()
