"""8-bit pictures of a frame's channels, for screens (the viewer, Jupyter): colour in
sRGB over a checkerboard where it is transparent, depth as grey (near is light),
normals as n / 2 + 0.5, uv as red and green, ids in false colour. Files keep the
exact values: io.write_frame."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

CHANNELS = ("color", "depth", "normal", "uv", "mesh_id", "tri_id")


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    v = np.clip(v, 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)


# Linear [0, 1] in 65536 steps to 8-bit sRGB: a table lookup per channel instead of a
# power (a 640x480 frame in about 2 ms, not 30); the steps are finer than 8-bit sRGB's
# finest (1 / (255 * 12.92) near black).
_SRGB_STEPS = 65535
_SRGB_TABLE = (linear_to_srgb(np.arange(_SRGB_STEPS + 1) / _SRGB_STEPS) * 255 + 0.5
               ).astype(np.uint8)


def _srgb8(linear: np.ndarray) -> np.ndarray:
    index = np.clip(linear, 0.0, 1.0)
    index *= _SRGB_STEPS
    index += 0.5
    return _SRGB_TABLE[index.astype(np.uint16)]


def picture(outputs: dict[str, np.ndarray], channel: str = "color") -> np.ndarray:
    """(H, W, 3) uint8 of one channel of a frame's outputs."""
    if channel not in CHANNELS:
        raise ValueError(f"channel: {channel!r} is not one of {', '.join(CHANNELS)}")
    if channel not in outputs:
        raise ValueError(f"channel: the frame has no {channel!r} (it has "
                         f"{', '.join(outputs)})")
    values = np.asarray(outputs[channel])
    if channel == "color":  # whole-frame operations: masked rows cost ten times more
        alpha = values[..., 3:4].astype(np.float32)
        out = _srgb8(values[..., :3] / np.maximum(alpha, 1e-12))
        if (alpha < 1).any():  # where nothing (or part of a pixel) is: a grey checkerboard
            h, w = alpha.shape[:2]
            backdrop = np.where((np.arange(h)[:, None] // 8 + np.arange(w)[None, :] // 8) % 2,
                                np.float32(89.5), np.float32(64.5))[..., None]
            out = (out * alpha + backdrop * (1 - alpha)).astype(np.uint8)
        return out
    if channel == "depth":
        seen = np.isfinite(values)
        rgb = np.zeros(values.shape + (3,))
        if seen.any():
            near, far = values[seen].min(), values[seen].max()
            grey = 1.0 - (values - near) / max(far - near, 1e-12) * 0.8
            rgb[seen] = grey[seen, None]
    elif channel == "normal":
        rgb = np.where(np.any(values != 0, axis=2, keepdims=True), values * 0.5 + 0.5, 0.0)
    elif channel == "uv":
        rgb = np.concatenate([np.clip(values, 0, 1), np.zeros_like(values[..., :1])], axis=2)
    else:  # ids: neighbouring ids far apart in hue (the golden ratio), empty black
        hue = (values.astype(np.float64) * 0.61803398875) % 1.0
        rgb = np.stack([0.5 + 0.5 * np.cos(2 * np.pi * (hue + k / 3)) for k in range(3)], 2)
        rgb[values < 0] = 0.0
    return np.ascontiguousarray((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8))


def encoded(rgb: np.ndarray, kind: str = "png", quality: int = 90) -> bytes:
    """An 8-bit picture as PNG or JPEG bytes."""
    out = io.BytesIO()
    # PNG's fastest compression: for a screen, every millisecond counts more than bytes
    Image.fromarray(rgb).save(out, "JPEG" if kind == "jpeg" else "PNG",
                              **({"quality": quality} if kind == "jpeg" else
                                 {"compress_level": 1}))
    return out.getvalue()


def difference(a: np.ndarray, b: np.ndarray, gain: float = 4.0) -> np.ndarray:
    """|a - b| of two pictures, times `gain` (the benchmark's diff images use x4)."""
    d = np.abs(a.astype(np.int16) - b.astype(np.int16)) * gain
    return np.clip(d, 0, 255).astype(np.uint8)


def grid(pictures: list[np.ndarray], columns: int | None = None) -> np.ndarray:
    """Pictures of one size side by side in rows (a Batch's views)."""
    n = len(pictures)
    columns = columns or int(np.ceil(np.sqrt(n)))
    rows = -(-n // columns)
    h, w = pictures[0].shape[:2]
    out = np.zeros((rows * h, columns * w, 3), np.uint8)
    for i, p in enumerate(pictures):
        r, c = divmod(i, columns)
        out[r * h:(r + 1) * h, c * w:(c + 1) * w] = p
    return out
