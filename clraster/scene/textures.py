"""Textures: linear-light mip pyramids (frame/assemble.py packs them for the device).

Pyramid levels halve each side (rounding down, never below 1) until 1x1, so there
are floor(log2(max(W, H))) + 1 levels. Each level is resampled from the one above
it by a separable filter evaluated in continuous texel coordinates, with the wrap
mode deciding what lies beyond the border:

- "box": the exact area average of the footprint, the classic 2x2 mean on even
  sizes and a 3-tap area-weighted mean on odd ones, so odd sizes do not shift;
- "lanczos": a Lanczos-3 windowed sinc (sharper, less blur), clipped to the input's
  range so its negative lobes cannot ring outside it.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .. import validate
from ..modes import WRAP_MODES

MIP_FILTERS = ("box", "lanczos")
COLORSPACES = ("linear", "srgb")


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def wrap_index(i: np.ndarray, n: int, mode: str) -> np.ndarray:
    """Integer texel indices folded into [0, n) by a wrap mode."""
    if mode == "repeat":
        return np.mod(i, n)
    if mode == "clamp":
        return np.clip(i, 0, n - 1)
    period = np.mod(i, 2 * n)
    return np.where(period < n, period, 2 * n - 1 - period)


def _lanczos3(x: np.ndarray) -> np.ndarray:
    return np.where(np.abs(x) < 3, np.sinc(x) * np.sinc(x / 3), 0.0)


def resample_weights(n_in: int, n_out: int, mip_filter: str, wrap: str
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Banded 1D resampling: out[i] = sum_k weight[i, k] * in[index[i, k]]."""
    ratio = n_in / n_out
    i = np.arange(n_out)[:, None]
    if mip_filter == "box":
        taps = int(np.ceil(ratio)) + 1
        first = np.floor(i * ratio).astype(np.int64)
        j = first + np.arange(taps)[None, :]
        overlap = np.minimum(j + 1, (i + 1) * ratio) - np.maximum(j, i * ratio)
        weight = np.maximum(overlap, 0.0)
    else:
        centre = (i + 0.5) * ratio
        support = 3 * max(ratio, 1.0)
        first = np.floor(centre - support).astype(np.int64)
        taps = int(np.ceil(2 * support)) + 2
        j = first + np.arange(taps)[None, :]
        weight = _lanczos3((j + 0.5 - centre) / max(ratio, 1.0))
    weight = weight / weight.sum(axis=1, keepdims=True)
    return wrap_index(j, n_in, wrap), weight


def _resample_axis(image: np.ndarray, n_out: int, axis: int, mip_filter: str,
                   wrap: str) -> np.ndarray:
    n_in = image.shape[axis]
    if n_in == n_out:
        return image
    if mip_filter == "box" and n_in == 2 * n_out:  # the classic 2x2 mean, exactly
        shape = list(image.shape)
        shape[axis:axis + 1] = [n_out, 2]
        return image.reshape(shape).mean(axis=axis + 1, dtype=np.float64).astype(np.float32)
    index, weight = resample_weights(n_in, n_out, mip_filter, wrap)
    out = np.zeros((*image.shape[:axis], n_out, *image.shape[axis + 1:]), np.float64)
    expand = (slice(None),) + (None,) * (image.ndim - axis - 1)
    for k in range(index.shape[1]):
        out += weight[:, k][expand] * np.take(image, index[:, k], axis=axis)
    return out.astype(np.float32)


