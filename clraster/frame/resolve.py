"""Resolve stage: supersampled colour box-filtered to pixels (id and depth from the
sample nearest each pixel centre), then everything read back into numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from .raster import DeviceFragments
from .variant import VariantKey


@kernel_args("shade.cl", "resolve")
class ResolveArgs(KernelArgs):
    color_in: cl.Buffer
    id_in: cl.Buffer
    depth_in: cl.Buffer
    factor: np.int32           # samples per pixel side
    width: np.int32            # output pixels
    height: np.int32
    color_out: cl.Buffer
    id_out: cl.Buffer
    depth_out: cl.Buffer


@dataclass(frozen=True)
class ResolvedImage:
    """color (H, W, 4) float32 premultiplied; depth (H, W) float32; tri_id (H, W) int32."""

    color: np.ndarray
    depth: np.ndarray
    tri_id: np.ndarray


def run_resolve(ctx: Context, color: cl.Buffer, frags: DeviceFragments, key: VariantKey,
                height: int, width: int) -> ResolvedImage:
    factor = frags.width // width
    tri_id, depth = frags.tri_id, frags.depth
    if factor > 1:
        n = height * width
        args = ResolveArgs(color_in=color, id_in=frags.tri_id, depth_in=frags.depth,
                           factor=np.int32(factor), width=np.int32(width),
                           height=np.int32(height), color_out=ctx.buffer(16 * n),
                           id_out=ctx.buffer(4 * n), depth_out=ctx.buffer(4 * n))
        ctx.launch(args, key.shade_options(), (width, height))
        color, tri_id, depth = args.color_out, args.id_out, args.depth_out
    color, depth, tri_id = ctx.read_all([(color, (height, width, 4), np.float32),
                                         (depth, (height, width), np.float32),
                                         (tri_id, (height, width), np.int32)])
    return ResolvedImage(color=color, depth=depth, tri_id=tri_id)
