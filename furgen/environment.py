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

The rest of the image (what the lights leave) is the world's ambient light: its irradiance on a surface
of any normal, as nine spherical-harmonic terms (Ramamoorthi and Hanrahan, "An Efficient
Representation for Irradiance Environment Maps", 2001: the cosine lobe keeps only bands 0 to 2, to a
few per cent).
"""

from __future__ import annotations

import math

import numpy as np

from .export import srgb_decode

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


BAND_TEXELS = 1 << 20   # texels of the image read into float64 at a time: an 8K HDRI never is, whole


def _refuse_non_finite(values: np.ndarray) -> None:
    if not np.isfinite(values).all():
        raise ValueError("radiance: holds NaN or infinite values; allowed: finite values")


def _shrunk_rgb(radiance: np.ndarray, srgb: bool) -> np.ndarray:
    """The image's RGB in linear light as float64, negatives taken as 0, box-filtered to at most
    MAX_WIDTH texels across (whole blocks; the remainder is dropped), read a band of block rows at a
    time so that no float64 copy of a large image is made. Refuses NaN or infinite values anywhere."""
    h, w = radiance.shape[:2]
    factor = max(1, math.ceil(w / MAX_WIDTH))
    rows, cols = h // factor * factor, w // factor * factor
    if factor > 1 and rows > 0:   # the remainder is dropped, but checked like the rest
        for rest in (radiance[rows:, :, :3], radiance[:rows, cols:, :3]):
            _refuse_non_finite(rest)

    def linear(part):
        part = (srgb_decode(part) if srgb else part).astype(np.float64)
        _refuse_non_finite(part)
        return np.maximum(part, 0.0, out=part)

    if factor == 1 or rows == 0:   # a small image (or one lower than a block): read whole
        rgb = linear(radiance[..., :3])
        return rgb if factor == 1 else rgb.mean(axis=(0, 1), keepdims=True)
    out = np.empty((rows // factor, cols // factor, 3))
    band = max(1, BAND_TEXELS // (factor * cols))   # block rows a pass
    for start in range(0, rows // factor, band):
        stop = min(start + band, rows // factor)
        part = linear(radiance[start * factor: stop * factor, :cols, :3])
        out[start:stop] = part.reshape(stop - start, factor, cols // factor, factor, 3).mean(axis=(1, 3))
    return out


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    order = np.argsort(values, kind="stable")
    cumulative = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cumulative, 0.5 * cumulative[-1])])


# the polynomials of the real spherical harmonics of bands 0-2 (x, y, z a unit normal), each one's
# normalisation squared, and the band's cosine-lobe factor (pi, 2 pi / 3, pi / 4)
_SH_TERMS = (
    (lambda x, y, z: np.ones_like(x), 0.282095 ** 2, math.pi),
    (lambda x, y, z: x, 0.488603 ** 2, 2.0 * math.pi / 3.0),
    (lambda x, y, z: y, 0.488603 ** 2, 2.0 * math.pi / 3.0),
    (lambda x, y, z: z, 0.488603 ** 2, 2.0 * math.pi / 3.0),
    (lambda x, y, z: x * y, 1.092548 ** 2, math.pi / 4.0),
    (lambda x, y, z: y * z, 1.092548 ** 2, math.pi / 4.0),
    (lambda x, y, z: x * z, 1.092548 ** 2, math.pi / 4.0),
    (lambda x, y, z: 3.0 * z * z - 1.0, 0.315392 ** 2, math.pi / 4.0),
    (lambda x, y, z: x * x - y * y, 0.546274 ** 2, math.pi / 4.0),
)
SH_TERMS = len(_SH_TERMS)


def sh_polynomials(normals) -> np.ndarray:
    """The nine polynomials that ambient coefficients (see :func:`irradiance`) weigh, at unit
    ``normals`` (..., 3): (..., 9)."""
    n = np.asarray(normals, np.float64)
    return np.stack([f(n[..., 0], n[..., 1], n[..., 2]) for f, _, _ in _SH_TERMS], axis=-1)


def irradiance(coefficients, normals) -> np.ndarray:
    """The RGB irradiance (..., 3) that ambient ``coefficients`` (9, 3) give surfaces of unit ``normals``."""
    return np.maximum(sh_polynomials(normals) @ np.asarray(coefficients, np.float64), 0.0)


def rotate_ambient(coefficients, rotation) -> np.ndarray:
    """Ambient ``coefficients`` (9, 3) of light turned by the 3 x 3 ``rotation``: the irradiance at R n of
    the turned light is the original's at n. Bands 0-2 are closed under rotation, so a least-squares fit
    over a few dozen normals is exact."""
    rotation = np.asarray(rotation, np.float64)
    if rotation.shape != (3, 3):
        raise ValueError(f"rotation: shape {rotation.shape}; allowed: (3, 3)")
    golden = np.arange(48) * math.pi * (3.0 - math.sqrt(5.0))   # a spiral of 48 normals over the sphere
    z = 1.0 - (np.arange(48) + 0.5) * (2.0 / 48)
    r = np.sqrt(1.0 - z * z)
    normals = np.stack([r * np.cos(golden), r * np.sin(golden), z], axis=-1)
    original = sh_polynomials(normals) @ np.asarray(coefficients, np.float64)
    turned = sh_polynomials(normals @ rotation.T)
    return np.linalg.lstsq(turned, original, rcond=None)[0].astype(np.float32)


def uniform_ambient(rgb) -> np.ndarray:
    """The ambient coefficients (9, 3) of a world of one radiance ``rgb`` everywhere: pi rgb on every surface."""
    out = np.zeros((SH_TERMS, 3), np.float32)
    out[0] = np.asarray(rgb, np.float64) * math.pi
    return out


def dominant_lights(radiance, count: int = 2, cone_degrees: float = 20.0, min_share: float = 0.1):
    """Up to ``count`` distant lights of an equirectangular ``radiance`` image (height, width, 3 or 4;
    linear light): a list of (direction towards the light, RGB irradiance on a surface facing it),
    brightest first. A light giving less than ``min_share`` of the first's irradiance is left out."""
    return world_light(radiance, count=count, cone_degrees=cone_degrees, min_share=min_share)[0]


