"""Rasterise strands into shell slices, a fin strip and a colour-variation map."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .params import SPECS, FurParams
from .steps import run_steps, scaled
from .strands import Strands, _take, place_strands_steps

__all__ = ["FurTextures", "generate", "generate_steps", "estimate_bytes", "shell_heights", "fin_height_texels"]

# Elements of footprint work per block: bounds the working memory (about 80 bytes an element).
_BLOCK = 1 << 20
_BIG_RADIUS = 256.0  # texels; beyond this the ramp's grid sum equals its integral to < 0.1 %
WORKERS = 2          # threads rasterising slices at once; the result does not depend on it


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
    working = min(WORKERS, _slice_chunk(params)) * _BLOCK * 80 + 3 * 8 * _slice_chunk(params) * res * res   # a chunk's sums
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
    """Yield (strand indices, texels a strand, flat texel index, coverage weight) blocks for discs at
    texel coordinates: each block's entries run strand by strand, ``per`` of them a strand.

    Each strand's weights sum to pi r^2 exactly (its true area in texels), whatever its size or position.
    """
    a, K = _ramp(r)
    K = np.minimum(K, res // 2 + 1)
    mass = np.pi * r * r
    for k in np.unique(K):
        sel = np.flatnonzero(K == k)
        o = np.arange(-k + 1, k + 1, dtype=np.float64)
        offsets = np.arange(-k + 1, k + 1, dtype=np.int64)
        per_strand = (2 * k) ** 2
        rows = 2 * k if per_strand <= _BLOCK else max(1, _BLOCK // (2 * k))
        step = max(1, _BLOCK // per_strand)
        for s0 in range(0, len(sel), step):
            s = sel[s0:s0 + step]
            bx = np.floor(cx[s] - 0.5)
            by = np.floor(cy[s] - 0.5)
            ix = _wrap(bx.astype(np.int64)[:, None] + offsets, res)
            iy = _wrap(by.astype(np.int64)[:, None] + offsets, res) * res
            whole = rows == 2 * k
            if whole:
                # Strands run along the last axis while the footprint is computed (numpy's inner loops
                # are then long), and are moved to the front once, for the per-strand sum and the
                # strand-by-strand order of the entries.
                dx = bx + o[:, None] + 0.5 - cx[s]                 # (2k, n)
                dy = by + o[:, None] + 0.5 - cy[s]
                d = np.square(dy)[:, None, :] + np.square(dx)[None, :, :]
                w = _clip01(np.subtract(a[s], np.sqrt(d, out=d), out=d))
                if k == 1:   # sub-texel discs: separable tent, exact centroid
                    small = r[s] * r[s] < 1.0 / 3.0
                    if small.any():
                        tent = _clip01(1.0 - np.abs(dy))[:, None, :] * _clip01(1.0 - np.abs(dx))[None, :, :]
                        w[:, :, small] = tent[:, :, small]
                w = np.ascontiguousarray(w.transpose(2, 0, 1))
                w *= (mass[s] / w.sum(axis=(1, 2)))[:, None, None]
                idx = iy[:, :, None] + ix[:, None, :]
                yield s, per_strand, idx.ravel(), w.ravel()
            else:  # a huge disc: row blocks, and the ramp's integral is exact enough to skip renormalising
                dx = bx[:, None] + o + 0.5 - cx[s][:, None]          # (n, 2k)
                dy = by[:, None] + o + 0.5 - cy[s][:, None]
                ak = a[s][:, None, None]
                for r0 in range(0, 2 * k, rows):
                    d = np.sqrt(dy[:, r0:r0 + rows, None] ** 2 + dx[:, None, :] ** 2)
                    w = _clip01(np.subtract(ak, d, out=d))
                    idx = iy[:, r0:r0 + rows, None] + ix[:, None, :]
                    yield s, w.shape[1] * w.shape[2], idx.ravel(), w.ravel()


def _wrap(i, res):
    """``i % res`` for texel indices within one tile of [0, res), in place: a compare, not a division."""
    i[i < 0] += res
    i[i >= res] -= res
    return i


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
    texels take their layer's mean hair colour so that filtering shows no dark fringes. Only covered
    texels are computed one by one (most of a slice is empty); the rest take their layer's value at once.
    """
    root = np.asarray(params.root_color, dtype=np.float32)
    tip = np.asarray(params.tip_color, dtype=np.float32)
    total = cov.sum(axis=1)
    mean_b = np.where(total > 0, wm.sum(axis=1) / np.maximum(total, 1e-300), 1.0 - 0.5 * params.color_variation)
    mean_tb = np.where(total > 0, wmt.sum(axis=1) / np.maximum(total, 1e-300), mean_b * fallback_t)
    covered = np.flatnonzero(cov > 0)
    cov_c = cov.ravel()[covered]
    # float64 quotients rounded once to float32, then the same float32 arithmetic for either kind of texel
    b = (wm.ravel()[covered] / cov_c).astype(np.float32)
    tb = (wmt.ravel()[covered] / cov_c).astype(np.float32)
    empty_b = mean_b.astype(np.float32)
    empty_tb = mean_tb.astype(np.float32)
    empty = np.zeros((len(cov), 4), dtype=np.float32)
    texel = np.empty((len(covered), 4), dtype=np.float32)
    for c in range(3):
        for value, bb, tt in ((texel[:, c], b, tb), (empty[:, c], empty_b, empty_tb)):
            channel = bb * root[c]
            channel += (tip[c] - root[c]) * tt
            value[:] = _clip01(channel)
    np.minimum(cov_c.astype(np.float32), 1.0, out=texel[:, 3])
    # an RGBA texel moved as one 16-byte item: a fill and a scatter of whole texels, not of channels
    whole = out.reshape(len(cov), -1).view(np.complex128)
    whole[:] = empty.view(np.complex128)
    whole.reshape(-1)[covered] = texel.view(np.complex128)[:, 0]


