"""Strand parameters that vary over the body: a few strand sets (variants) baked at levels of surface maps.

A tiling texture holds one strand set, so a parameter read from a surface map (:meth:`Param.surface`)
cannot vary inside one. A coat bakes a few sets instead, each with its mapped parameters fixed at one
level of their map, and each skin point draws the variants its map values fall between, blended
linearly: the map is interpolated over the faces, so the blend is continuous and shows no seam. One map
is one axis of variants; two maps make a grid of them.

How many levels an axis gets is read from the map (model only what a scene requires):

- a map with one value: one level, and the coat is byte for byte the coat with that value fixed;
- a map with at most ``most`` distinct values (counted in steps of 1/255, as a painted map holds them):
  exactly those values, so each painted value shows its own strands, unblended away from its border;
- a smoother map: ``smooth`` levels spread evenly over the map's actual range.

One map may have up to :data:`MOST_VARIANTS` levels; two maps two each. Every variant shares the strands'
roots and every unmapped draw (FurGen's per-parameter random streams), so variants differ only in what
the maps set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import SPECS, FurParams, Param

__all__ = ["MOST_VARIANTS", "MOST_MAPS", "SMOOTH_LEVELS", "VariantPlan", "axis_levels", "plan", "fractional_index",
           "blend_weights", "mapped", "variant_params", "strand_sets", "common_shear"]

MOST_VARIANTS = 4    # strand sets a coat bakes at most (texture memory and shader taps grow with each)
MOST_MAPS = 2        # distinct surface maps a coat reads at most (two levels each)
SMOOTH_LEVELS = 3    # levels of one smooth map: its ends and its middle


def _map_values(values, what) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.size == 0:
        raise ValueError(f"{what}: the map has no values (a surface without vertices?)")
    if not np.isfinite(v).all():
        raise ValueError(f"{what}: the map holds NaN or infinite values")
    if v.min() < 0.0 or v.max() > 1.0:
        raise ValueError(f"{what}: map values must lie in [0, 1], got {v.min():g} to {v.max():g}")
    return v


def axis_levels(values, most=MOST_VARIANTS, smooth=SMOOTH_LEVELS, what="map") -> np.ndarray:
    """The levels (K,) float64, ascending, at which one map's variants are baked (see the module's text)."""
    v = _map_values(values, what)
    codes = np.rint(v * 255.0).astype(np.int64)
    distinct, group = np.unique(codes, return_inverse=True)
    if len(distinct) <= most:
        # each painted value itself (its mean if it varies within its 1/255 step)
        low, high = np.full(len(distinct), np.inf), np.full(len(distinct), -np.inf)
        np.minimum.at(low, group, v)
        np.maximum.at(high, group, v)
        return np.where(low == high, low, np.bincount(group, weights=v) / np.bincount(group))
    return np.linspace(v.min(), v.max(), max(2, min(smooth, most)))


def fractional_index(values, levels) -> np.ndarray:
    """Where each map value falls among ``levels``: (n,) float64 in [0, K - 1], linear between levels."""
    lv = np.asarray(levels, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64).ravel()
    if len(lv) < 2:
        return np.zeros(len(v))
    return np.interp(v, lv, np.arange(len(lv), dtype=np.float64))


def blend_weights(index, shape) -> np.ndarray:
    """Each variant's weight at points with fractional grid coordinates ``index`` (n, 2): (n, K) for the
    grid ``shape`` (Ka, Kb), variant k = i * Kb + j, bilinear (tent) weights that sum to 1."""
    idx = np.asarray(index, dtype=np.float64).reshape(-1, 2)
    ka, kb = shape
    wa = np.maximum(0.0, 1.0 - np.abs(idx[:, :1] - np.arange(ka)[None, :]))   # (n, Ka)
    wb = np.maximum(0.0, 1.0 - np.abs(idx[:, 1:] - np.arange(kb)[None, :]))   # (n, Kb)
    return (wa[:, :, None] * wb[:, None, :]).reshape(len(idx), ka * kb)


@dataclass(frozen=True)
class VariantPlan:
    """The levels of each map axis (a tuple of ascending arrays; empty: nothing is mapped)."""

    levels: tuple = ()

    @property
    def shape(self) -> tuple:
        """(Ka, Kb): levels on the first and second map (1 where there is none)."""
        sizes = [len(lv) for lv in self.levels] + [1, 1]
        return sizes[0], sizes[1]

    @property
    def count(self) -> int:
        ka, kb = self.shape
        return ka * kb

    def level(self, k: int) -> tuple:
        """The map levels variant ``k`` is baked at, one per axis."""
        ka, kb = self.shape
        if not 0 <= k < ka * kb:
            raise ValueError(f"variant={k!r} is out of range: allowed 0 to {ka * kb - 1}")
        i, j = divmod(k, kb)
        return tuple(float(lv[n]) for lv, n in zip(self.levels, (i, j)))

    def index(self, axis_values) -> np.ndarray:
        """Fractional grid coordinates (n, 2) float32 of points whose map values are ``axis_values`` (one
        (n,) array per axis)."""
        cols = [fractional_index(v, lv) for v, lv in zip(axis_values, self.levels)]
        n = len(cols[0]) if cols else 0
        out = np.zeros((n, 2), np.float32)
        for a, c in enumerate(cols):
            out[:, a] = c
        return out

    def to_json(self) -> list:
        return [[float(x) for x in lv] for lv in self.levels]


def plan(axis_values, names=None) -> VariantPlan:
    """The variants for maps with these values at the skin's points (a list of arrays, one per distinct
    map, at most :data:`MOST_MAPS`; ``names`` label them in errors)."""
    names = list(names or [f"map {n + 1}" for n in range(len(axis_values))])
    if len(axis_values) > MOST_MAPS:
        raise ValueError(f"{len(axis_values)} different surface maps ({', '.join(names)}); allowed at most {MOST_MAPS}: "
                         f"let parameters share a map")
    if len(axis_values) == 2:
        return VariantPlan(tuple(axis_levels(v, most=2, smooth=2, what=n) for v, n in zip(axis_values, names)))
    return VariantPlan(tuple(axis_levels(v, what=n) for v, n in zip(axis_values, names)))


def mapped(params: FurParams) -> dict:
    """{parameter name: map source} of ``params``' Surface Map parameters, in SPECS order."""
    return {name: getattr(params, name).source for name, spec in SPECS.items()
            if spec.per_strand and getattr(params, name).kind == "surface"}


