"""interpolate(): any per-vertex attribute at every pixel of a visibility buffer, for
users who shade in numpy (as nvdiffrast's `interpolate` does)."""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from .. import validate
from ..context import Context, KernelArgs, kernel_args
from .raster import Fragments


@kernel_args("outputs.cl", "interpolate_attributes")
class InterpolateArgs(KernelArgs):
    tri_id: cl.Buffer
    bary: cl.Buffer
    faces: cl.Buffer
    attributes: cl.Buffer      # (N, C) float32
    channels: np.int32
    n_pixels: np.int32
    out: cl.Buffer


def interpolate(ctx: Context, fragments: Fragments, attributes: object, faces: object
                ) -> np.ndarray:
    """(H, W, C) float32: the attributes (N, C) of the vertices of `faces` (M, 3) (the
    faces `fragments` was rasterized from) interpolated at every pixel with the
    fragments' perspective-correct weights; 0 where no triangle covers the pixel."""
    if not isinstance(fragments, Fragments):
        raise TypeError(f"fragments: expected clraster.Fragments (from rasterize), got "
                        f"{type(fragments).__name__}")
    values = np.asarray(attributes) if np.ndim(attributes) != 1 else \
        np.asarray(attributes)[:, None]
    values = validate.float_array("attributes", values, (None, None))
    faces = validate.index_array("faces", faces, (None, 3), len(values))
    tri_id = fragments.tri_id
    if tri_id.size and tri_id.max() >= len(faces):
        raise ValueError(f"faces: the fragments cover triangle {tri_id.max()}, but faces has "
                         f"only {len(faces)}: pass the faces they were rasterized from")
    h, w = tri_id.shape
    channels = max(values.shape[1], 1)
    args = InterpolateArgs(
        tri_id=ctx.upload(np.ascontiguousarray(tri_id, np.int32)),
        bary=ctx.upload(np.ascontiguousarray(fragments.bary, np.float32)),
        faces=ctx.upload(faces), attributes=ctx.upload(values), channels=np.int32(channels),
        n_pixels=np.int32(h * w), out=ctx.frame_buffer(4 * h * w * channels))
    ctx.launch(args, (), *ctx.work_range((h * w,)))
    return ctx.read(args.out, (h, w, channels), np.float32)
