"""Argument checks shared by every public entry point.

Each check raises a ValueError or TypeError that names the argument, says what was
wrong and what is allowed, so bad input never reaches a kernel.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

MAX_RESOLUTION = 16384
TILE_SIZES = (4, 8, 16, 32, 64, 128)
# The binning tile side every renderer and rasterize() take by default. 32 against 16
# on a Zen 5 (AVX-512, 16 lanes; one process alternating the two): dense meshes 4-10%
# faster (the icosphere at 1920x1080 91.2 -> 82.7 ms, its binning 12.1 -> 7.9; the
# bunny 14.4 -> 13.3; twelve layers of overdraw at 480x270 7.8 -> 6.9; the textured
# spot at 480x270 2.51 -> 2.37 and 1.89 -> 1.81), multisampled and supersampled frames
# 1-5%, the two-triangle grazing plane 4% slower at 1920x1080 (its raster 6.9 -> 9.0
# ms, a shading-bound frame); every tile size gives the same image.
DEFAULT_TILE_SIZE = 32


FLOAT32_MAX = float(np.finfo(np.float32).max)


def vector(name: str, value: object, n: int) -> tuple[float, ...]:
    """`value` as a tuple of `n` finite floats within float32's range (the kernels')."""
    arr = float_array(name, value, (n,), dtype=np.float64)
    if np.abs(arr).max(initial=0) > FLOAT32_MAX:
        raise ValueError(f"{name}: values must stay within float32's range "
                         f"(+-{FLOAT32_MAX:.2g}), got {tuple(arr.tolist())}")
    return tuple(float(v) for v in arr)


def _real(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) \
        and bool(np.isfinite(value))


def non_negative(name: str, value: object) -> float:
    if not _real(value) or value < 0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return float(value)


def positive(name: str, value: object) -> float:
    if not _real(value) or value <= 0:
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
    return float(value)


def finite(name: str, value: object) -> float:
    if not _real(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return float(value)


def choice(name: str, value: object, allowed: Iterable[str]) -> str:
    allowed = tuple(allowed)
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name}: {value!r} is not one of {', '.join(map(repr, allowed))}")
    return value


def float_array(name: str, value: object, shape: Sequence[int | None],
                *, dtype: type = np.float32, finite: bool = True) -> np.ndarray:
    """`value` as a contiguous float array of `shape` (None: any length)."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise TypeError(f"{name}: cannot be read as an array ({exc})") from exc
    if arr.dtype.kind not in "fiu" or arr.dtype == np.bool_:
        raise TypeError(f"{name}: expected floating-point numbers, got dtype {arr.dtype}")
    _check_shape(name, arr, shape)
    with np.errstate(over="ignore"):  # a value too large for dtype becomes inf: refused below
        arr = np.ascontiguousarray(arr, dtype=dtype)
    if finite and not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name}: all values must be finite; found {arr[tuple(bad)]} "
                         f"at index {tuple(int(i) for i in bad)}")
    return arr


def index_array(name: str, value: object, shape: Sequence[int | None], count: int) -> np.ndarray:
    """`value` as a contiguous int32 array of indices into `count` items."""
    arr = np.asarray(value)
    if arr.size == 0:
        arr = arr.reshape(0, *shape[1:]).astype(np.int32)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name}: expected integer indices, got dtype {arr.dtype}")
    _check_shape(name, arr, shape)
    if arr.size and (arr.min() < 0 or arr.max() >= count):
        raise ValueError(f"{name}: indices must lie in [0, {count}); "
                         f"found values from {arr.min()} to {arr.max()}")
    return np.ascontiguousarray(arr, dtype=np.int32)


def _check_shape(name: str, arr: np.ndarray, shape: Sequence[int | None]) -> None:
    ok = arr.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, arr.shape))
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")


def resolution(value: object, name: str = "resolution") -> tuple[int, int]:
    """(H, W), each a whole number from 1 to MAX_RESOLUTION."""
    if type(value) is tuple and len(value) == 2 and type(value[0]) is type(value[1]) is int \
            and 1 <= value[0] <= MAX_RESOLUTION and 1 <= value[1] <= MAX_RESOLUTION:
        return value  # the usual form, checked in one test (a frame asks: 6 us otherwise)
    if (not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2
            or not all(isinstance(v, int | np.integer) and not isinstance(v, bool)
                       for v in value)):
        raise ValueError(f"{name}: expected (height, width) as two integers, got {value!r}")
    h, w = int(value[0]), int(value[1])
    if not (1 <= h <= MAX_RESOLUTION and 1 <= w <= MAX_RESOLUTION):
        raise ValueError(f"{name}: height and width must be from 1 to {MAX_RESOLUTION}, "
                         f"got {h}x{w} (HxW)")
    return h, w


def tile_size(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) \
            or int(value) not in TILE_SIZES:
        raise ValueError(f"tile_size: {value!r} is not a power of two from 4 to 128 "
                         f"(allowed: {', '.join(map(str, TILE_SIZES))})")
    return int(value)


def positive_int(name: str, value: object, *, maximum: int | None = None,
                 minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        wanted = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise ValueError(f"{name}: expected {wanted}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name}: {value} is above the maximum of {maximum}")
    return int(value)