def world_light(radiance, count: int = 2, cone_degrees: float = 20.0, min_share: float = 0.1, srgb: bool = False):
    """(:func:`dominant_lights`, ambient): the ambient is the irradiance of the light the dominant lights
    leave, as coefficients (9, 3) of :func:`sh_polynomials` per colour channel (see :func:`irradiance`).
    ``srgb``: the values are display-encoded (a byte image), decoded before anything is averaged."""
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
    rgb = _shrunk_rgb(radiance, bool(srgb))
    dirs, solid = texel_directions(*rgb.shape[:2])
    lum = rgb @ LUMINANCE
    ambient = _weighted_median(lum.ravel(), solid.ravel())
    above = np.maximum(lum - ambient, 0.0)
    # the light above the ambient level, in the texel's own colour
    excess = rgb * np.divide(above, lum, out=np.zeros_like(lum), where=lum > 0)[..., None]
    power = above * solid
    total = power.sum()
    lights = []
    taken = np.zeros(lum.shape, bool)   # texels whose excess went to a light
    if total <= 1e-9 * max(float((lum * solid).sum()), 1e-30):
        return lights, _ambient(rgb, dirs, solid)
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
        taken |= inside & (power > 0.0)
        power = np.where(inside, 0.0, power)
    ambient = _ambient(rgb - excess * taken[..., None], dirs, solid)
    return [(d.astype(np.float32), e.astype(np.float32)) for d, e in lights], ambient


def _ambient(rgb, dirs, solid) -> np.ndarray:
    """Irradiance coefficients (9, 3) of an image's radiance: each band's projection times its cosine factor."""
    basis = sh_polynomials(dirs) * solid[..., None]
    scale = np.array([norm * band for _, norm, band in _SH_TERMS])
    return (np.einsum("hwk,hwc->kc", basis, rgb) * scale[:, None]).astype(np.float32)