def _seven(v: float) -> float:
    return float(f"{v:.7g}")   # as a fixed value crosses from the add-on's float settings


def variant_params(params: FurParams, axes: dict, variant_plan: VariantPlan, k: int) -> FurParams:
    """``params`` with each Surface Map parameter fixed at variant ``k``'s level of its map: low + (high -
    low) level, rounded to 7 significant digits like any fixed value. ``axes``: {parameter: axis number}."""
    levels = variant_plan.level(k)
    changes = {}
    for name in mapped(params):
        if name not in axes:
            raise ValueError(f"{name} is a Surface Map parameter with no map axis")
        p = getattr(params, name)
        spec = SPECS[name]
        value = p.a + (p.b - p.a) * levels[axes[name]]
        changes[name] = Param.fixed(min(max(_seven(value), spec.low), spec.high))
    return params.replace(**changes)


def strand_sets(params: FurParams, axes: dict, variant_plan: VariantPlan, rng) -> tuple:
    """The strand sets a coat bakes and the one lean they all take out: ([FurParams, one a variant], shear
    or None). ``params`` itself when nothing is mapped."""
    if not mapped(params):
        return [params], None
    sets = [variant_params(params, axes, variant_plan, k) for k in range(variant_plan.count)]
    return sets, common_shear(sets, rng)


def common_shear(variants, rng) -> np.ndarray | None:
    """The one lean every variant's textures take out (the coat shears its shells by one lean): the mean
    of their own mean leans, or None when they lean alike (only a mapped tilt changes it)."""
    from .strands import place_strands
    if len(variants) < 2 or all(v.tilt == variants[0].tilt for v in variants):
        return None
    # (fewer strands than the coat's: a mean lean needs no more, and the placement is what costs)
    shears = [place_strands(v.replace(density=min(v.density, _LEAN_SAMPLE / v.tile_size ** 2)), rng).shear for v in variants]
    return np.mean(shears, axis=0)


_LEAN_SAMPLE = 20000.0   # strands a tile, to measure a mean lean
