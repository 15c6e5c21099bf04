"""The coat's strands as real hair curves over a surface (numpy only): the same strands FurGen draws
into the textures, their roots carried from tile space onto the surface through its UVs.

The textures repeat one tile over the surface's tile coordinates (UV x UV scale), so the strands do
too: a strand with root r in the tile stands at r + (i, j) for every whole tile (i, j) a triangle's
tile coordinates cover, as the shells draw it there. Its centre line leaves the root in the surface's
tile frame (the triangle's dP/ds, dP/dt), and rises along the coat's lift (normal and lean, scaled by
the length map), exactly as the shell at that height is placed.
"""

from __future__ import annotations

import numpy as np

from .lut import _check

__all__ = ["triangle_jacobians", "estimate_roots", "place_roots", "keep_by_density", "curve_points", "MAX_STRETCH"]

_CHUNK = 4_000_000   # candidate (triangle, strand) pairs tested at once


def _tile_uv(tri_uv):
    q = np.asarray(tri_uv, np.float64)
    if q.ndim != 3 or q.shape[1:] != (3, 2):
        raise ValueError(f"tri_uv has shape {q.shape}; expected (triangles, 3, 2) tile coordinates")
    if not np.isfinite(q).all():
        raise ValueError("tri_uv holds NaN or infinite tile coordinates")
    return q


def triangle_jacobians(tri_pos, tri_uv):
    """Per triangle, dP/ds and dP/dt (T, 2, 3): how the surface moves per unit of tile coordinate.
    Zero for a triangle whose tile coordinates have no area."""
    p = np.asarray(tri_pos, np.float64)
    q = _tile_uv(tri_uv)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    a, b = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    inv = np.where(np.abs(det) > 1e-12, 1.0 / np.where(det == 0, 1.0, det), 0.0)[:, None]
    dpds = (e1 * b[:, 1:2] - e2 * a[:, 1:2]) * inv
    dpdt = (e2 * a[:, 0:1] - e1 * b[:, 0:1]) * inv
    return np.stack([dpds, dpdt], axis=1)


def estimate_roots(tri_uv, strands_per_tile: int) -> int:
    """Roots ``place_roots`` makes, before any are made: strands per tile x the tile-space area."""
    q = _tile_uv(tri_uv)
    a, b = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]).sum()
    return int(round(area * int(strands_per_tile)))