def _slice_sums(strands: Strands, height, brightness, scale, res):
    """Per-texel sums of one slice, each (texels,) float64: coverage w, w * brightness and
    w * brightness * t over the strands crossing ``height``."""
    who, t, xy, diameter = strands.at_height(height)
    xy = xy * scale
    radius = diameter * (0.5 * scale)
    live = radius > 0
    who, t, xy, radius = who[live], t[live], xy[live], radius[live]
    if not len(who):
        return np.zeros(res * res), np.zeros(res * res), np.zeros(res * res)
    blocks = list(_splat_2d(xy[:, 0], xy[:, 1], radius, res))
    flat = np.concatenate([b[2] for b in blocks])
    w = np.concatenate([b[3] for b in blocks])
    per_entry = lambda values: np.concatenate([np.repeat(values[b[0]], b[1]) for b in blocks])  # noqa: E731
    cov = np.bincount(flat, w, res * res)
    w *= per_entry(brightness[who])
    wm = np.bincount(flat, w, res * res)
    w *= per_entry(t)
    return cov, wm, np.bincount(flat, w, res * res)


def _rasterise_shells(strands: Strands, params: FurParams):
    return run_steps(_shell_steps(strands, params))


def _shell_steps(strands: Strands, params: FurParams):
    """The shell slices and colour map, a slice a step (yields the fraction done).

    Slices are independent until the colour map's union, so ``WORKERS`` threads take one each (numpy
    lets go of the interpreter in the heavy calls); a slice's sums stay within its own texels, small
    enough to stay in cache. The union and the colour sums fold in a chunk of slices at a time, in
    slice order, so the result is the same bytes whatever the threads' timing.
    """
    res = params.resolution
    texels = res * res
    scale = res / params.tile_size
    heights = shell_heights(params)
    fallback_t = heights / max(params.max_height, 1e-300)
    brightness = 1.0 - params.color_variation * strands.shade
    shells = np.empty((params.shells, res, res, 4), dtype=np.float32)
    union = np.zeros(texels)  # running product of transparency
    union[:] = 1.0
    bright_sum = np.zeros(texels)
    cov_sum = np.zeros(texels)
    chunk = _slice_chunk(params)

    def one_slice(k):   # the slice's sums (coverage w, w * brightness, w * brightness * t), resolved
        sums = _slice_sums(strands, heights[k], brightness, scale, res)
        _resolve(*(a[None] for a in sums), params, fallback_t[k:k + 1], shells[k].reshape(1, texels, 4))
        return sums

    with ThreadPoolExecutor(WORKERS) as pool:
        for k0 in range(0, params.shells, chunk):
            k1 = min(params.shells, k0 + chunk)
            work = [pool.submit(one_slice, k) for k in range(k0, k1)]
            try:
                for k, slice_done in enumerate(work, start=k0 + 1):
                    slice_done.result()
                    yield k / params.shells
            finally:   # abandoned (a newer rebake took over) or failed: start nothing more
                for w in work:
                    w.cancel()
            cov = [w.result()[0] for w in work]
            wm = [w.result()[1] for w in work]
            del work
            # the chunk's transparency product and sums, row by row as a reduction over its layers
            # takes them (numpy's own reduction over the first axis is slow), then folded into the totals
            clear, bright, covered = _clip01(1.0 - cov[0]), wm[0].copy(), cov[0].copy()
            for j in range(1, k1 - k0):
                clear *= _clip01(1.0 - cov[j])
                bright += wm[j]
                covered += cov[j]
            union *= clear
            bright_sum += bright
            cov_sum += covered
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


def generate(params: FurParams, rng=None, shear=None) -> FurTextures:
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

    ``shear`` (2,), optional: the lean taken out of the textures (default: the strands' own mean lean;
    see :func:`furgen.place_strands`).
    """
    return run_steps(generate_steps(params, rng, shear))


def generate_steps(params: FurParams, rng=None, shear=None):
    """:func:`generate` in steps, for callers that must not block for long (the add-on's live rebake):
    a generator yielding the fraction done after placing the strands, after each chunk of slices and
    after the fin, and returning the FurTextures (the very same arrays as :func:`generate`'s)."""
    from .lut import anisotropic_lut

    _check_memory(params)
    strands = yield from scaled(place_strands_steps(params, rng, shear), 0.0, 0.1)
    shells, color = yield from scaled(_shell_steps(strands, params), 0.1, 0.85)
    fin = _rasterise_fin(strands, params)
    yield 0.95
    lut = anisotropic_lut(size=params.lut_size, shininess=params.shininess)
    return FurTextures(shells=shells, fin=fin, color=color, lut=lut, strands=strands, params=params)
