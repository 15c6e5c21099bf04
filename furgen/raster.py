"""Rasterise strands into shell slices, a fin strip and a colour-variation map."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import SPECS, FurParams
from .steps import run_steps, scaled
from .strands import Strands, _take, place_strands

__all__ = ["FurTextures", "generate", "generate_steps", "estimate_bytes", "shell_heights", "fin_height_texels"]

# Elements of footprint work per block: bounds the working memory (about 80 bytes an element).
_BLOCK = 1 << 20
_BIG_RADIUS = 256.0  # texels; beyond this the ramp's grid sum equals its integral to < 0.1 %


@dataclass(frozen=True)
class FurTextures:
    """What :func:`generate` returns. Images are float32, straight RGBA, row 0 at v = 0 (Blender's order).

    shells : (shells, res, res, 4)  slice k at height (k + 1) / shells * max_height; A = coverage
    fin    : (fin_rows, res, 4)     strands seen from the side, root row first; tiles horizontally
    color  : (res, res, 4)          RGB = per-hair brightness (1 - color_variation * shade), A = union of all slices
    lut    : (lut_size, lut_size, 4) anisotropic lighting lookup (see :func:`furgen.anisotropic_lut`)
    strands: the :class:`Strands` they were drawn from

    The hairs are drawn without their mean lean (``lean``, tile units sideways per unit of height): a
    renderer puts it back by shearing shell k sideways by ``lean * height_k`` along its hair direction.
    """

    shells: np.ndarray
    fin: np.ndarray
    color: np.ndarray
    lut: np.ndarray
    strands: Strands
    params: FurParams

    @property
    def lean(self) -> np.ndarray:
        """(2,) mean lean taken out of the textures: its length is tan(mean tilt), its angle the mean azimuth."""
        return self.strands.shear


def shell_heights(params: FurParams) -> np.ndarray:
    """Height of each slice above the skin: (k + 1) / shells * max_height, k = 0 … shells - 1."""
    return np.arange(1, params.shells + 1, dtype=np.float64) / params.shells * params.max_height


def fin_height_texels(params: FurParams) -> int:
    """Rows of the fin strip: a power of two so texels on the fin are about as tall as they are wide."""
    if params.max_height <= 0:
        return 8
    rows = params.resolution * params.max_height / params.tile_size
    return int(min(max(2 ** round(math.log2(max(rows, 1.0))), 8), params.resolution))


def estimate_bytes(params: FurParams) -> int:
    """Bytes the outputs of :func:`generate` will hold, plus its bounded working memory."""
    res = params.resolution
    out = (params.shells * res * res + res * res + fin_height_texels(params) * res) * 16
    out += params.lut_size ** 2 * 16
    strands = params.strand_count * 12 * 8
    working = _BLOCK * 80 + 3 * 8 * _slice_chunk(params) * res * res
    return out + strands + working


def _slice_chunk(params: FurParams) -> int:
    return max(1, min(params.shells, (1 << 21) // (params.resolution ** 2)))


def _check_memory(params: FurParams) -> None:
    need = estimate_bytes(params)
    if need > params.memory_limit:
        raise ValueError(
            f"these settings need about {need / 2**20:.0f} MiB (shells={params.shells}, resolution="
            f"{params.resolution}, {params.strand_count} hairs), over memory_limit={params.memory_limit} bytes "
            f"({params.memory_limit / 2**20:.0f} MiB); lower shells, resolution or density, or raise memory_limit")


def _clip01(a: np.ndarray) -> np.ndarray:
    """Clamp to [0, 1] in place (np.clip's overhead dominates on these large arrays)."""
    np.maximum(a, 0.0, out=a)
    return np.minimum(a, 1.0, out=a)


def _ramp(r: np.ndarray):
    """Per-strand ramp radius a and footprint half-size K for discs of radius r (texels).

    Weights clamp(a - d, 0, 1) integrate to pi r^2 over the plane when a = sqrt(r^2 - 1/12) + 1/2
    (r^2 >= 1/3); smaller discs spread over their four nearest texels with bilinear (tent) weights,
    renormalised to their area, so their coverage's centroid sits exactly where the hair is.
    """
    r2 = r * r
    a = np.where(r2 >= 1.0 / 3.0, np.sqrt(np.maximum(r2 - 1.0 / 12.0, 0.0)) + 0.5, 1.0)
    return a, np.ceil(a).astype(np.int64)


def _splat_2d(cx, cy, r, res):
    """Yield (strand index, flat texel index, coverage weight) blocks for discs at texel coordinates.

    Each strand's weights sum to pi r^2 exactly (its true area in texels), whatever its size or position.
    """
    a, K = _ramp(r)
    K = np.minimum(K, res // 2 + 1)
    mass = np.pi * r * r
    for k in np.unique(K):
        sel = np.flatnonzero(K == k)
        o = np.arange(-k + 1, k + 1, dtype=np.float64)
        per_strand = (2 * k) ** 2
        rows = 2 * k if per_strand <= _BLOCK else max(1, _BLOCK // (2 * k))
        step = max(1, _BLOCK // per_strand)
        for s0 in range(0, len(sel), step):
            s = sel[s0:s0 + step]
            bx = np.floor(cx[s] - 0.5)
            by = np.floor(cy[s] - 0.5)
            dx = bx[:, None] + o + 0.5 - cx[s][:, None]          # (n, 2k)
            dy = by[:, None] + o + 0.5 - cy[s][:, None]
            ix = (bx[:, None].astype(np.int64) + o.astype(np.int64)) % res
            iy = (by[:, None].astype(np.int64) + o.astype(np.int64)) % res
            ak = a[s][:, None, None]
            whole = rows == 2 * k
            if whole:
                d = np.sqrt(dy[:, :, None] ** 2 + dx[:, None, :] ** 2)
                w = _clip01(np.subtract(ak, d, out=d))
                if k == 1:   # sub-texel discs: separable tent, exact centroid
                    small = r[s] * r[s] < 1.0 / 3.0
                    if small.any():
                        tent = _clip01(1.0 - np.abs(dy))[:, :, None] * _clip01(1.0 - np.abs(dx))[:, None, :]
                        w[small] = tent[small]
                w *= (mass[s] / w.sum(axis=(1, 2)))[:, None, None]
                idx = iy[:, :, None] * res + ix[:, None, :]
                yield np.broadcast_to(s[:, None, None], w.shape).ravel(), idx.ravel(), w.ravel()
            else:  # a huge disc: row blocks, and the ramp's integral is exact enough to skip renormalising
                for r0 in range(0, 2 * k, rows):
                    d = np.sqrt(dy[:, r0:r0 + rows, None] ** 2 + dx[:, None, :] ** 2)
                    w = _clip01(np.subtract(ak, d, out=d))
                    idx = iy[:, r0:r0 + rows, None] * res + ix[:, None, :]
                    yield np.broadcast_to(s[:, None, None], w.shape).ravel(), idx.ravel(), w.ravel()


def _splat_1d(cx, r, res):
    """Yield (strand index, texel index, weight) for segments of half-width r: weights sum to 2 r."""
    a = np.where(r >= 0.5, r + 0.5, 1.0)
    K = np.minimum(np.ceil(a).astype(np.int64), res // 2 + 1)
    mass = 2.0 * r
    for k in np.unique(K):
        sel = np.flatnonzero(K == k)
        o = np.arange(-k + 1, k + 1)
        step = max(1, _BLOCK // (2 * k))
        for s0 in range(0, len(sel), step):
            s = sel[s0:s0 + step]
            bx = np.floor(cx[s] - 0.5)
            w = np.clip(a[s][:, None] - np.abs(bx[:, None] + o + 0.5 - cx[s][:, None]), 0.0, 1.0)
            if k <= _BIG_RADIUS:
                w *= (mass[s] / w.sum(axis=1))[:, None]
            idx = (bx[:, None].astype(np.int64) + o) % res
            yield np.broadcast_to(s[:, None], w.shape).ravel(), idx.ravel(), w.ravel()


def _resolve(cov, wm, wmt, params: FurParams, fallback_t, out):
    """Straight RGBA into ``out`` (layers, texels, 4) from per-layer sums of coverage w, w*b and w*b*t.

    Colour is the coverage-weighted mean of lerp(root, tip, t) * b over the hairs in a texel; empty
    texels take their layer's mean hair colour so that filtering shows no dark fringes.
    """
    root = np.asarray(params.root_color, dtype=np.float32)
    tip = np.asarray(params.tip_color, dtype=np.float32)
    total = cov.sum(axis=1)
    mean_b = np.where(total > 0, wm.sum(axis=1) / np.maximum(total, 1e-300), 1.0 - 0.5 * params.color_variation)
    mean_tb = np.where(total > 0, wmt.sum(axis=1) / np.maximum(total, 1e-300), mean_b * fallback_t)
    has = cov > 0
    cov32 = cov.astype(np.float32)
    b = np.empty(cov.shape, dtype=np.float32)
    tb = np.empty(cov.shape, dtype=np.float32)
    b[:] = mean_b.astype(np.float32)[:, None]
    tb[:] = mean_tb.astype(np.float32)[:, None]
    np.divide(wm, cov, out=b, where=has, casting="unsafe")    # straight into float32: no copies
    np.divide(wmt, cov, out=tb, where=has, casting="unsafe")
    channel = np.empty_like(b)
    for c in range(3):
        np.multiply(b, root[c], out=channel)
        channel += (tip[c] - root[c]) * tb
        _clip01(channel)
        out[..., c] = channel
    np.minimum(cov32, 1.0, out=out[..., 3])


def _rasterise_shells(strands: Strands, params: FurParams):
    return run_steps(_shell_steps(strands, params))


def _shell_steps(strands: Strands, params: FurParams):
    """The shell slices and colour map, a chunk of slices a step (yields the fraction done)."""
    res = params.resolution
    scale = res / params.tile_size
    heights = shell_heights(params)
    brightness = 1.0 - params.color_variation * strands.shade
    shells = np.empty((params.shells, res, res, 4), dtype=np.float32)
    union = np.zeros(res * res)  # running product of transparency
    union[:] = 1.0
    bright_sum = np.zeros(res * res)
    cov_sum = np.zeros(res * res)
    chunk = _slice_chunk(params)
    for k0 in range(0, params.shells, chunk):
        k1 = min(params.shells, k0 + chunk)
        parts = [strands.at_height(h) for h in heights[k0:k1]]
        layer = np.concatenate([np.full(len(p[0]), j, dtype=np.int64) for j, p in enumerate(parts)])
        who = np.concatenate([p[0] for p in parts])
        t = np.concatenate([p[1] for p in parts])
        xy = np.concatenate([p[2] for p in parts]) * scale if len(who) else np.zeros((0, 2))
        radius = np.concatenate([p[3] for p in parts]) * (0.5 * scale)
        live = radius > 0
        layer, who, t, xy, radius = layer[live], who[live], t[live], xy[live], radius[live]
        n_tex = (k1 - k0) * res * res
        if len(who):
            blocks = list(_splat_2d(xy[:, 0], xy[:, 1], radius, res))
            s = np.concatenate([b[0] for b in blocks])
            flat = np.concatenate([b[1] for b in blocks])
            flat += (layer * (res * res))[s]          # per-crossing values first: one gather each
            w = np.concatenate([b[2] for b in blocks])
            cov = np.bincount(flat, w, n_tex)
            w *= brightness[who][s]
            wm = np.bincount(flat, w, n_tex)
            w *= t[s]
            wmt = np.bincount(flat, w, n_tex)
            del blocks, s, flat, w
        else:
            cov = np.zeros(n_tex)
            wm = np.zeros(n_tex)
            wmt = np.zeros(n_tex)
        cov = cov.reshape(k1 - k0, res * res)
        wm = wm.reshape(k1 - k0, res * res)
        wmt = wmt.reshape(k1 - k0, res * res)
        fallback_t = heights[k0:k1] / max(params.max_height, 1e-300)
        _resolve(cov, wm, wmt, params, fallback_t, shells[k0:k1].reshape(k1 - k0, res * res, 4))
        union *= np.prod(1.0 - np.minimum(cov, 1.0), axis=0)
        bright_sum += wm.sum(axis=0)
        cov_sum += cov.sum(axis=0)
        yield k1 / params.shells
    has = cov_sum > 0
    mean_bright = bright_sum.sum() / cov_sum.sum() if has.any() else 1.0 - 0.5 * params.color_variation
    b = np.where(has, bright_sum / np.where(has, cov_sum, 1.0), mean_bright)
    color = np.empty((res, res, 4), dtype=np.float32)
    color[..., :3] = np.clip(b, 0, 1).reshape(res, res, 1)
    color[..., 3] = (1.0 - union).reshape(res, res)
    return shells, color


def _rasterise_fin(strands: Strands, params: FurParams):
    """Strands rooted within one optical depth of the fin's plane, seen from the side (x across, z up).

    The slab is 1 / (density * mean root thickness) deep: looking through it a line of sight meets one
    hair on average, so the fin's roots are about 1 - 1/e covered, as fur seen edge-on looks.
    """
    res = params.resolution
    rows = fin_height_texels(params)
    scale = res / params.tile_size
    thickness = params.thickness_base.mean_hint(SPECS["thickness_base"])
    optical = 1.0 / max(params.density * thickness, 1e-300)
    depth = min(params.tile_size, max(optical, params.tile_size / res))
    near = np.flatnonzero(strands.root[:, 1] < depth)
    brightness = 1.0 - params.color_variation * strands.shade
    heights = (np.arange(rows) + 0.5) / rows * params.max_height
    cov = np.zeros(rows * res)
    wm = np.zeros(rows * res)
    wmt = np.zeros(rows * res)
    if len(near) and params.max_height > 0:
        sub = _take(strands, near)
        reach = sub.reach
        # One crossing per (strand, row): t at that row's height, x of the centre line there.
        row_of, who = np.nonzero(reach[None, :] >= heights[:, None])
        t = np.minimum(heights[row_of] / np.maximum(reach[who], 1e-300), 1.0)
        x = _center_x(sub, who, t) % params.tile_size * scale
        radius = (sub.thickness_base[who] + (sub.thickness_tip[who] - sub.thickness_base[who]) * t) * (0.5 * scale)
        live = radius > 0
        row_of, who, t, x, radius = row_of[live], who[live], t[live], x[live], radius[live]
        if len(who):
            for s, idx, w in _splat_1d(x, radius, res):
                flat = idx + row_of[s] * res
                cov += np.bincount(flat, w, rows * res)
                wb = w * brightness[near][who[s]]
                wm += np.bincount(flat, wb, rows * res)
                wmt += np.bincount(flat, wb * t[s], rows * res)
    fin = np.empty((rows, res, 4), dtype=np.float32)
    fallback_t = (np.arange(rows) + 0.5) / rows
    _resolve(cov.reshape(rows, res), wm.reshape(rows, res), wmt.reshape(rows, res), params, fallback_t, fin)
    return fin


def _center_x(s: Strands, who, t):
    """x of the centre line of strand ``who[i]`` at fraction ``t[i]`` (vectorised over pairs)."""
    along = s.length[who] * t
    angle = s.curl_phase[who] + 2 * np.pi * s.curl_turns[who] * t
    return (s.root[who, 0] + along * (np.sin(s.tilt[who]) * np.cos(s.azimuth[who]) - np.cos(s.tilt[who]) * s.shear[0])
            + s.curl_radius[who] * (np.cos(angle) - np.cos(s.curl_phase[who])))


def generate(params: FurParams, rng=None) -> FurTextures:
    """Generate shell slices, fin strip, colour map and lighting lookup for ``params``.

    Parameters
    ----------
    params : FurParams
    rng : int, numpy.random.Generator, numpy.random.SeedSequence or None
        Seed; the same parameters and seed give byte-identical arrays.

    Raises
    ------
    ValueError
        If the output would exceed ``params.memory_limit`` (checked before anything is allocated).
    """
    return run_steps(generate_steps(params, rng))


def generate_steps(params: FurParams, rng=None):
    """:func:`generate` in steps, for callers that must not block for long (the add-on's live rebake):
    a generator yielding the fraction done after placing the strands, after each chunk of slices and
    after the fin, and returning the FurTextures (the very same arrays as :func:`generate`'s)."""
    from .lut import anisotropic_lut

    _check_memory(params)
    strands = place_strands(params, rng)
    yield 0.1
    shells, color = yield from scaled(_shell_steps(strands, params), 0.1, 0.85)
    fin = _rasterise_fin(strands, params)
    yield 0.95
    lut = anisotropic_lut(size=params.lut_size, shininess=params.shininess)
    return FurTextures(shells=shells, fin=fin, color=color, lut=lut, strands=strands, params=params)
