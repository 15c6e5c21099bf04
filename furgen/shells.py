"""Which shells a coat draws and what each stands for: fixed slice heights, a nested drawing order, and
fractional counts that change continuously (no shell pops in or re-spaces the others).

Shells sit at the heights of the baked slices, ``(j + 1) / slices`` of the fur height, and show their
own slice j. A coat that draws ``c`` shells (``c`` may be fractional) draws a prefix of one fixed order
over the slices, so a count step only adds or removes the next shell of that order.

Each drawn shell stands for the slices from just above the next lower drawn shell up to its own: its
*weight* is their number. The shell coming in (the fractional part ``f`` of ``c``) takes ``f`` of its
slices from the shell above it, so weights move continuously and always sum to ``slices``. A shell
shows its own slice, and for the rest of its slices their share of the coat's whole transmittance
``T`` (``T ** fill``), where the share is their part of the coat's mean optical depth: coverage goes
where the slices hold it (low on the hair, where hairs are thick), whatever the count.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["draw_order", "shell_weights", "shell_fills", "needed_shells", "slice_of_height", "stable_count",
           "slice_depths", "slice_depths_8bit"]


def _check_slices(slices) -> int:
    try:
        n = int(slices)
    except (TypeError, ValueError):
        raise ValueError(f"slices={slices!r} must be a whole number from 1 to 256") from None
    if n != slices or not 1 <= n <= 256:
        raise ValueError(f"slices={slices!r} is out of range: allowed a whole number from 1 to 256")
    return n


def draw_order(slices: int) -> np.ndarray:
    """The order in which shells are added: (slices,) int64, a permutation of 0 … slices - 1.

    Farthest-point order over the slice heights 1 … slices (in slice units) with the skin (height 0)
    already present: each next shell sits where the largest gap of the shells so far is, the lower of
    two equal candidates first. The top slice comes first, so the fur's full height shows at any count;
    for a power of two the first 2^k shells are exactly the evenly spaced ones.
    """
    n = _check_slices(slices)
    heights = np.arange(1, n + 1, dtype=np.float64)
    gap = heights.copy()              # distance of each slice to the nearest chosen one (or the skin)
    order = np.empty(n, dtype=np.int64)
    for k in range(n):                # one step a shell (at most 256): not a loop over texels or vertices
        j = int(np.argmax(gap))       # argmax takes the first of equal gaps: the lower slice
        order[k] = j
        np.minimum(gap, np.abs(heights - heights[j]), out=gap)
        gap[j] = -1.0
    return order


def _check_count(count) -> float:
    c = float(count)
    if not math.isfinite(c) or c <= 0:
        raise ValueError(f"count={count!r} must be a number above 0")
    return c


def _groups(count, drawn: int, slices: int):
    """For the ``drawn`` shells in drawing order: their slice, the slice of the next lower active shell
    (-1: the skin), whether each is the one coming in, and its fraction."""
    n = _check_slices(slices)
    c = _check_count(count)
    drawn = int(drawn)
    sigma = draw_order(n)[:drawn]
    rank = np.arange(drawn)
    whole = math.floor(c + 1e-9)
    frac = c - whole if c - whole > 1e-9 else 0.0
    active = (rank < whole) | ((rank == whole) & (frac > 0))
    incoming = (rank == whole) & (frac > 0)
    below = np.full(drawn, -1, dtype=np.int64)
    act = np.flatnonzero(active)
    by_slice = act[np.argsort(sigma[act])]
    below[by_slice[1:]] = sigma[by_slice[:-1]]
    below_rank = np.full(drawn, -1, dtype=np.int64)
    below_rank[by_slice[1:]] = by_slice[:-1]
    return sigma, below, below_rank, active, incoming, frac


def shell_weights(count, drawn: int, slices: int) -> np.ndarray:
    """Slices each of ``drawn`` shells (in drawing order) stands for when ``count`` are wanted.

    A whole shell: the slices from above the next lower active shell up to its own. The shell coming in
    (rank floor(count), fraction f): f of its own run, the rest staying with the shell above it.
    Shells past the count (kept for a stable topology) weigh 0. The weights sum to ``slices``.
    """
    sigma, below, below_rank, active, incoming, f = _groups(count, drawn, slices)
    gap = np.where(active, sigma - below, 0).astype(np.float64)
    w = np.where(incoming, f * gap, gap)
    upper = np.flatnonzero(active & (below_rank >= 0))
    inherits = upper[incoming[below_rank[upper]]]
    w[inherits] += (1 - f) * gap[below_rank[inherits]]
    return w


def slice_depths(coverage: np.ndarray) -> np.ndarray:
    """Mean optical depth of each slice, -ln(1 - a) averaged over its texels: (slices,) float64 from
    coverage (slices, H, W) in [0, 1]. Transmittance is floored at 1e-4, as the shader floors it."""
    a = np.asarray(coverage, dtype=np.float64)
    return -np.log(np.maximum(1.0 - a, 1e-4)).reshape(len(a), -1).mean(axis=1)


def slice_depths_8bit(codes: np.ndarray) -> np.ndarray:
    """:func:`slice_depths` of coverage stored as 8-bit codes (slices, H, W) uint8, coverage = code / 255:
    a histogram per slice against the 256 possible depths, so no logarithm runs per texel."""
    c = np.asarray(codes)
    if c.dtype != np.uint8:
        raise ValueError(f"codes must be uint8, got {c.dtype}")
    n = len(c)
    flat = c.reshape(n, -1)
    counts = np.bincount((np.arange(n, dtype=np.int64)[:, None] * 256 + flat).ravel(), minlength=n * 256)
    depth = -np.log(np.maximum(1.0 - np.arange(256) / 255.0, 1e-4))
    return counts.reshape(n, 256) @ depth / max(flat.shape[1], 1)


def shell_fills(count, drawn: int, slices: int, depths) -> np.ndarray:
    """Exponent of the coat's transmittance T that each shell carries for the slices it stands for
    other than its own: their share of the coat's total mean optical depth ``depths`` (slices,)."""
    sigma, below, below_rank, active, incoming, f = _groups(count, drawn, slices)
    d = np.asarray(depths, dtype=np.float64)
    total = d.sum()
    if total <= 0:
        return np.zeros(len(sigma))
    cum = np.concatenate([[0.0], np.cumsum(d)])          # cum[j + 1] = depth of slices 0 … j
    others = np.where(active, cum[sigma] - cum[below + 1], 0.0)          # slices below + 1 … sigma - 1
    whole_run = np.where(active, cum[sigma + 1] - cum[below + 1], 0.0)   # … including its own
    fill = np.where(incoming, f * others, others)
    upper = np.flatnonzero(active & (below_rank >= 0))
    inherits = upper[incoming[below_rank[upper]]]
    fill[inherits] += (1 - f) * whole_run[below_rank[inherits]]
    return fill / total