def level_sizes(width: int, height: int) -> list[tuple[int, int]]:
    sizes = [(width, height)]
    while sizes[-1] != (1, 1):
        w, h = sizes[-1]
        sizes.append((max(1, w // 2), max(1, h // 2)))
    return sizes


def build_pyramid(level0: np.ndarray, wrap: tuple[str, str], mip_filter: str
                  ) -> tuple[np.ndarray, ...]:
    """All levels of (H, W, C) float32 linear `level0`, each from the one above it.

    With an alpha channel (C = 2 or 4) colour is averaged premultiplied, so a fully
    transparent texel's colour never bleeds into its neighbours; each level is stored
    straight (unpremultiplied) again, as level 0 is."""
    alpha = level0.shape[2] in (2, 4)
    source = _premultiplied(level0) if alpha else level0
    levels = [source]
    lo, hi = float(source.min()), float(source.max())
    for w, h in level_sizes(level0.shape[1], level0.shape[0])[1:]:
        prev = levels[-1]
        nxt = _resample_axis(prev, w, 1, mip_filter, wrap[0])
        nxt = _resample_axis(nxt, h, 0, mip_filter, wrap[1])
        if mip_filter != "box":
            np.clip(nxt, lo, hi, out=nxt)
        levels.append(np.ascontiguousarray(nxt))
    if alpha:
        levels = [level0] + [_straight(lv) for lv in levels[1:]]
    return tuple(levels)


def _premultiplied(image: np.ndarray) -> np.ndarray:
    out = image.copy()
    out[..., :-1] *= image[..., -1:]
    return out


def _straight(image: np.ndarray) -> np.ndarray:
    out = image.copy()
    a = image[..., -1:]
    out[..., :-1] = np.divide(image[..., :-1], a, out=np.zeros_like(image[..., :-1]),
                              where=a > 0)
    return out


def check_pyramid_memory(width: int, height: int, channels: int, name: str = "image") -> None:
    """Refuse, with the estimate, a texture whose level 0 and pyramid (float32, about
    4/3 of level 0, plus one level of working space) would not fit this machine."""
    need = width * height * channels * 4 * (4 / 3 + 1)
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return
    if need > 0.8 * physical:
        raise MemoryError(f"{name}: a {width}x{height}x{channels} texture needs about "
                          f"{need / 2**30:.1f} GiB for its pyramid; this machine has "
                          f"{physical / 2**30:.1f} GiB")


Wrap = str | tuple[str, str]  # one mode for both axes, or (s mode, t mode)


def _wrap_pair(wrap: object) -> tuple[str, str]:
    pair = (wrap, wrap) if isinstance(wrap, str) else tuple(wrap)
    if len(pair) != 2:
        raise ValueError(f"wrap: expected a mode or (s mode, t mode), got {wrap!r}")
    for mode in pair:
        validate.choice("wrap", mode, WRAP_MODES)
    return pair  # type: ignore[return-value]


@dataclass(frozen=True, eq=False, repr=False)
class Texture:
    """An image with its mip pyramid, in linear light.

    image: (H, W, C) or (H, W), C from 1 to 4; integer dtypes are normalized to
        [0, 1]. colorspace "srgb" decodes sRGB-encoded values to linear first.
    wrap: "repeat", "clamp" or "mirror", or one per axis as (s mode, t mode).
    mip_filter: "box" or "lanczos" (see the module docstring).
    levels: tuple of (h, w, C) float32 arrays, level 0 first, down to 1x1.
    source_bits: the bits of a channel of the image as given or stored (an integer
        array's, a file's integer format: 8 for a PNG or JPEG), None for float images;
        `source_bits` given overrides the dtype's (a file decoded to float).
    """

    levels: tuple[np.ndarray, ...]
    wrap: tuple[str, str]
    mip_filter: str
    source: str = ""
    source_bits: int | None = None

    def __init__(self, image: object, *, wrap: Wrap = "repeat", mip_filter: str = "box",
                 colorspace: str = "linear", levels: tuple[np.ndarray, ...] | None = None,
                 source: str = "", source_bits: int | None = None) -> None:
        kind = getattr(image, "dtype", np.dtype(np.float32))
        if source_bits is None and kind.kind in "ui":
            source_bits = 8 * kind.itemsize
        if source_bits is not None and (not isinstance(source_bits, int) or source_bits < 1):
            raise ValueError(f"source_bits: expected a positive int or None, got "
                             f"{source_bits!r}")
        wrap_pair = _wrap_pair(wrap)
        validate.choice("mip_filter", mip_filter, MIP_FILTERS)
        validate.choice("colorspace", colorspace, COLORSPACES)
        level0 = _as_linear_image(image, colorspace)
        authored = levels is not None
        if levels is None:
            levels = build_pyramid(level0, wrap_pair, mip_filter)
        else:
            levels = (level0, *tuple(_as_linear_image(lv, colorspace) for lv in levels[1:]))
            expected = level_sizes(level0.shape[1], level0.shape[0])
            got = [(lv.shape[1], lv.shape[0]) for lv in levels]
            if got != expected:
                raise ValueError(f"levels: sizes {got} do not halve down to 1x1 "
                                 f"as {expected}")
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "wrap", wrap_pair)
        object.__setattr__(self, "mip_filter", mip_filter)
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "source_bits", source_bits)
        object.__setattr__(self, "_authored", authored)

    def __repr__(self) -> str:
        return (f"Texture({self.width}x{self.height}x{self.channels}, {len(self.levels)} "
                f"levels, wrap={self.wrap}, mip_filter={self.mip_filter!r}"
                + (f", source={self.source!r})" if self.source else ")"))

    @property
    def width(self) -> int:
        return self.levels[0].shape[1]

    @property
    def height(self) -> int:
        return self.levels[0].shape[0]

    @property
    def channels(self) -> int:
        return self.levels[0].shape[2]

    @property
    def has_alpha(self) -> bool:
        """Whether the last channel is alpha (grey + alpha, or RGBA)."""
        return self.channels in (2, 4)

    @property
    def unorm16_exact(self) -> bool:
        """Whether 16-bit unorm texels hold this texture as well as its source does: an
        image of at most 8 bits a channel, every level within [0, 1] (levels given
        as floats may not be). Its linear values then change by at most 0.5 /
        65535, 40 times below an 8-bit sRGB image's least step in linear light (3e-4),
        and an 8-bit linear image's (k / 255 = 257 k / 65535) not at all; float images
        keep their float32. Found once and kept."""
        found = self.__dict__.get("_unorm16_exact")
        if found is None:
            found = self.source_bits is not None and self.source_bits <= 8 and all(
                float(lv.min()) >= 0.0 and float(lv.max()) <= 1.0 for lv in self.levels)
            object.__setattr__(self, "_unorm16_exact", found)
        return found

    def colour_only(self) -> Texture:
        """This texture without its alpha channel (itself if it has none), every level
        averaged from the colour alone: what an opaque material samples. (The pyramid of
        an image with alpha averages colour weighted by alpha, so a texel of alpha 0
        gives nothing to the levels above it: right for a cut-out, black squares for a
        material that ignores alpha.) Made once and kept."""
        if not self.has_alpha:
            return self
        made = self.__dict__.get("_colour_only")
        if made is None:
            colour = self.channels - 1
            made = Texture(self.levels[0][..., :colour], wrap=self.wrap,
                           mip_filter=self.mip_filter,
                           levels=tuple(lv[..., :colour] for lv in self.levels)
                           if self._authored else None, source=self.source,
                           source_bits=self.source_bits)
            object.__setattr__(self, "_colour_only", made)
        return made

    @property
    def texel_count(self) -> int:
        return sum(lv.shape[0] * lv.shape[1] for lv in self.levels)

    @classmethod
    def from_file(cls, path: str | Path, *, wrap: Wrap = "repeat", mip_filter: str = "box",
                  colorspace: str | None = None) -> Texture:
        """An image file through OpenImageIO (PNG, JPEG, EXR, TIFF, ...).

        colorspace None: 8- and 16-bit integer images are taken as sRGB, float ones as
        linear. A file with stored mip levels (a tiled `.tx`/`.exr` made by maketx)
        keeps them instead of building new ones.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"texture file not found: {path}")
        return cls._decoded(path, str(path), wrap, mip_filter, colorspace)

    @classmethod
    def from_bytes(cls, data: bytes, suffix: str, *, name: str, wrap: Wrap = "repeat",
                   mip_filter: str = "box", colorspace: str | None = None) -> Texture:
        """An encoded image held in memory (a glTF's embedded PNG or JPEG), decoded by
        the same OpenImageIO path as `from_file`. `suffix` (".png", ".jpg") tells
        OpenImageIO the format; `name` says where the bytes came from, in messages and
        in `source`."""
        with tempfile.TemporaryDirectory() as folder:
            file = Path(folder) / f"image{suffix}"
            file.write_bytes(data)
            return cls._decoded(file, name, wrap, mip_filter, colorspace)

    @classmethod
    def _decoded(cls, path: Path, name: str, wrap: Wrap, mip_filter: str,
                 colorspace: str | None) -> Texture:
        """The one decoder of every loader: OpenImageIO's reading of `path` (palette,
        grey, grey + alpha, 16-bit, CMYK JPEG all arrive as its RGB(A) or grey float
        channels, colour not multiplied by alpha); `name` in messages."""
        # Colour as the file stores it: OpenImageIO would multiply a PNG's colour by
        # its alpha, making every texel of alpha 0 black (the levels are kept straight,
        # build_pyramid averages them weighted by alpha itself).
        config = oiio.ImageSpec()
        config.attribute("oiio:UnassociatedAlpha", 1)
        with _library_output() as printed:
            inp = oiio.ImageInput.open(str(path), config)
            if inp is None:
                raise ValueError(f"{name}: cannot be read as an image "
                                 f"({_one_line(oiio.geterror(), *printed())})")
            try:
                levels, space, bits = _read_levels(inp, name, colorspace, printed)
            finally:
                inp.close()
            warning = _one_line(*printed())
        if warning:  # the image was read: what libpng said is only a warning
            warnings.warn(f"{name}: {warning}", stacklevel=3)
        stored = tuple(levels) if len(levels) > 1 else None
        return cls(levels[0], wrap=wrap, mip_filter=mip_filter, colorspace=space,
                   levels=stored, source=name, source_bits=bits)


def _read_levels(inp: oiio.ImageInput, path: str, colorspace: str | None,
                 printed: Callable[[], list[str]]) -> tuple[list[np.ndarray], str, int | None]:
    """Every stored mip level of an open image, as float32, its colour space and the
    bits of its integer channels (None: a float format)."""
    spec = inp.spec()
    if spec.nchannels > 4:
        raise ValueError(f"{path}: has {spec.nchannels} channels; at most 4 allowed")
    check_pyramid_memory(spec.width, spec.height, spec.nchannels, str(path))
    integer = spec.format.basetype in (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16)
    levels: list[np.ndarray] = []
    while inp.seek_subimage(0, len(levels)):
        pixels = inp.read_image(0, len(levels), 0, spec.nchannels, oiio.FLOAT)
        if pixels is None:
            raise ValueError(f"{path}: cannot read mip level {len(levels)} "
                             f"({_one_line(inp.geterror(), *printed())})")
        levels.append(np.asarray(pixels, np.float32).reshape(
            inp.spec().height, inp.spec().width, spec.nchannels))
    bits = 8 if spec.format.basetype in (oiio.UINT8, oiio.INT8) else 16 if integer else None
    return levels, colorspace or ("srgb" if integer else "linear"), bits


@contextlib.contextmanager
def _library_output() -> Iterator[Callable[[], list[str]]]:
    """What C libraries (libpng) print to stderr meanwhile, caught so that it reaches the
    user once, inside clraster's own message, and not as a stray line before it. Yields
    a function that returns the lines printed so far."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        def printed() -> list[str]:
            sink.seek(0)
            return sink.read().decode(errors="replace").splitlines()
        os.dup2(sink.fileno(), 2)
        try:
            yield printed
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _one_line(*texts: str) -> str:
    """Library messages as one line: each distinct line once, in order."""
    lines = [line.strip() for text in texts for line in text.splitlines()]
    return "; ".join(dict.fromkeys(line for line in lines if line))


def _as_linear_image(image: object, colorspace: str) -> np.ndarray:
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim != 3 or not 1 <= arr.shape[2] <= 4 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"image: expected shape (H, W, C) with C from 1 to 4, got {arr.shape}")
    check_pyramid_memory(arr.shape[1], arr.shape[0], arr.shape[2])
    if arr.dtype.kind in "ui":
        arr = arr.astype(np.float32) / np.iinfo(arr.dtype).max
    elif arr.dtype.kind != "f":
        raise TypeError(f"image: expected numbers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    if not np.isfinite(arr).all():
        raise ValueError("image: all texel values must be finite")
    if colorspace == "srgb":  # colour channels only: alpha is stored linear
        colour = 3 if arr.shape[2] >= 3 else 1
        arr[..., :colour] = srgb_to_linear(arr[..., :colour])
    return arr


Color = tuple[float, float, float]


def checkerboard(size: int = 512, cells: int = 16,
                 colors: tuple[Color, Color] = ((0.9, 0.9, 0.9), (0.05, 0.05, 0.05))
                 ) -> np.ndarray:
    """(size, size, 3) linear checkerboard of cells x cells squares."""
    size = validate.positive_int("size", size, maximum=16384)
    cells = validate.positive_int("cells", cells, maximum=size)
    if len(colors) != 2:
        raise ValueError(f"colors: expected two colours, got {len(colors)}")
    light, dark = (np.asarray(validate.vector(f"colors[{i}]", c, 3), np.float32)
                   for i, c in enumerate(colors))
    i = (np.arange(size) * cells // size) % 2
    board = (i[:, None] ^ i[None, :]).astype(bool)
    return np.where(board[..., None], dark, light).astype(np.float32)


def zone_plate(size: int = 512, frequency: float | None = None) -> np.ndarray:
    """(size, size, 3) zone plate cos(k r^2): frequency rising to `frequency` cycles per
    texel at the corners (default 0.5, the Nyquist limit): every aliasing shows."""
    size = validate.positive_int("size", size, maximum=16384)
    top = 0.5 if frequency is None else validate.positive("frequency", frequency)
    c = (np.arange(size) + 0.5 - size / 2)
    r2 = c[:, None] ** 2 + c[None, :] ** 2
    # phase k r^2 has frequency k r / pi cycles per texel; reach `top` at r = size / sqrt(2)
    k = np.pi * top / (size / np.sqrt(2))
    v = (0.5 + 0.5 * np.cos(k * r2)).astype(np.float32)
    return np.repeat(v[..., None], 3, axis=2)


def fence(size: int = 256, bars: int = 8, width: float = 0.4) -> np.ndarray:
    """(size, size, 4) a picket fence: `bars` vertical boards of `width` (a fraction of
    their spacing) on two rails, alpha 1 on the wood and 0 between (a cut-out)."""
    size = validate.positive_int("size", size, maximum=16384)
    bars = validate.positive_int("bars", bars, maximum=size)
    if not 0 < validate.finite("width", width) < 1:
        raise ValueError(f"width: {width!r} must lie strictly between 0 and 1")
    x = (np.arange(size) + 0.5) / size
    board = np.abs((x * bars) % 1.0 - 0.5) < width / 2
    rail = (np.abs(x - 0.3) < 0.04) | (np.abs(x - 0.75) < 0.04)
    wood = board[None, :] | rail[:, None]
    grain = 0.85 + 0.15 * np.sin(40 * x)[:, None]  # a little variation along the boards
    image = np.zeros((size, size, 4), np.float32)
    image[..., :3] = np.array([0.55, 0.38, 0.22], np.float32) * grain[..., None]
    image[..., 3] = wood
    return image


def bumps(size: int = 256, cells: int = 8, height: float = 0.5) -> np.ndarray:
    """(size, size, 3) a tangent-space normal map (rgb = n / 2 + 0.5) of cells x cells
    round domes, each `height` times its radius high (0: flat): x along the columns,
    y towards the top row, as glTF's normal maps."""
    size = validate.positive_int("size", size, maximum=16384)
    cells = validate.positive_int("cells", cells, maximum=size)
    lift = validate.non_negative("height", height)
    c = ((np.arange(size) + 0.5) * cells / size) % 1.0 * 2 - 1  # -1..1 across a cell
    x, up = c[None, :], -c[:, None]  # rows run down, the map's y up
    r2 = np.minimum(x * x + up * up, 0.81)  # domes of radius 0.9, flat between them
    inside = (x * x + up * up) < 0.81
    # h = lift sqrt(0.81 - r^2): dh/dx = -lift x / sqrt(0.81 - r^2), bounded near the rim
    root = np.sqrt(np.maximum(0.81 - r2, 0.05))
    dx = np.where(inside, -lift * x / root, 0.0)
    dy = np.where(inside, -lift * up / root, 0.0)
    n = np.stack([-dx, -dy, np.ones_like(dx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return (n * 0.5 + 0.5).astype(np.float32)


PATTERNS = {"checker": checkerboard, "zone_plate": zone_plate, "fence": fence,
            "bumps": bumps}


def as_rgba(values: np.ndarray) -> np.ndarray:
    """(K, C) to (K, 4): grey (C = 1) and grey + alpha (C = 2) fill r, g and b."""
    c = values.shape[1]
    rgba = np.ones((values.shape[0], 4), np.float32)
    if c <= 2:
        rgba[:, :3] = values[:, :1]
        if c == 2:
            rgba[:, 3] = values[:, 1]
    else:
        rgba[:, :c] = values
    return rgba
