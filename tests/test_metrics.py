"""The image measurements the tests and benchmarks share (numpy only)."""

import numpy as np
import pytest

from devtools import metrics


def test_ssim_of_an_image_with_itself_is_one():
    x = np.random.default_rng(0).random((32, 40))
    assert metrics.ssim(x, x) == pytest.approx(1.0)


def test_ssim_of_two_flat_images_is_the_luminance_term():
    # no variance anywhere: SSIM = (2ab + C1) / (a^2 + b^2 + C1), C1 = (0.01 L)^2
    a, b = 0.3, 0.6
    c1 = 1e-4
    want = (2 * a * b + c1) / (a * a + b * b + c1)
    assert metrics.ssim(np.full((16, 16), a), np.full((16, 16), b)) == pytest.approx(want, rel=1e-9)


def test_ssim_matches_the_definition_at_an_interior_pixel():
    # Wang et al. 2004 evaluated directly with the 11 x 11 Gaussian window (sigma 1.5) around one pixel
    rng = np.random.default_rng(1)
    x = rng.random((11, 11))
    y = np.clip(x + rng.normal(0, 0.2, x.shape), 0, 1)
    g = np.exp(-0.5 * (np.arange(-5, 6) / 1.5) ** 2)
    w = np.outer(g, g) / np.outer(g, g).sum()
    mx, my = (w * x).sum(), (w * y).sum()
    vx, vy = (w * (x - mx) ** 2).sum(), (w * (y - my) ** 2).sum()
    cxy = (w * (x - mx) * (y - my)).sum()
    c1, c2 = 1e-4, 9e-4
    want = (2 * mx * my + c1) * (2 * cxy + c2) / ((mx ** 2 + my ** 2 + c1) * (vx + vy + c2))
    centre = np.zeros((11, 11), bool)
    centre[5, 5] = True
    assert metrics.ssim(x, y, mask=centre) == pytest.approx(want, rel=1e-9)


def test_ssim_falls_with_noise_and_is_symmetric():
    rng = np.random.default_rng(2)
    x = metrics.box_blur(rng.random((48, 48)), 5)
    values = [metrics.ssim(x, np.clip(x + rng.normal(0, s, x.shape), 0, 1)) for s in (0.01, 0.05, 0.2)]
    assert values[0] > values[1] > values[2]
    y = np.clip(x + 0.1, 0, 1)
    assert metrics.ssim(x, y) == pytest.approx(metrics.ssim(y, x))
    with pytest.raises(ValueError, match="one shape"):
        metrics.ssim(x, x[:10])