def place_roots(tri_uv, roots):
    """Every copy of the tile's strand roots that falls inside a triangle.

    tri_uv : (T, 3, 2) tile coordinates of each triangle's corners.
    roots  : (N, 2) strand roots in tile units, in [0, 1).
    Returns (strand (M,), triangle (M,), barycentric (M, 3), tile (M, 2) int) sorted by strand, then
    tile, so the same surface and strands give the same curves in the same order.
    """
    q = _tile_uv(tri_uv)
    r = np.asarray(roots, np.float64).reshape(-1, 2)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 2), np.int64))
    if len(q) == 0 or len(r) == 0:
        return empty
    lo, hi = q.min(axis=1), q.max(axis=1)
    i0, j0 = np.floor(lo[:, 0]).astype(np.int64), np.floor(lo[:, 1]).astype(np.int64)
    i1, j1 = np.floor(hi[:, 0]).astype(np.int64), np.floor(hi[:, 1]).astype(np.int64)
    ni, nj = i1 - i0 + 1, j1 - j0 + 1
    # (triangle, tile) pairs: every whole tile a triangle's bounding box touches
    pair_tri = np.repeat(np.arange(len(q)), ni * nj)
    k = np.arange(len(pair_tri)) - np.repeat(np.cumsum(ni * nj) - ni * nj, ni * nj)
    pair_i = i0[pair_tri] + k // nj[pair_tri]
    pair_j = j0[pair_tri] + k % nj[pair_tri]
    # strands sorted by s: each pair tests only those inside its box's s-range within that tile
    order = np.argsort(r[:, 0], kind="stable")
    rs = r[order, 0]
    first = np.searchsorted(rs, lo[pair_tri, 0] - pair_i, side="left")
    last = np.searchsorted(rs, hi[pair_tri, 0] - pair_i, side="right")
    counts = np.maximum(last - first, 0)
    out = []
    ends = np.cumsum(counts)
    start = 0
    while start < len(counts):
        stop = int(np.searchsorted(ends, (ends[start - 1] if start else 0) + _CHUNK, side="right"))
        stop = max(stop, start + 1)
        c = counts[start:stop]
        p = np.repeat(np.arange(start, stop), c)
        offset = np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)
        s = order[first[p] + offset]
        tri = pair_tri[p]
        point = r[s] + np.stack([pair_i[p], pair_j[p]], axis=1)
        v0 = q[tri, 0]
        a, b = q[tri, 1] - v0, q[tri, 2] - v0
        d = point - v0
        det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
        ok = np.abs(det) > 1e-15
        det = np.where(ok, det, 1.0)
        w1 = (d[:, 0] * b[:, 1] - b[:, 0] * d[:, 1]) / det
        w2 = (a[:, 0] * d[:, 1] - d[:, 0] * a[:, 1]) / det
        w0 = 1.0 - w1 - w2
        inside = ok & (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
        out.append((s[inside], tri[inside], np.stack([w0, w1, w2], axis=1)[inside],
                    np.stack([pair_i[p], pair_j[p]], axis=1)[inside]))
        start = stop
    if not out:
        return empty
    s, tri, bary, tile = (np.concatenate(x) for x in zip(*out))
    key = np.lexsort((tri, tile[:, 1], tile[:, 0], s))
    return s[key], tri[key], bary[key], tile[key]


def _hash01(*keys) -> np.ndarray:
    """A uniform number in [0, 1) per element from integer keys (splitmix64), the same on every run."""
    h = np.zeros(np.broadcast(*keys).shape, np.uint64)
    with np.errstate(over="ignore"):
        for k in keys:
            h = h ^ (np.asarray(k).astype(np.int64).astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15))
            h = (h ^ (h >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            h = h ^ (h >> np.uint64(31))
    return (h >> np.uint64(11)).astype(np.float64) / float(2**53)


def keep_by_density(strand, tile, density, seed: int = 0) -> np.ndarray:
    """Which roots a density mask keeps: each with probability ``density`` (clipped to [0, 1]), drawn
    from the strand and its tile, so a painted mask thins the same hairs the shells fade."""
    return _hash01(strand, tile[:, 0], tile[:, 1], np.full(len(strand), int(seed))) < np.clip(density, 0.0, 1.0)


MAX_STRETCH = 2.0   # the most a curve's sideways reach follows a UV stretch (see curve_points)


def curve_points(centre, root_xy, jacobian, tile_size, max_height, origin, lift, max_stretch=MAX_STRETCH):
    """Points of each curve on the surface: (M, P, 3).

    centre   : (M, P, 3) strand centre lines in the tile frame (x, y in surface units, z height).
    root_xy  : (M, 2) the strands' roots in the same units.
    jacobian : (M, 2, 3) dP/ds, dP/dt at each root; tile_size converts x, y to tile coordinates.
    origin   : (M, 3) root positions on the surface; lift (M, 3) the top shell's offset there.
    A point at height z sits where the shell at z / max_height draws it: origin + J (xy - root) /
    tile_size + (z / max_height) lift. Where the UVs stretch a triangle, J stretches the strand with
    it, as the shells draw it inside that triangle; but a curve carries the stretch on past the
    triangle, so on a sliver (a seam, a pinched corner) it would shoot across the body. A curve's
    sideways reach is therefore held within ``max_stretch`` times its length in surface units (the
    whole curve scaled alike, so it keeps its shape).
    """
    tile_size = _check(tile_size, "tile_size", 1e-9, 1e9)
    max_height = _check(max_height, "max_height", 1e-9, 1e9)
    max_stretch = _check(max_stretch, "max_stretch", 1.0, 1e9)
    c = np.asarray(centre, np.float64)
    delta = c[..., :2] - np.asarray(root_xy, np.float64)[:, None, :]
    flat = np.einsum("mpk,mkd->mpd", delta / tile_size, np.asarray(jacobian, np.float64))
    reach = np.linalg.norm(flat, axis=-1).max(axis=1)
    allowed = max_stretch * np.linalg.norm(delta, axis=-1).max(axis=1)
    flat *= np.where(reach > allowed, allowed / np.maximum(reach, 1e-300), 1.0)[:, None, None]
    up = (c[..., 2:3] / max_height) * np.asarray(lift, np.float64)[:, None, :]
    return np.asarray(origin, np.float64)[:, None, :] + flat + up
