"""The dominant lights of an environment image: the few bright regions of an HDRI (a sun, a window)
that give hair its highlight, as distant lights that the sheen treats like lamps.

The image is equirectangular as Blender's Environment Texture reads it: a direction d is at
u = 1/2 - atan2(d.y, d.x) / 2 pi and v = 1/2 + atan2(d.z, |d.xy|) / pi, row 0 at the bottom (v = 0):
the image's centre lies along +X, and +Y a quarter of the width to its left.

Only light above the image's ambient level (the solid-angle-weighted median luminance) counts: a
plain-colour world has none, so it gives fill (the renderer's own world light) and no highlight.
Each light is the light above that level within ``cone`` of the brightest spot left, its direction the
power-weighted mean, its irradiance what it gives a surface facing it. What this misses: a highlight's
shape from an extended source (a window, a bright sky) is one direction's; and light below the
ambient level gives no sheen at all.
"""

from __future__ import annotations

import math

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
MAX_WIDTH = 256   # the image is box-filtered to at most this width first: lights are wide, images are not


def texel_directions(height: int, width: int):
    """Unit directions (height, width, 3) of the texel centres and their solid angles (height, width)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi = (0.5 - u) * 2.0 * math.pi   # azimuth from +X
    theta = (v - 0.5) * math.pi       # elevation, -pi/2 at the bottom row
    cos_t, sin_t = np.cos(theta)[:, None], np.sin(theta)[:, None]
    d = np.stack(np.broadcast_arrays(cos_t * np.cos(phi)[None, :], cos_t * np.sin(phi)[None, :], sin_t), axis=-1)
    solid = np.broadcast_to(cos_t * (2.0 * math.pi / width) * (math.pi / height), (height, width))
    return d, np.ascontiguousarray(solid)


def _shrink(rgb: np.ndarray) -> np.ndarray:
    """Box-filter to at most MAX_WIDTH texels across (whole blocks; the remainder is dropped)."""
    factor = max(1, math.ceil(rgb.shape[1] / MAX_WIDTH))
    if factor == 1:
        return rgb
    h, w = rgb.shape[0] // factor * factor, rgb.shape[1] // factor * factor
    if h == 0:
        return rgb.mean(axis=(0, 1), keepdims=True).repeat(1, 0)
    return rgb[:h, :w].reshape(h // factor, factor, w // factor, factor, 3).mean(axis=(1, 3))


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    order = np.argsort(values, kind="stable")
    cumulative = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cumulative, 0.5 * cumulative[-1])])


def dominant_lights(radiance, count: int = 2, cone_degrees: float = 20.0, min_share: float = 0.1):
    """Up to ``count`` distant lights of an equirectangular ``radiance`` image (height, width, 3 or 4;
    linear light): a list of (direction towards the light, RGB irradiance on a surface facing it),
    brightest first. A light giving less than ``min_share`` of the first's irradiance is left out."""
    radiance = np.asarray(radiance)
    if radiance.ndim != 3 or radiance.shape[2] not in (3, 4) or radiance.shape[0] < 2 or radiance.shape[1] < 2:
        raise ValueError(f"radiance: shape {radiance.shape}; allowed: (height >= 2, width >= 2, 3 or 4)")
    if not np.issubdtype(radiance.dtype, np.number):
        raise ValueError(f"radiance: dtype {radiance.dtype}; allowed: a numeric array")
    if not 1 <= int(count) <= 8:
        raise ValueError(f"count: {count}; allowed: 1 to 8")
    if not 1.0 <= float(cone_degrees) <= 90.0:
        raise ValueError(f"cone_degrees: {cone_degrees}; allowed: 1 to 90")
    if not 0.0 <= float(min_share) <= 1.0:
        raise ValueError(f"min_share: {min_share}; allowed: 0 to 1")
    rgb = radiance[..., :3].astype(np.float64)
    if not np.isfinite(rgb).all():
        raise ValueError("radiance: holds NaN or infinite values; allowed: finite values")
    rgb = _shrink(np.maximum(rgb, 0.0))
    dirs, solid = texel_directions(*rgb.shape[:2])
    lum = rgb @ LUMINANCE
    ambient = _weighted_median(lum.ravel(), solid.ravel())
    above = np.maximum(lum - ambient, 0.0)
    # the light above the ambient level, in the texel's own colour
    excess = rgb * np.divide(above, lum, out=np.zeros_like(lum), where=lum > 0)[..., None]
    power = above * solid
    total = power.sum()
    lights = []
    if total <= 1e-9 * max(float((lum * solid).sum()), 1e-30):
        return lights
    cos_cone = math.cos(math.radians(cone_degrees))
    for _ in range(int(count)):
        # the brightest spot: power summed over each texel's 3 x 3 neighbourhood (wrapping around in u)
        wrapped = np.pad(power, ((1, 1), (0, 0)))
        spot = sum(np.roll(wrapped, s, axis=1)[1 + r: wrapped.shape[0] - 1 + r]
                   for r in (-1, 0, 1) for s in (-1, 0, 1))
        if spot.max() <= 0.0:
            break
        peak = dirs[np.unravel_index(int(np.argmax(spot)), spot.shape)]
        inside = dirs @ peak >= cos_cone
        weight = power * inside
        mean = (weight[..., None] * dirs).sum(axis=(0, 1))
        direction = mean / max(np.linalg.norm(mean), 1e-12)
        irradiance = (excess * (solid * inside * np.maximum(dirs @ direction, 0.0))[..., None]).sum(axis=(0, 1))
        if lights and irradiance @ LUMINANCE < min_share * (lights[0][1] @ LUMINANCE):
            break
        lights.append((direction, irradiance))
        power = np.where(inside, 0.0, power)
    return [(d.astype(np.float32), e.astype(np.float32)) for d, e in lights]
