"""A coat's look baked into plain RGBA textures for engines that read only a base colour and an alpha
(glTF's metallic-roughness material): what Pelt's node materials compute per texel, per drawn shell.

Base colour is sRGB-encoded and alpha straight, as glTF stores them. The view-dependent parts cannot
travel: the sheen becomes its average over all light and view directions, and the materials' fades by
angle are left out.
"""

from __future__ import annotations

import math

import numpy as np

from .lut import _check

# transmittances are floored above 0 exactly as the materials floor them (0 opacity at weight 0)
_T_FLOOR = 1e-4


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] to the sRGB transfer curve (IEC 61966-2-1), values clamped to [0, 1]."""
    c = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """The sRGB transfer curve undone: display-encoded values to linear light, in the array's own
    precision (no clamping: callers clamp where their values may leave [0, 1])."""
    return np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4)


def _hemisphere(count):
    """``count`` directions spread evenly over the upper hemisphere (+Z), equal solid angle each."""
    i = np.arange(count) + 0.5
    z = 1.0 - i / count                                   # uniform in z: equal areas
    phi = i * math.pi * (3.0 - math.sqrt(5.0))            # golden angle
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def sheen_average(lut: np.ndarray, tilt: float, samples: int = 512) -> float:
    """The sheen lobe (primary + half the secondary, as the lights group reads it) averaged over every
    light and view direction above the skin, for hairs at ``tilt`` radians from the skin normal: lights
    weighted by the irradiance they give (N.L) and views by the skin's visible area (N.V). This is the
    part of the live material's relit sheen colour that does not depend on where the viewer is."""
    lut = np.asarray(lut)
    if lut.ndim != 3 or lut.shape[2] < 3:
        raise ValueError(f"lut has shape {lut.shape}; expected (size, size, 4) from furgen.anisotropic_lut")
    tilt = _check(tilt, "tilt", 0.0, math.pi / 2)
    samples = _check(samples, "samples", 16, 4096, whole=True)
    d = _hemisphere(samples)
    tangent = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    t_dot = d @ tangent                                   # T.L for the lights, T.V for the views alike
    size = lut.shape[0]
    index = np.clip(np.floor((t_dot + 1.0) * 0.5 * size).astype(np.int64), 0, size - 1)
    lobe = lut[..., 1] + 0.5 * lut[..., 2]                # rows: T.V, columns: T.L
    table = lobe[index[:, None], index[None, :]]          # [view, light]
    w = d[:, 2]
    return float((table * w[:, None] * w[None, :]).sum() / (w.sum() ** 2))


def _colour(root, tip, height, self_shadow, brightness, sheen):
    """Linear colour at relative ``height`` (array): root to tip, darker towards the root, per-hair
    ``brightness``, plus the averaged sheen (``sheen`` = strength x average), as the shading group does."""
    root = np.asarray(root, np.float64)[:3]
    tip = np.asarray(tip, np.float64)[:3]
    h = np.asarray(height, np.float64)[..., None]
    shade = self_shadow + (1.0 - self_shadow) * h
    return (root + (tip - root) * h) * shade * np.asarray(brightness, np.float64)[..., None] + sheen * shade


def _look(root, tip, self_shadow, sheen):
    _check(self_shadow, "self_shadow", 0.0, 1.0)
    _check(sheen, "sheen", 0.0, 100.0)
    for name, c in (("root", root), ("tip", tip)):
        c = np.asarray(c, np.float64)
        if c.shape[0] < 3 or not np.isfinite(c[:3]).all() or (c[:3] < 0).any():
            raise ValueError(f"{name}={tuple(c)} must be a linear RGB colour with components >= 0")


def shell_texture(coverage, union, brightness, *, weight, fill, height, slices, root, tip, self_shadow,
                  sheen=0.0) -> np.ndarray:
    """One drawn shell as RGBA (res, res, 4) float32 in [0, 1].

    coverage, union, brightness : (res, res) arrays: the shell's own slice, the colour map's alpha (the
        union of every slice) and its red channel (per-hair brightness).
    weight, fill : the shell's ``pelt_weight`` and ``pelt_fill`` (see furgen.shells).
    height : the shell's relative height, (j + 1) / slices for slice j.
    sheen : sheen strength times ``sheen_average`` of the coat's lookup texture.

    Alpha = 1 - (1 - a)^min(w, 1) (1 - union)^fill, and the colour is taken at the middle of the slices
    the shell stands for: the shell materials' own formulas.
    """
    slices = _check(slices, "slices", 1, 4096, whole=True)
    weight = _check(weight, "weight", 0.0, 4096.0)
    fill = _check(fill, "fill", 0.0, 4096.0)
    height = _check(height, "height", 0.0, 1.0)
    _look(root, tip, self_shadow, sheen)
    a = np.asarray(coverage, np.float64)
    own = np.power(np.maximum(1.0 - a, _T_FLOOR), min(weight, 1.0))
    rest = np.power(np.maximum(1.0 - np.asarray(union, np.float64), _T_FLOOR), fill)
    alpha = np.clip(1.0 - own * rest, 0.0, 1.0)
    middle = max(height - max(weight - 1.0, 0.0) / (2.0 * slices), 0.0)
    rgb = _colour(root, tip, np.full(a.shape, middle), self_shadow, brightness, sheen)
    return np.ascontiguousarray(np.concatenate([srgb_encode(rgb), alpha[..., None]], axis=-1), np.float32)


def fin_texture(fin, brightness, *, root, tip, self_shadow, sheen=0.0) -> np.ndarray:
    """The fin strip (rows from the skin up, alpha = coverage) as RGBA float32 in [0, 1], coloured root
    to tip by row like the fin material (mean per-hair ``brightness``, a number)."""
    fin = np.asarray(fin, np.float64)
    if fin.ndim != 3 or fin.shape[2] != 4:
        raise ValueError(f"fin has shape {fin.shape}; expected (height, width, 4)")
    brightness = _check(brightness, "brightness", 0.0, 1.0)
    _look(root, tip, self_shadow, sheen)
    rows = fin.shape[0]
    height = np.broadcast_to(((np.arange(rows) + 0.5) / rows)[:, None], fin.shape[:2])
    rgb = _colour(root, tip, height, self_shadow, np.full(fin.shape[:2], brightness), sheen)
    return np.ascontiguousarray(np.concatenate([srgb_encode(rgb), np.clip(fin[..., 3:], 0, 1)], axis=-1), np.float32)
