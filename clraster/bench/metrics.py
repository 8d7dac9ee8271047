"""Image error metrics for the benchmark: RMSE and PSNR in linear light, and FLIP
(NVIDIA's perceptual difference) when the `flip-evaluator` package is installed."""

from __future__ import annotations

import numpy as np


def composite(color: np.ndarray) -> np.ndarray:
    """Premultiplied RGBA (H, W, 4) over black, as linear RGB (H, W, 3)."""
    return np.asarray(color, np.float64)[..., :3]


def rmse(image: np.ndarray, reference: np.ndarray) -> float:
    """Root mean square error over all pixels and the R, G, B channels, linear light."""
    d = composite(image) - composite(reference)
    return float(np.sqrt(np.mean(d * d)))


def psnr(image: np.ndarray, reference: np.ndarray, peak: float = 1.0) -> float:
    """Peak signal-to-noise ratio in dB against a peak of `peak`; inf when equal."""
    e = rmse(image, reference)
    return float("inf") if e == 0 else float(20 * np.log10(peak / e))


def flip_available() -> bool:
    try:
        import flip_evaluator  # noqa: F401 - optional dependency
    except ImportError:
        return False
    return True


def flip(image: np.ndarray, reference: np.ndarray) -> float | None:
    """Mean FLIP error (0 = identical, 1 = maximal) of the sRGB-encoded images, or None
    without the `flip-evaluator` package."""
    if not flip_available():
        return None
    import flip_evaluator

    def srgb(c):
        c = np.clip(composite(c), 0.0, 1.0)
        return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055
                        ).astype(np.float32)

    _, mean, _ = flip_evaluator.evaluate(srgb(reference), srgb(image), "LDR",
                                         applyMagma=False)
    return float(mean)
