"""Image error metrics for the benchmark: RMSE and PSNR in linear light (RMSE also at
the silhouettes alone, where antialiasing shows), and FLIP (NVIDIA's perceptual
difference) when the `flip-evaluator` package is installed."""

from __future__ import annotations

import numpy as np


def composite(color: np.ndarray) -> np.ndarray:
    """Premultiplied RGBA (H, W, 4) over black, as linear RGB (H, W, 3)."""
    return np.asarray(color, np.float64)[..., :3]


def rmse(image: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Root mean square error over all pixels (or those of `mask`, (H, W) bool) and the
    R, G, B channels, linear light."""
    d = composite(image) - composite(reference)
    if mask is not None:
        d = d[mask]
    return float(np.sqrt(np.mean(d * d))) if d.size else 0.0


# Depths (NDC, [0, 1]) this far apart on neighbouring pixels count as a discontinuity.
DEPTH_JUMP = 2e-3


def edge_mask(tri_id: np.ndarray, depth: np.ndarray, radius: int = 2) -> np.ndarray:
    """(H, W) bool: the pixels within `radius` pixels (a square) of a depth
    discontinuity, where neighbours differ in coverage or in depth by DEPTH_JUMP: where
    antialiasing shows, the silhouettes."""
    covered = tri_id >= 0
    z = np.where(covered, depth, 0.0)
    edge = np.zeros(covered.shape, bool)
    for axis in (0, 1):
        cut = (np.diff(covered, axis=axis) != 0) | (np.abs(np.diff(z, axis=axis)) > DEPTH_JUMP)
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        edge[tuple(lo)] |= cut
        edge[tuple(hi)] |= cut
    h, w = edge.shape
    padded = np.pad(edge, radius)
    grown = np.zeros_like(edge)
    for dy in range(2 * radius + 1):
        for dx in range(2 * radius + 1):
            grown |= padded[dy:dy + h, dx:dx + w]
    return grown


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
