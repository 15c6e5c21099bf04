"""Image measurements shared by the tests and the benchmarks (numpy only; no bpy)."""

from __future__ import annotations

import numpy as np

__all__ = ["luminance", "box_blur", "stripe_spectrum", "iou", "tile_changes", "downsample", "masked_mean", "ssim"]


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of linear RGB (..., 3 or 4)."""
    return rgb[..., 0] * 0.2126 + rgb[..., 1] * 0.7152 + rgb[..., 2] * 0.0722


def box_blur(img: np.ndarray, k: int) -> np.ndarray:
    """Mean over a k x k window (k odd), edges repeated."""
    from numpy.lib.stride_tricks import sliding_window_view
    pad = np.pad(img, k // 2, mode="edge")
    return sliding_window_view(pad, (k, k)).mean(axis=(-1, -2))


def stripe_spectrum(img: np.ndarray, mask: np.ndarray, k: int = 5):
    """The strongest horizontal frequencies of the high-passed luminance inside ``mask``.

    High-pass: luminance minus its k x k box blur. Each row of the mask's bounding box is windowed
    (Hann) and Fourier transformed; the row spectra are averaged. Returns (period_px, peak / median) of
    the strongest frequency above 0.05 cycles a pixel, and the whole (periods, ratios) arrays.
    A renderer's pixel-grid artefact shows as a peak at a period of exactly 2 or 4 pixels.
    """
    lum = luminance(img)
    hp = (lum - box_blur(lum, k)) * mask
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    hp = hp[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    power = (np.abs(np.fft.rfft(hp * np.hanning(hp.shape[1]), axis=1)) ** 2).mean(axis=0)
    freq = np.fft.rfftfreq(hp.shape[1])
    keep = freq > 0.05
    power, freq = power[keep], freq[keep]
    ratio = power / np.median(power)
    best = int(np.argmax(ratio))
    return 1.0 / freq[best], float(ratio[best]), (1.0 / freq, ratio)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (1 when both are empty)."""
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


def tile_changes(frames, mask: np.ndarray, tile: int = 8) -> np.ndarray:
    """Frame-to-frame change per tile inside ``mask``: (frames - 1, tiles) mean absolute luminance
    difference of the masked pixels of each tile x tile block (tiles with under a quarter of their
    pixels in the mask are left out). Popping shows as a jump in one step, not as a drift."""
    lum = np.stack([luminance(f) for f in frames])
    h, w = mask.shape
    th, tw = h // tile, w // tile
    m = mask[:th * tile, :tw * tile].reshape(th, tile, tw, tile)
    weight = m.sum(axis=(1, 3))
    keep = weight >= tile * tile / 4
    out = []
    for a, b in zip(lum[:-1], lum[1:]):
        d = np.abs(b - a)[:th * tile, :tw * tile].reshape(th, tile, tw, tile)
        out.append(((d * m).sum(axis=(1, 3)) / np.maximum(weight, 1))[keep])
    return np.array(out)


def downsample(img: np.ndarray, factor: int = 2) -> np.ndarray:
    """Box-downsample an (H, W, ...) image by an integer factor (cropping any remainder)."""
    h, w = img.shape[0] // factor * factor, img.shape[1] // factor * factor
    x = img[:h, :w]
    return x.reshape(h // factor, factor, w // factor, factor, *img.shape[2:]).mean(axis=(1, 3))


def masked_mean(img: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean RGB over the mask's pixels."""
    return img[..., :3][mask].mean(axis=0)


def _gauss_blur(img: np.ndarray, sigma: float = 1.5, radius: int = 5) -> np.ndarray:
    """Separable Gaussian filter (window 2 radius + 1), edges repeated."""
    from numpy.lib.stride_tricks import sliding_window_view
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-0.5 * (x / sigma) ** 2)
    w /= w.sum()
    pad = np.pad(img, radius, mode="edge")
    rows = sliding_window_view(pad, 2 * radius + 1, axis=1) @ w          # (H + 2r, W)
    return sliding_window_view(rows, 2 * radius + 1, axis=0) @ w          # (H, W)


def ssim(a: np.ndarray, b: np.ndarray, data_range: float = 1.0, mask: np.ndarray | None = None) -> float:
    """Mean structural similarity of two greyscale images (Wang, Bovik, Sheikh & Simoncelli 2004):
    Gaussian window sigma 1.5 (11 taps), K1 = 0.01, K2 = 0.03, averaged over ``mask`` (default all)."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"ssim needs two greyscale images of one shape, got {a.shape} and {b.shape}")
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    mu_a, mu_b = _gauss_blur(a), _gauss_blur(b)
    var_a = _gauss_blur(a * a) - mu_a ** 2
    var_b = _gauss_blur(b * b) - mu_b ** 2
    cov = _gauss_blur(a * b) - mu_a * mu_b
    s = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a ** 2 + mu_b ** 2 + c1) * (var_a + var_b + c2))
    return float(s.mean() if mask is None else s[mask].mean())
