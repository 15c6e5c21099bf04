"""From a groom to a coat (numpy only): the coat settings that make shells match hair curves on a surface.

A groom is curves rooted on a surface (Blender's hair: each curve's root at ``surface_uv_coordinate`` in the
surface's UV map). :func:`read_groom` measures it where each root stands and returns what a coat needs:

- **density**: roots per unit area at each skin point, as the coat's Density (the mean of the denser half of
  the furred skin) and a density mask (the local density over it, at most 1);
- **length**: each tip's height above the skin. Per skin point, the local mean tip height, over the mean
  of l cos t for the coat's strands (length l, tilt t), gives the fur height times the length map; the
  Length parameter's range is fitted so that the coat's tips spread as the groom's do;
- **direction**: the local mean lean (the chords' part along the skin over their part along the normal),
  carried into the coat's UV map as a comb map, and each curve's angle from the normal as the Tilt, its
  angle around the comb as the Azimuth spread;
- **thickness** where the curves carry a radius, **curl** where they wind around their chord, and **colour**
  where they carry one.

The density and the length are averaged over a neighbourhood of skin points that holds about
``target_roots`` roots (rounds of 1-ring averaging over the mesh's edges), the mask and the direction over
a twentieth and a tenth of that, so that a sparse groom still gives a smooth coat and a dense one keeps
its edges. It is the one place a groom is read: the operator (addon/groom.py)
only moves Blender's data in and out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .curves import triangle_jacobians
from .params import Param
from .strands import mean_lean

__all__ = ["SurfaceMesh", "Groom", "CoatFromGroom", "locate", "read_groom", "smoothing_rounds"]

_CHUNK = 2_000_000        # candidate (root, triangle) pairs tested at once
_LONGEST = 0.98           # the tips' spread is read at this percentile (over their mean)
_CURL_MIN_TURNS = 0.5     # fewer turns than this around the chord is a bend, not a curl
_CURL_STEADY = 0.8        # a curl turns one way: net turn over total turn at least this


@dataclass(frozen=True)
class SurfaceMesh:
    """The surface a groom grows on, in its own object space.

    positions (V, 3); normals (V, 3) smooth vertex normals; triangles (T, 3) face-corner indices of each
    triangle; corner_vertex (L,) the vertex of each corner; face_start, face_size (F,) each face's first
    corner and corner count (a face's corners are consecutive); edges (E, 2) vertex pairs; groom_uv (L, 2)
    the UV map the groom's roots are given in; coat_uv (L, 2) the UV map the coat's comb is painted in.
    """

    positions: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    corner_vertex: np.ndarray
    face_start: np.ndarray
    face_size: np.ndarray
    edges: np.ndarray
    groom_uv: np.ndarray
    coat_uv: np.ndarray

    @property
    def vertices(self) -> int:
        return len(self.positions)


@dataclass(frozen=True)
class Groom:
    """Hair curves, in the surface's object space.

    points (P, 3); first (C,) each curve's first point; counts (C,) its points (at least 2); root_uv (C, 2)
    its root in the surface's groom UV map; radius (P,) or None; color (C, 4) linear RGBA or None.
    """

    points: np.ndarray
    first: np.ndarray
    counts: np.ndarray
    root_uv: np.ndarray
    radius: np.ndarray | None = None
    color: np.ndarray | None = None


@dataclass(frozen=True)
class CoatFromGroom:
    """What :func:`read_groom` measured, as coat settings.

    density (hairs per unit area) and density_mask (V,) in [0, 1]; max_height and length_map (V,) in
    [0, 1]; comb (L, 4) RGBA corner colours in the coat's UV map (RG = 0.5 + 0.5 x the lean's direction
    in UV times its strength, grey where no curve grows); comb_angle (radians): the mean direction in UV;
    params: the per-strand FurGen parameters measured (tilt, azimuth, length, and thickness and curl where
    the groom has them); color (V, 4) linear or None; located: curves whose root was found; rounds: the
    averaging rounds used.
    """

    density: float
    density_mask: np.ndarray
    max_height: float
    length_map: np.ndarray
    comb: np.ndarray
    comb_angle: float
    params: dict
    color: np.ndarray | None
    located: int
    rounds: int


def locate(tri_uv, uv, tri_pos=None, near=None):
    """The triangle each UV point lies in and its barycentric coordinates there.

    tri_uv (T, 3, 2) the triangles' corner UVs; uv (N, 2). Returns (triangle (N,) int, barycentric (N, 3),
    found (N,) bool). Triangles are bucketed on a grid over the UVs and each point tests only its cell's;
    a point in no triangle (outside the UV islands) is not found. Where UV islands overlap (a mirrored
    half), ``tri_pos`` (T, 3, 3) and ``near`` (N, 3) pick the triangle whose point is nearest ``near`` (a
    curve's root); otherwise, and on an edge, the triangle the point is deepest inside.
    """
    q = np.asarray(tri_uv, np.float64)
    p = np.asarray(uv, np.float64).reshape(-1, 2)
    if tri_pos is not None:
        tri_pos, near = np.asarray(tri_pos, np.float64), np.asarray(near, np.float64).reshape(-1, 3)
    if q.ndim != 3 or q.shape[1:] != (3, 2):
        raise ValueError(f"tri_uv has shape {q.shape}; expected (triangles, 3, 2)")
    n = len(p)
    tri = np.zeros(n, np.int64)
    bary = np.zeros((n, 3))
    found = np.zeros(n, bool)
    if len(q) == 0 or n == 0:
        return tri, bary, found
    ok_points = np.isfinite(p).all(axis=1)
    lo, hi = q.min(axis=1), q.max(axis=1)
    origin = lo.min(axis=0)
    span = np.maximum(hi.max(axis=0) - origin, 1e-12)
    grid = int(min(max(math.sqrt(len(q)), 1.0), 2048))
    cell = span / grid

    def cells(x, axis):
        return np.clip(np.floor((x - origin[axis]) / cell[axis]).astype(np.int64), 0, grid - 1)

    i0, i1, j0, j1 = cells(lo[:, 0], 0), cells(hi[:, 0], 0), cells(lo[:, 1], 1), cells(hi[:, 1], 1)
    ni, nj = i1 - i0 + 1, j1 - j0 + 1
    pair_tri = np.repeat(np.arange(len(q)), ni * nj)
    k = np.arange(len(pair_tri)) - np.repeat(np.cumsum(ni * nj) - ni * nj, ni * nj)
    pair_cell = (i0[pair_tri] + k // nj[pair_tri]) * grid + j0[pair_tri] + k % nj[pair_tri]
    order = np.argsort(pair_cell, kind="stable")
    pair_cell, pair_tri = pair_cell[order], pair_tri[order]
    point_cell = cells(np.where(ok_points, p[:, 0], origin[0]), 0) * grid + cells(np.where(ok_points, p[:, 1], origin[1]), 1)
    first = np.searchsorted(pair_cell, point_cell, side="left")
    counts = np.where(ok_points, np.searchsorted(pair_cell, point_cell, side="right") - first, 0)
    best = np.full(n, -np.inf)
    ends = np.cumsum(counts)
    start = 0
    while start < n:
        stop = max(int(np.searchsorted(ends, (ends[start - 1] if start else 0) + _CHUNK, side="right")), start + 1)
        c = counts[start:stop]
        who = np.repeat(np.arange(start, stop), c)
        t = pair_tri[first[who] + np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)]
        v0 = q[t, 0]
        a, b, d = q[t, 1] - v0, q[t, 2] - v0, p[who] - v0
        det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
        flat = np.abs(det) < 1e-18
        det = np.where(flat, 1.0, det)
        w1 = (d[:, 0] * b[:, 1] - b[:, 0] * d[:, 1]) / det
        w2 = (a[:, 0] * d[:, 1] - d[:, 0] * a[:, 1]) / det
        w = np.stack([1.0 - w1 - w2, w1, w2], axis=1)
        depth = np.where(flat, -np.inf, w.min(axis=1))
        if tri_pos is not None:   # inside (to a rounding) first, then nearest the root in 3-D
            at = np.einsum("mk,mkd->md", w, tri_pos[t])
            gap = np.linalg.norm(at - near[who], axis=1)
            depth = np.where(depth >= -1e-6, 1.0 / (1.0 + gap), np.minimum(depth, -1e-6) - 1.0)
        # per point, the best candidate (the first of equals, so the result is stable)
        key = np.lexsort((-depth, who))
        take = key[np.r_[True, who[key][1:] != who[key][:-1]]] if len(key) else key
        better = depth[take] > best[who[take]]
        sel = take[better]
        best[who[sel]] = depth[sel]
        tri[who[sel]] = t[sel]
        bary[who[sel]] = w[sel]
        start = stop
    found = best >= (0.0 if tri_pos is not None else -1e-6)
    bary = np.where(found[:, None], np.clip(bary, 0.0, None), 0.0)
    bary /= np.maximum(bary.sum(axis=1, keepdims=True), 1e-300)
    return tri, bary, found


def _smoother(edges, vertices):
    """One round of averaging each point with its 1-ring neighbours, as a function of (V, ...) arrays."""
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    src = np.concatenate([e[:, 0], e[:, 1]])
    dst = np.concatenate([e[:, 1], e[:, 0]])
    degree = np.bincount(src, minlength=vertices).astype(np.float64) + 1.0

    def once(x):
        x = np.asarray(x, np.float64)
        flat = x.reshape(vertices, -1)
        out = flat.copy()
        for c in range(flat.shape[1]):
            out[:, c] += np.bincount(dst, weights=flat[src, c], minlength=vertices)
        return (out / degree[:, None]).reshape(x.shape)

    return once


def smoothing_rounds(roots_per_point: float, target_roots: float = 1000.0, most: int = 64) -> int:
    """Rounds of 1-ring averaging that gather about ``target_roots`` roots around a point holding
    ``roots_per_point``: k rounds spread over about 1 + 2.7 k points' area on a triangle mesh (a random
    walk's reach), so k = (target / per point - 1) / 2.7, between 0 and ``most``."""
    if not roots_per_point > 0:
        return most
    return int(np.clip(math.ceil((target_roots / roots_per_point - 1.0) / 2.7), 0, most))


def _circular(angles, weights):
    """Weighted circular mean (radians) and standard deviation (radians) of angles."""
    w = np.asarray(weights, np.float64)
    total = max(float(w.sum()), 1e-300)
    c, s = float((w * np.cos(angles)).sum() / total), float((w * np.sin(angles)).sum() / total)
    r = min(math.hypot(c, s), 1.0)
    return math.atan2(s, c), math.sqrt(-2.0 * math.log(max(r, 1e-12)))


def _weighted_quantile(values, weights, q):
    order = np.argsort(values, kind="stable")
    v, w = values[order], weights[order]
    cum = np.cumsum(w)
    if not len(v) or cum[-1] <= 0:
        return 0.0
    return float(v[min(np.searchsorted(cum, q * cum[-1]), len(v) - 1)])


def _check(surface: SurfaceMesh, groom: Groom):
    V, L = surface.vertices, len(surface.corner_vertex)
    for name, arr, shape in (("positions", surface.positions, (V, 3)), ("normals", surface.normals, (V, 3)),
                             ("groom_uv", surface.groom_uv, (L, 2)), ("coat_uv", surface.coat_uv, (L, 2))):
        if np.shape(arr) != shape:
            raise ValueError(f"surface {name} has shape {np.shape(arr)}; expected {shape}")
    if len(surface.triangles) == 0:
        raise ValueError("the surface has no faces to grow fur on")
    C = len(groom.first)
    if C == 0:
        raise ValueError("the groom has no curves")
    if np.shape(groom.counts) != (C,) or np.shape(groom.root_uv) != (C, 2):
        raise ValueError(f"groom counts {np.shape(groom.counts)} and root_uv {np.shape(groom.root_uv)} must give one per curve ({C})")
    if np.min(groom.counts) < 2:
        raise ValueError("every groom curve needs at least 2 points (a root and a tip)")
    if groom.color is not None and np.shape(groom.color)[0] != C:
        raise ValueError(f"groom color has {np.shape(groom.color)[0]} rows for {C} curves")


def _corner_frames(surface, pos, cv, uv):
    """Per face corner, dP/du and dP/dv (L, 2, 3) from the corner and its two neighbours in the face: the
    frame the coat's node tree carries the comb's UV direction onto the skin with (core._direction_field),
    so a direction written through it comes back as the same direction on the skin."""
    start = np.asarray(surface.face_start, np.int64)
    size = np.asarray(surface.face_size, np.int64)
    face_of = np.repeat(np.arange(len(start)), size)
    corner = np.arange(len(cv))
    offset = corner - start[face_of]
    nxt = start[face_of] + (offset + 1) % size[face_of]
    prv = start[face_of] + (offset - 1) % size[face_of]
    tri = np.stack([corner, nxt, prv], axis=1)
    return triangle_jacobians(pos[cv[tri]], uv[tri])


def _to_uv(vec, frames):
    """Tangent vectors (N, 3) in UV directions (N, 2) through frames (N, 2, 3): least squares on dP/du, dP/dv."""
    g00 = np.einsum("nd,nd->n", frames[:, 0], frames[:, 0])
    g01 = np.einsum("nd,nd->n", frames[:, 0], frames[:, 1])
    g11 = np.einsum("nd,nd->n", frames[:, 1], frames[:, 1])
    r0 = np.einsum("nd,nd->n", frames[:, 0], vec)
    r1 = np.einsum("nd,nd->n", frames[:, 1], vec)
    det = g00 * g11 - g01 * g01
    ok = det > 1e-300
    det = np.where(ok, det, 1.0)
    return np.where(ok[:, None], np.stack([(g11 * r0 - g01 * r1) / det, (g00 * r1 - g01 * r0) / det], axis=1), 0.0)


def _length_range(tip_height, cos_tilt, sample=20000):
    """(shortest, mean tip): the Length parameter's lower end a (lengths uniform in [a, 1]) whose tips
    l cos t, with ``cos_tilt`` drawn apart from l, spread as ``tip_height`` does (98th percentile over
    the mean), and the mean of l cos t with that a. Read on an even subsample of at most ``sample``."""
    step = max(1, len(tip_height) // sample)
    h, c = tip_height[::step], cos_tilt[::step]
    target = float(np.quantile(h, _LONGEST) / max(float(h.mean()), 1e-300))
    quantiles = (np.arange(len(c)) * 0.6180339887498949 + 0.5) % 1.0   # evenly spread lengths, unrelated to the tilts
    lows = np.linspace(0.0, 1.0, 101)[:, None]
    tips = (lows + (1.0 - lows) * quantiles[None, :]) * c[None, :]
    spread = np.quantile(tips, _LONGEST, axis=1) / np.maximum(tips.mean(axis=1), 1e-300)
    best = int(np.argmin(np.abs(spread - target)))
    return float(lows[best, 0]), float(tips[best].mean() / max(float(h.mean()), 1e-300))


def _curl(points, curve_of_point, root, chord, counts):
    """Per curve, the radius and turns of the helix it winds around its chord (0 where it does not curl
    steadily): each point's offset from the chord line, in a plane across it, circles the helix's axis."""
    C = len(counts)
    length = np.linalg.norm(chord, axis=1)
    axis = chord / np.maximum(length, 1e-300)[:, None]
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(axis, helper)
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    e2 = np.cross(axis, e1)
    rel = points - root[curve_of_point]
    x = np.einsum("pd,pd->p", rel, e1[curve_of_point])
    y = np.einsum("pd,pd->p", rel, e2[curve_of_point])
    count = counts.astype(np.float64)
    cx = np.bincount(curve_of_point, x, C) / count
    cy = np.bincount(curve_of_point, y, C) / count
    dx, dy = x - cx[curve_of_point], y - cy[curve_of_point]
    radius = np.bincount(curve_of_point, np.hypot(dx, dy), C) / count
    angle = np.arctan2(dy, dx)
    step = np.angle(np.exp(1j * (angle[1:] - angle[:-1])))
    same = curve_of_point[1:] == curve_of_point[:-1]
    step = np.where(same, step, 0.0)
    net = np.bincount(curve_of_point[1:], step, C)
    total = np.bincount(curve_of_point[1:], np.abs(step), C)
    turns = np.abs(net) / (2 * np.pi)
    curls = (radius > 0.02 * length) & (turns >= _CURL_MIN_TURNS) & (np.abs(net) >= _CURL_STEADY * np.maximum(total, 1e-300))
    return np.where(curls, radius, 0.0), np.where(curls, turns, 0.0), curls


def read_groom(surface: SurfaceMesh, groom: Groom, *, target_roots: float = 1000.0) -> CoatFromGroom:
    """Measure ``groom`` on ``surface`` as coat settings (see the module's docstring).

    Raises ValueError when the inputs disagree in shape, the groom is empty, or no root lies on the
    surface's UVs.
    """
    _check(surface, groom)
    pos = np.asarray(surface.positions, np.float64)
    nrm = np.asarray(surface.normals, np.float64)
    tris = np.asarray(surface.triangles, np.int64)
    cv = np.asarray(surface.corner_vertex, np.int64)
    V = len(pos)
    points_all = np.asarray(groom.points, np.float64)
    gtri, gbary, found = locate(np.asarray(surface.groom_uv, np.float64)[tris], groom.root_uv,
                                pos[cv[tris]], points_all[np.asarray(groom.first, np.int64)])
    if not found.any():
        raise ValueError(f"none of the groom's {len(found):,} roots lies on the surface's UV map")
    first = np.asarray(groom.first, np.int64)[found]
    counts = np.asarray(groom.counts, np.int64)[found]
    tri, bary = gtri[found], gbary[found]
    C = len(first)
    # the located curves' points, in curve order
    take = np.repeat(first, counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    points = points_all[take]
    curve_of_point = np.repeat(np.arange(C), counts)
    root, tip = points_all[first], points_all[first + counts - 1]
    verts = cv[tris[tri]]                                            # (C, 3) skin points around each root
    normal = np.einsum("ck,ckd->cd", bary, nrm[verts])
    # the coat lifts each skin point along its normal and its shells run straight between points, so
    # between points whose normals part it stands lower by the mixed normal's length: its heights are
    # read as the coat will make them
    mixed = np.linalg.norm(normal, axis=1)
    normal /= np.maximum(mixed, 1e-300)[:, None]
    chord = tip - root
    chord_len = np.linalg.norm(chord, axis=1)
    rise = np.einsum("cd,cd->c", chord, normal)
    rise_on_coat = rise / np.maximum(mixed, 1e-3)
    side = chord - rise[:, None] * normal

    # per skin point, sums over the roots around it (each root shared by its triangle's corners)
    def gather(values):
        values = np.asarray(values, np.float64).reshape(C, -1)
        out = np.zeros((V, values.shape[1]))
        for k in range(3):
            for c in range(values.shape[1]):
                out[:, c] += np.bincount(verts[:, k], bary[:, k] * values[:, c], V)
        return out

    tri_pos = pos[cv[tris]]
    tri_area = 0.5 * np.linalg.norm(np.cross(tri_pos[:, 1] - tri_pos[:, 0], tri_pos[:, 2] - tri_pos[:, 0]), axis=1)
    coat_uv = np.asarray(surface.coat_uv, np.float64)
    q = coat_uv[tris]
    a, b = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    tri_uv_area = 0.5 * np.abs(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])
    area, uv_area = np.zeros(V), np.zeros(V)
    for k in range(3):
        area += np.bincount(cv[tris[:, k]], tri_area / 3.0, V)
        uv_area += np.bincount(cv[tris[:, k]], tri_uv_area / 3.0, V)
    raw = gather(np.ones(C))[:, 0]
    per_point = float(np.median(raw[raw > 0])) if (raw > 0).any() else 0.0
    # a density needs many roots (its noise is one over their square root); the mask and the direction
    # far fewer, and are blurred less
    rounds = smoothing_rounds(per_point, target_roots)
    smooth = _smoother(surface.edges, V)
    mask_rounds = smoothing_rounds(per_point, target_roots / 20)   # the mask's, from fewer roots: its edges stay where the groom's are
    counted = local = np.stack([raw, uv_area], axis=1)
    for k in range(max(rounds, mask_rounds)):
        counted = smooth(counted)
        if k + 1 == mask_rounds:
            local = counted
    n_s, a_s = counted[:, 0], counted[:, 1]
    def averaged(values, target):
        out = np.concatenate([raw[:, None], gather(values)], axis=1)
        for _ in range(smoothing_rounds(per_point, target)):
            out = smooth(out)
        has = out[:, 0] > 1e-6 * max(float(out[:, 0].max()), 1e-300)
        return has, np.where(has[:, None], out[:, 1:] / np.where(has, out[:, 0], 1.0)[:, None], 0.0)

    grows, mean_side = averaged(side, target_roots / 10)   # a mean direction: few roots, little blur
    # the mean height of the tips: over as many roots as the density (at a UV seam or a crease the
    # coat's own strands stand a few percent off its height, which fewer would keep)
    _, mean_rise = averaged(rise_on_coat, target_roots)
    mean_rise = mean_rise[:, 0]

    # density: the coat's tiles hold a fixed number of strands, so where its UVs stretch the skin its
    # fur is sparser: the density it needs is the roots per UV area, in units of the surface's mean
    # area per UV area (as its tiles are scaled). The denser half of the furred skin sets the coat's
    # density; the mask holds the rest.
    per_uv = float(area.sum()) / max(float(uv_area.sum()), 1e-300)
    rho = np.where(a_s > 0, n_s / np.maximum(a_s * per_uv, 1e-300), 0.0)
    furred = rho >= 0.25 * _weighted_quantile(rho, area, 0.95)
    median = _weighted_quantile(rho[furred], area[furred], 0.5)
    dense = furred & (rho >= median)
    density = float((rho[dense] * area[dense]).sum() / max(area[dense].sum(), 1e-300))
    rho_local = np.where(local[:, 1] > 0, local[:, 0] / np.maximum(local[:, 1] * per_uv, 1e-300), 0.0)
    density_mask = np.clip(rho_local / max(density, 1e-300), 0.0, 1.0)

    # direction: the mean lean per point (sideways reach over height), into the coat's UV map per corner;
    # each strand's tilt from the normal and its azimuth around the comb
    lean = mean_side / np.maximum(mean_rise, 1e-300)[:, None]
    tilt = np.arctan2(np.linalg.norm(side, axis=1), np.maximum(rise, 0.0))
    frames = triangle_jacobians(pos[cv[tris]], coat_uv[tris])
    uv_dir = _to_uv(lean[cv], _corner_frames(surface, pos, cv, coat_uv))
    uv_len = np.linalg.norm(uv_dir, axis=1)
    unit_dir = uv_dir / np.maximum(uv_len, 1e-300)[:, None]
    strand_uv = _to_uv(side, frames[tri])
    strand_angle = np.arctan2(strand_uv[:, 1], strand_uv[:, 0])
    root_dir = np.einsum("ck,ckd->cd", bary, lean[verts])
    comb_uv = _to_uv(root_dir, frames[tri])
    relative_azimuth = np.angle(np.exp(1j * (strand_angle - np.arctan2(comb_uv[:, 1], comb_uv[:, 0]))))
    _, spread = _circular(relative_azimuth, np.sin(tilt) * chord_len)
    comb_angle, _ = _circular(strand_angle, np.linalg.norm(side, axis=1))
    coat_lean = float(np.hypot(*mean_lean(chord_len, tilt, relative_azimuth)))   # what the coat's Lean will be
    lean_size = np.linalg.norm(lean, axis=1)
    strength = np.where(grows, np.clip(lean_size / max(coat_lean, 1e-9), 0.0, 1.0), 0.0)
    comb = np.ones((len(cv), 4))
    comb[:, :2] = 0.5 + 0.5 * unit_dir * np.where(uv_len > 0, strength[cv], 0.0)[:, None]
    comb[:, 2] = 0.5

    # length: a strand of length l (a fraction of the height) and tilt t has its tip l cos t above the
    # skin, l and t drawn apart. The coat's tips are fitted to the groom's, normalised per skin point by their
    # local mean (robust where UVs stretch strands sideways): the Length range is the one whose l cos t,
    # with the measured tilts, spreads as the groom's tips do (98th percentile over the mean), and the
    # local mean tip height over the mean of l cos t is the fur height times the length map
    at_root = np.einsum("ck,ck->c", bary, mean_rise[verts])
    tip_height = rise_on_coat / np.maximum(at_root, 1e-300)
    shortest, mean_tip = _length_range(tip_height, np.cos(tilt))
    reach = mean_rise / mean_tip                                      # height x length map, per point
    max_height = _weighted_quantile(reach[furred], area[furred], 0.99) if furred.any() else float(reach.max())
    max_height = max(max_height, 1e-9)
    length_map = np.clip(reach / max_height, 0.0, 1.0)

    tilt_deg = np.degrees(tilt)
    params = {
        "tilt": Param.normal(float(np.mean(tilt_deg)), abs(float(np.std(tilt_deg)))),
        "azimuth": Param.normal(math.degrees(comb_angle), abs(math.degrees(min(spread, math.pi)))),
        "length": Param.uniform(shortest, 1.0) if shortest < 0.97 else Param.fixed(1.0),
    }
    if groom.radius is not None:
        radius = np.asarray(groom.radius, np.float64)
        base, end = 2.0 * radius[first], 2.0 * radius[first + counts - 1]
        if (base > 0).any():
            positive = base[base > 0]
            sigma = float(np.std(np.log(positive)))
            params["thickness_base"] = (Param.lognormal(float(np.median(positive)), sigma) if sigma > 0.02
                                        else Param.fixed(float(np.median(positive))))
            params["thickness_tip"] = Param.fixed(float(np.median(np.maximum(end, 0.0))))
    curl_radius, curl_turns, curls = _curl(points, curve_of_point, root, chord, counts)
    if curls.mean() >= 0.5:
        params["curl_radius"] = Param.fixed(float(np.median(curl_radius[curls])))
        params["curl_turns"] = Param.fixed(float(np.median(curl_turns[curls])))
    else:
        params["curl_radius"], params["curl_turns"] = Param.fixed(0.0), Param.fixed(0.0)
    color = None
    if groom.color is not None:
        color = averaged(np.asarray(groom.color, np.float64)[found][:, :4], target_roots / 4)[1].astype(np.float32)
        color[:, 3] = 1.0
    return CoatFromGroom(density=density, density_mask=density_mask.astype(np.float32), max_height=float(max_height),
                         length_map=length_map.astype(np.float32), comb=comb.astype(np.float32), comb_angle=float(comb_angle),
                         params=params, color=color, located=C, rounds=rounds)