def slice_of_height(height, slices: int) -> np.ndarray:
    """The slice a shell at relative height ``height`` (0 skin … 1 top) shows: ``round(h * slices) - 1``."""
    n = _check_slices(slices)
    return np.rint(np.asarray(height, dtype=np.float64) * n).astype(np.int64) - 1


def needed_shells(height, max_length, focal_pixels, distance, pixels_per_shell, min_shells, max_shells):
    """Shells wanted so that neighbours sit ``pixels_per_shell`` apart on screen (fractional).

    The fur's projected height is ``height * max_length * focal_pixels / distance`` pixels for the skin
    point nearest the camera; the count is that over ``pixels_per_shell``, clamped to
    [``min_shells``, ``max_shells``]. The coat's node tree computes the same expression.
    """
    pixels = height * max_length * focal_pixels / np.maximum(distance, 1e-6)
    return np.clip(pixels / pixels_per_shell, min_shells, max_shells)


def stable_count(counts, slices: int) -> int:
    """Shells to build so that every frame's fractional count fits: ceil of the largest, within 1 … slices."""
    n = _check_slices(slices)
    c = np.asarray(counts, dtype=np.float64)
    if c.size == 0 or not np.isfinite(c).all():
        raise ValueError("counts must be a non-empty list of finite numbers")
    return int(min(max(math.ceil(float(c.max()) - 1e-6), 1), n))
