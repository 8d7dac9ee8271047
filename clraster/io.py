"""Image output through OpenImageIO: EXR (float RGBA + Z) and PNG (8-bit sRGB).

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


def write_image(path: str | Path, color: np.ndarray, depth: np.ndarray | None = None) -> None:
    """color (H, W, 4) linear premultiplied float; depth (H, W) goes to EXR's Z channel."""
    path = Path(path)
    suffix = path.suffix.lower()
    check_output(path)
    color = np.ascontiguousarray(color, dtype=np.float32)
    if suffix == ".exr":
        channels = color if depth is None else np.concatenate(
            [color, np.asarray(depth, np.float32)[..., None]], axis=2)
        names = ("R", "G", "B", "A", "Z")[: channels.shape[2]]

        def write(tmp: str) -> None:
            spec = oiio.ImageSpec(channels.shape[1], channels.shape[0], channels.shape[2],
                                  oiio.FLOAT)
            spec.channelnames = names
            spec.alpha_channel = 3
            if depth is not None:
                spec.z_channel = 4
            spec.attribute("compression", "zip")
            _write_buf(oiio.ImageBuf(spec), channels, tmp, oiio.FLOAT)
    else:
        def write(tmp: str) -> None:
            buf = oiio.ImageBuf(np.ascontiguousarray(color))
            buf.specmod().alpha_channel = 3
            srgb = oiio.ImageBufAlgo.colorconvert(buf, "linear", "sRGB", unpremult=True)
            if srgb.has_error:
                raise RuntimeError(f"output: sRGB conversion failed: {srgb.geterror()}")
            _write_buf(srgb, None, tmp, oiio.UINT8)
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
