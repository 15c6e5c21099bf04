"""The anisotropic lighting lookup texture (Kajiya-Kay, tabulated as Heidrich & Seidel did)."""

from __future__ import annotations

import numpy as np

__all__ = ["anisotropic_lut", "kajiya_kay", "SECONDARY_SHIFT"]

SECONDARY_SHIFT = np.radians(8.0)  # tilt of the secondary highlight's lobe, as in Scheuermann's hair shading


def kajiya_kay(u, v, shininess: float):
    """Kajiya-Kay diffuse and specular terms for u = T.L and v = T.V in [-1, 1] (arrays broadcast).

    Returns (diffuse, specular) as float64: sqrt(1 - u^2) and max(0, sqrt(1-u^2) sqrt(1-v^2) - u v)^shininess.
    Both square roots see max(0, .) so rounding at |u| = 1 gives 0, never NaN; the base is clamped to
    [0, 1] before the power and shininess >= 1, so 0^shininess is 0, never 0^0.
    """
    u = np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0)
    v = np.clip(np.asarray(v, dtype=np.float64), -1.0, 1.0)
    sin_l = np.sqrt(np.maximum(1.0 - u * u, 0.0))
    sin_v = np.sqrt(np.maximum(1.0 - v * v, 0.0))
    return sin_l, np.clip(sin_l * sin_v - u * v, 0.0, 1.0) ** shininess


def anisotropic_lut(size: int = 64, shininess: float = 60.0, *, secondary_shininess: float | None = None) -> np.ndarray:
    """Lookup texture indexed by u = T.L (columns) and v = T.V (rows), at texel centres.

    Parameters
    ----------
    size : int
        8 to 1024 texels a side.
    shininess : float
        Specular exponent, 1 to 10 000.
    secondary_shininess : float, optional
        Exponent of the secondary lobe (default ``shininess / 4``, at least 1).

    Returns
    -------
    (size, size, 4) float32, straight RGBA:
        R  Kajiya-Kay diffuse sqrt(1 - u^2)
        G  Kajiya-Kay specular max(0, sqrt(1 - u^2) sqrt(1 - v^2) - u v) ^ shininess
        B  secondary highlight: the same lobe with both angles shifted by SECONDARY_SHIFT towards the root
           and a broader exponent (Scheuermann's second, tinted highlight)
        A  1, so alpha-premultiplying viewers and byte images leave RGB untouched

    Notes
    -----
    sqrt(1 - u^2) is the sine of the angle between T and L; the specular base is cos(theta_L + theta_V)
    negated. Both are clamped to [0, 1] before the power, so rounding never yields NaN and 0^p is 0.
    """
    size = _check(size, "size", 8, 1024, whole=True)
    shininess = _check(shininess, "shininess", 1.0, 10000.0)
    second = max(1.0, shininess / 4.0) if secondary_shininess is None else _check(secondary_shininess, "secondary_shininess", 1.0, 10000.0)
    c = 2.0 * (np.arange(size, dtype=np.float64) + 0.5) / size - 1.0
    u = c[None, :]   # columns: T.L
    v = c[:, None]   # rows:    T.V
    sin_l, spec = kajiya_kay(u, v, shininess)
    theta_l = np.arccos(np.clip(u, -1.0, 1.0))
    theta_v = np.arccos(np.clip(v, -1.0, 1.0))
    secondary = np.clip(-np.cos(theta_l + theta_v - 2.0 * SECONDARY_SHIFT), 0.0, 1.0) ** second
    out = np.empty((size, size, 4), dtype=np.float32)
    out[..., 0] = np.broadcast_to(sin_l, (size, size))
    out[..., 1] = spec
    out[..., 2] = secondary
    out[..., 3] = 1.0
    return out


def _check(value, name, low, high, whole=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} must be a number from {low:g} to {high:g}") from None
    if not np.isfinite(v) or not low <= v <= high or (whole and v != int(v)):
        kind = "a whole number" if whole else "a number"
        raise ValueError(f"{name}={value!r} is out of range: allowed {kind} from {low:g} to {high:g}")
    return int(v) if whole else v
