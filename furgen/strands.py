"""The explicit strand model: blue-noise roots in a wrapping tile and a centre line per strand."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .params import SPECS, FurParams
from .steps import run_steps, scaled

__all__ = ["Strands", "place_strands", "place_strands_steps", "resolve_rng", "blue_noise", "blue_noise_steps", "mean_lean"]

# Order of the per-strand random streams: fixed, so adding a field never changes the others' draws.
_STREAMS = ("placement", "thickness_base", "thickness_tip", "length", "tilt", "azimuth",
            "curl_radius", "curl_turns", "curl_phase", "shade")


def resolve_rng(rng) -> np.random.SeedSequence:
    """One seed sequence from an int, a SeedSequence, a Generator or None."""
    if isinstance(rng, np.random.SeedSequence):
        return rng
    if isinstance(rng, np.random.Generator):
        return np.random.SeedSequence(int(rng.integers(0, 2**63)))
    if rng is None or isinstance(rng, (int, np.integer)):
        return np.random.SeedSequence(None if rng is None else int(rng))
    raise ValueError(f"rng={rng!r} must be an int, a numpy Generator, a SeedSequence or None")


@dataclass(frozen=True)
class Strands:
    """Strands of one tile; lengths in surface units, angles in radians, roots in [0, tile_size).

    ``shear`` (2,) is the strands' mean lean, tile-space offset per unit of height, taken out of every
    centre line: the textures hold hairs with no mean lean (only each hair's spread around it), and the
    coat puts the lean back as a shear of the shells along its direction field, which a repeating tile
    cannot carry. ``center`` and everything drawn from it see the sheared-back strands.
    """

    tile_size: float
    root: np.ndarray          # (n, 2)
    length: np.ndarray        # (n,) along the strand
    thickness_base: np.ndarray
    thickness_tip: np.ndarray
    tilt: np.ndarray
    azimuth: np.ndarray
    curl_radius: np.ndarray
    curl_turns: np.ndarray
    curl_phase: np.ndarray
    shade: np.ndarray
    shear: np.ndarray = field(default_factory=lambda: np.zeros(2))

    _PER_STRAND = ("root", "length", "thickness_base", "thickness_tip", "tilt", "azimuth",
                   "curl_radius", "curl_turns", "curl_phase", "shade")

    def __len__(self):
        return len(self.length)

    def take(self, indices) -> "Strands":
        """The strands at ``indices`` (repeats allowed), with the same tile and shear."""
        return _take(self, np.asarray(indices))

    @property
    def reach(self) -> np.ndarray:
        """Height of each tip above the skin."""
        return self.length * self._trig["cos_tilt"]

    def center(self, t) -> np.ndarray:
        """Centre line at fraction ``t`` of each strand's length: (n, m, 3) for t of shape (m,) or (n, m).

        x, y are not wrapped into the tile (a strand may cross its edge); z is the height above the skin.
        The helix winds in the tangent plane around an axis tilted by ``tilt`` towards ``azimuth``, so
        the height rises monotonically with t and every horizontal slice meets a strand at most once.
        The mean lean ``shear`` is taken out: x, y are offset by ``-z * shear``.
        """
        t = np.asarray(t, dtype=np.float64)
        if t.ndim == 1:
            t = np.broadcast_to(t, (len(self), len(t)))
        return np.stack(self._line(t, lambda a: a[:, None]), axis=-1)

    @cached_property
    def _trig(self) -> dict:
        """Each strand's sines and cosines, taken once for every slice and point that needs them."""
        return {"sin_tilt": np.sin(self.tilt), "cos_tilt": np.cos(self.tilt), "cos_azimuth": np.cos(self.azimuth),
                "sin_azimuth": np.sin(self.azimuth), "cos_phase": np.cos(self.curl_phase),
                "sin_phase": np.sin(self.curl_phase)}

    def _line(self, t, pick):
        """x, y, z of the centre line (see :meth:`center`) at ``t``, for the strands that ``pick`` takes
        out of each per-strand array (a column view of all of them, or a subset)."""
        trig = self._trig
        along = pick(self.length) * t
        lean = along * pick(trig["sin_tilt"])
        angle = pick(self.curl_phase) + 2 * np.pi * pick(self.curl_turns) * t
        radius = pick(self.curl_radius)
        x = pick(self.root[:, 0]) + lean * pick(trig["cos_azimuth"]) + radius * (np.cos(angle) - pick(trig["cos_phase"]))
        y = pick(self.root[:, 1]) + lean * pick(trig["sin_azimuth"]) + radius * (np.sin(angle) - pick(trig["sin_phase"]))
        z = along * pick(trig["cos_tilt"])
        return x - z * self.shear[0], y - z * self.shear[1], z

    def thickness(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return self.thickness_base[:, None] + (self.thickness_tip - self.thickness_base)[:, None] * t

    def at_height(self, h: float):
        """Where each strand crosses height ``h``: (indices of the strands that reach it, their t, xy
        wrapped into the tile (m, 2), diameter)."""
        reach = self.reach
        alive = (reach >= h) & (self.length > 0)
        if h <= 0:
            t = np.zeros(len(self))
        else:
            safe = np.where(alive, reach, 1.0)
            t = np.where(alive, np.minimum(h / safe, 1.0), 0.0)
        idx = np.flatnonzero(alive)
        tt = t[idx]
        x, y, _ = self._line(tt, lambda a: a[idx])
        xy = np.stack([x, y], axis=-1) % self.tile_size
        base = self.thickness_base[idx]
        return idx, tt, xy, base + (self.thickness_tip[idx] - base) * tt


def _take(s: Strands, idx) -> Strands:
    return Strands(s.tile_size, *(getattr(s, f)[idx] for f in Strands._PER_STRAND), shear=s.shear)


MAX_LEAN = math.tan(math.radians(80.0))   # the steepest mean lean shells can carry as a shear


def mean_lean(length, tilt, azimuth) -> np.ndarray:
    """Mean lean of strands, (2,): their summed sideways reach over their summed height, so one strand
    lying flat cannot make it infinite. Zero when the strands do not rise (a mean height under a
    millionth of their length), and at most MAX_LEAN long (tan 80 degrees): a coat leaning further
    keeps the rest of its lean in the textures."""
    total = float(np.sum(length))
    reach = float(np.sum(length * np.cos(tilt)))
    if total <= 0 or reach <= 1e-6 * total:
        return np.zeros(2)
    side = length * np.sin(tilt)
    lean = np.array([np.sum(side * np.cos(azimuth)), np.sum(side * np.sin(azimuth))]) / reach
    size = float(np.hypot(*lean))
    return lean * (MAX_LEAN / size) if size > MAX_LEAN else lean


def blue_noise(count: int, seed: np.random.SeedSequence) -> np.ndarray:
    """``count`` points in the unit torus with Poisson-disk spacing (no clumps, no grid); see
    :func:`blue_noise_steps`."""
    return run_steps(blue_noise_steps(count, seed))


def blue_noise_steps(count: int, seed: np.random.SeedSequence):
    """:func:`blue_noise` in steps, one round of dart throwing a step (yields the fraction done,
    returns the points).

    Parallel dart throwing on a cell grid (Wei 2008): cells small enough to hold one point, processed in
    phases whose cells are farther apart than the disk radius, so every candidate of a phase is checked
    against its neighbours at once. The radius is set to overshoot ``count`` slightly; the surplus is
    dropped at random and any shortfall filled with uniform points.
    """
    placement, trim = (np.random.default_rng(s) for s in seed.spawn(2))
    if count == 0:
        return np.zeros((0, 2))
    # A maximal Poisson-disk set of radius r holds about 0.69 / r^2 points per unit area; ask for a little more.
    r = math.sqrt(0.62 / count)
    g = math.ceil(math.sqrt(2.0) / r)
    reach = math.ceil(r * g)             # neighbour cells to check
    period = reach + 1                   # same-phase cells are >= reach cells apart
    g = math.ceil(g / period) * period
    cell = 1.0 / g
    px = np.full(g * g, np.nan)
    py = np.full(g * g, np.nan)
    ii, jj = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    di, dj = (np.array(d)[None, :] for d in zip(*[(a, b) for a in range(-reach, reach + 1)
                                                    for b in range(-reach, reach + 1) if a or b]))
    wrap = np.arange(-reach, g + reach) % g   # cell index on the torus, looked up rather than divided
    phases = []   # each phase's cells (flat) and, per cell, its neighbour cells on the torus
    for a in range(period):
        for b in range(period):
            ci, cj = ii[a::period, b::period].ravel(), jj[a::period, b::period].ravel()
            phases.append((ci, cj, ci * g + cj, wrap[ci[:, None] + di + reach] * g + wrap[cj[:, None] + dj + reach]))
    r2 = r * r

    def clear(cx, cy, near):
        """Candidates that no placed neighbour is within r of (candidates x neighbour cells at once)."""
        dx = np.abs(cx[:, None] - px[near])
        dy = np.abs(cy[:, None] - py[near])
        dx = np.minimum(dx, 1.0 - dx)
        dy = np.minimum(dy, 1.0 - dy)
        return ~(dx * dx + dy * dy < r2).any(axis=1)   # NaN neighbours compare False: no conflict

    with ThreadPoolExecutor(2) as pool:
        for round_ in range(10):
            for ci, cj, flat, around in phases:
                empty = np.isnan(px[flat])
                ci, cj, flat, near = ci[empty], cj[empty], flat[empty], around[empty]
                if not len(ci):
                    continue
                cx = (ci + placement.random(len(ci))) * cell
                cy = (cj + placement.random(len(ci))) * cell
                # a phase's cells never neighbour each other, so its candidates are checked in two
                # halves at once, each against the points placed before this phase
                if len(ci) >= 1024:
                    half = len(ci) // 2
                    late = pool.submit(clear, cx[half:], cy[half:], near[half:])
                    ok = np.concatenate([clear(cx[:half], cy[:half], near[:half]), late.result()])
                else:
                    ok = clear(cx, cy, near)
                px[flat[ok]] = cx[ok]
                py[flat[ok]] = cy[ok]
            yield (round_ + 1) / 10
    px, py = px.reshape(g, g), py.reshape(g, g)
    have = ~np.isnan(px)
    pts = np.stack([px[have], py[have]], axis=1)
    if len(pts) >= count:
        keep = np.sort(trim.permutation(len(pts))[:count])
        return pts[keep]
    extra = trim.random((count - len(pts), 2))
    return np.concatenate([pts, extra])


def place_strands(params: FurParams, rng=None, shear=None) -> Strands:
    """Place ``params.strand_count`` strands in one tile and draw their per-strand parameters.

    Parameters
    ----------
    params : FurParams
    rng : int, numpy.random.Generator, numpy.random.SeedSequence or None
        The same seed gives the same strands, bit for bit.
    shear : (2,) array or None
        The lean taken out of the centre lines (default: the strands' own :func:`mean_lean`); strand
        sets that one coat shears alike (its variants) take out the same.
    """
    return run_steps(place_strands_steps(params, rng, shear))


def place_strands_steps(params: FurParams, rng=None, shear=None):
    """:func:`place_strands` in steps (yields the fraction done, returns the Strands)."""
    seeds = dict(zip(_STREAMS, resolve_rng(rng).spawn(len(_STREAMS))))
    n = params.strand_count
    uv = yield from scaled(blue_noise_steps(n, seeds["placement"]), 0.0, 0.9)
    draw = lambda name: getattr(params, name).sample(SPECS[name], uv, np.random.default_rng(seeds[name]))  # noqa: E731
    tile = params.tile_size
    length = draw("length") * params.max_height
    tilt = np.radians(draw("tilt"))
    azimuth = np.radians(draw("azimuth"))
    return Strands(
        tile_size=tile,
        root=uv * tile,
        length=length,
        thickness_base=draw("thickness_base"),
        thickness_tip=draw("thickness_tip"),
        tilt=tilt,
        azimuth=azimuth,
        curl_radius=draw("curl_radius"),
        curl_turns=draw("curl_turns"),
        curl_phase=np.random.default_rng(seeds["curl_phase"]).uniform(0, 2 * np.pi, n),
        shade=draw("shade"),
        shear=mean_lean(length, tilt, azimuth) if shear is None else np.asarray(shear, dtype=np.float64).reshape(2),
    )
