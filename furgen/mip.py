"""Mip-map chains for tiling fur textures: wrapping filter, exact mean coverage, colour weighted by coverage."""

from __future__ import annotations

import numpy as np

__all__ = ["mip_chain", "downsample"]


def _down_axis(a: np.ndarray, axis: int) -> np.ndarray:
    """Halve one axis with the [1, 3, 3, 1] / 8 filter, wrapping at the edges.

    Every input texel gives exactly half its weight to the output, so the mean is preserved.
    """
    if a.shape[axis] == 1:
        return a
    even = np.take(a, np.arange(0, a.shape[axis], 2), axis=axis)
    odd = np.take(a, np.arange(1, a.shape[axis], 2), axis=axis)
    return (3.0 * (even + odd) + np.roll(odd, 1, axis=axis) + np.roll(even, -1, axis=axis)) / 8.0


def downsample(image: np.ndarray) -> np.ndarray:
    """One mip level down of a straight-RGBA image (..., H, W, 4) with H, W powers of two."""
    img = np.asarray(image, dtype=np.float64)
    alpha = img[..., 3:4]
    premul = np.concatenate([img[..., :3] * alpha, alpha], axis=-1)
    straight = img[..., :3]
    for axis in (-3, -2):
        premul = _down_axis(premul, axis)
        straight = _down_axis(straight, axis)
    a = premul[..., 3:4]
    rgb = np.where(a > 0, premul[..., :3] / np.where(a > 0, a, 1.0), straight)
    return np.concatenate([rgb, a], axis=-1)


def mip_chain(image: np.ndarray) -> list[np.ndarray]:
    """All mip levels of a straight-RGBA image (..., H, W, 4), from the image itself down to 1 x 1.

    Leading axes (a stack of shell slices) are filtered independently: slices never bleed into each other.
    Colour is averaged weighted by coverage, so transparent texels add no dark fringe; mean coverage is
    preserved to float rounding at every level. Levels are float32.
    """
    img = np.asarray(image)
    if img.ndim < 3 or img.shape[-1] != 4:
        raise ValueError(f"image must have shape (..., H, W, 4), got {img.shape}")
    h, w = img.shape[-3:-1]
    for name, n in (("height", h), ("width", w)):
        if n < 1 or n & (n - 1):
            raise ValueError(f"image {name}={n} must be a power of two")
    levels = [img.astype(np.float32)]
    cur = img.astype(np.float64)
    while cur.shape[-3] > 1 or cur.shape[-2] > 1:
        cur = downsample(cur)
        levels.append(cur.astype(np.float32))
    return levels
