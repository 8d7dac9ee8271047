"""Image output through OpenImageIO: EXR (every channel of a frame, float) and PNG
(8-bit: sRGB colour, or a normal or uv picture).

A file is written next to its destination under a temporary name and moved into
place only once complete, so a failed write never leaves a partial image behind
and never destroys an existing one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

FORMATS = (".exr", ".png")


def check_output(path: str | Path) -> Path:
    """Refuse, before any work, an output path that cannot be written: a wrong
    extension, a missing folder, a folder in its place, or a folder that does not let
    a file be made in it (tried with a temporary file, removed at once)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"output: '{path.name}' must end in one of {', '.join(FORMATS)}")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"output: directory does not exist: {path.parent}")
    if path.is_dir():
        raise IsADirectoryError(f"output: {path} is a directory, not an image file")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", dir=path.parent)
    except OSError as exc:
        raise PermissionError(f"output: cannot write in {path.parent} "
                              f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(tmp)
    return path


def _atomic_write(path: Path, write) -> None:
    path = check_output(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix,
                                   dir=path.parent)
    except OSError as exc:
        raise PermissionError(f"output: cannot write in {path.parent} "
                              f"({exc.strerror or exc})") from None
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a plain file is not
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# EXR channel names of each output channel (OpenEXR's conventions where they exist).
EXR_CHANNELS = {"color": ("R", "G", "B", "A"), "depth": ("Z",), "tri_id": ("id",),
                "mesh_id": ("mesh_id",), "normal": ("N.X", "N.Y", "N.Z"),
                "position": ("P.X", "P.Y", "P.Z"), "uv": ("uv.U", "uv.V"),
                "bary": ("bary.B1", "bary.B2"), "view_depth": ("viewZ",)}
PICTURES = ("color", "normal", "uv")  # the channels a PNG can show
EXACT_FLOAT_IDS = 2**24  # ids travel in EXR as float32, exact below this


def write_image(path: str | Path, color: np.ndarray, depth: np.ndarray | None = None) -> None:
    """color (H, W, 4) linear premultiplied float; depth (H, W) goes to EXR's Z channel."""
    write_frame(path, {"color": color} if depth is None else {"color": color, "depth": depth})


def write_frame(path: str | Path, outputs: dict[str, np.ndarray], picture: str = "color"
                ) -> None:
    """A frame's channels to a file. `.exr`: every channel as float32 (names in
    EXR_CHANNELS; ids exact up to 2^24). `.png`: 8-bit, the channel `picture`:
    "color" as sRGB with alpha, "normal" as a normal map (n / 2 + 0.5, alpha where a
    surface is), "uv" as red and green (clamped to [0, 1])."""
    path = Path(path)
    if path.suffix.lower() == ".exr":  # _atomic_write checks the path before writing
        _write_exr(path, outputs)
        return
    if picture not in PICTURES:
        raise ValueError(f"picture: {picture!r} is not one of {', '.join(map(repr, PICTURES))}")
    if picture not in outputs:
        raise ValueError(f"picture: the frame has no {picture!r} channel (it has "
                         f"{', '.join(outputs)}); render with it in `outputs`")
    values = np.asarray(outputs[picture], np.float32)
    if picture == "color":
        _atomic_write(path, lambda tmp: _write_srgb(np.ascontiguousarray(values), tmp))
        return
    covered = np.any(values != 0, axis=2, keepdims=True).astype(np.float32)
    shown = values * 0.5 + 0.5 if picture == "normal" else np.concatenate(
        [values, np.zeros_like(values[..., :1])], axis=2)
    rgba = np.ascontiguousarray(np.concatenate([np.clip(shown, 0, 1) * covered, covered], 2))
    _atomic_write(path, lambda tmp: _write_buf(oiio.ImageBuf(rgba), None, tmp, oiio.UINT8))


def _write_srgb(color: np.ndarray, tmp: str) -> None:
    buf = oiio.ImageBuf(color)
    buf.specmod().alpha_channel = 3
    srgb = oiio.ImageBufAlgo.colorconvert(buf, "linear", "sRGB", unpremult=True)
    if srgb.has_error:
        raise RuntimeError(f"output: sRGB conversion failed: {srgb.geterror()}")
    _write_buf(srgb, None, tmp, oiio.UINT8)


def _write_exr(path: Path, outputs: dict[str, np.ndarray]) -> None:
    planes, names = [], []
    for name in EXR_CHANNELS:
        if name not in outputs:
            continue
        values = np.asarray(outputs[name])
        if values.dtype.kind == "i" and values.size and values.max() >= EXACT_FLOAT_IDS:
            raise ValueError(f"output: {name} values reach {values.max()}; EXR carries ids "
                             f"as float32, exact only below {EXACT_FLOAT_IDS}")
        planes.append(values.reshape(*values.shape[:2], -1).astype(np.float32))
        names += EXR_CHANNELS[name]
    channels = np.ascontiguousarray(np.concatenate(planes, axis=2))

    def write(tmp: str) -> None:
        spec = oiio.ImageSpec(channels.shape[1], channels.shape[0], channels.shape[2],
                              oiio.FLOAT)
        spec.channelnames = tuple(names)
        if "A" in names:
            spec.alpha_channel = names.index("A")
        if "Z" in names:
            spec.z_channel = names.index("Z")
        spec.attribute("compression", "zip")
        spec.attribute("DateTime", "")  # no capture date: a frame always gives the same bytes
        _write_buf(oiio.ImageBuf(spec), channels, tmp, oiio.FLOAT)
    _atomic_write(path, write)


def _write_buf(buf: oiio.ImageBuf, pixels: np.ndarray | None, path: str, fmt) -> None:
    if pixels is not None and not buf.set_pixels(buf.roi, pixels):
        raise RuntimeError(f"output: {buf.geterror()}")
    if not buf.write(path, fmt):
        raise RuntimeError(f"output: cannot write {path}: {buf.geterror()}")


def read_image(path: str | Path) -> tuple[np.ndarray, tuple[str, ...]]:
    """All channels of an image as float32 (H, W, C), and the channel names."""
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise ValueError(f"{path}: cannot be read as an image ({buf.geterror()})")
    pixels = buf.get_pixels(oiio.FLOAT)
    if pixels is None or buf.has_error:
        raise ValueError(f"{path}: cannot be read as an image ({buf.geterror()})")
    return np.asarray(pixels), tuple(buf.spec().channelnames)
