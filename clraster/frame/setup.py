"""Setup stage, on the device: per face, exact integer edge functions, the area sign
after snapping (zero area: culled), the cull mode, the top-left fill rule as bits,
depth and 1/w, and the pixel bounds the bin stage reads back."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from ..modes import CULL_MODES, RASTER_TRI_DTYPE
from .clip import ScreenGeometry
from .variant import RasterKey


@kernel_args("setup.cl", "setup_triangles")
class SetupArgs(KernelArgs):
    faces: cl.Buffer          # (T, 3) int32: input faces, then clipped pieces
    vx: cl.Buffer             # (V,) int32 fixed-point x
    vy: cl.Buffer             # (V,) int32 fixed-point y
    depth_hi: cl.Buffer       # (V,) float32, depth = hi + lo
    depth_lo: cl.Buffer
    inv_w: cl.Buffer          # (V,) float32
    skip: cl.Buffer | None    # (M,) uint8 input faces to drop (None: drop none)
    has_skip: np.int32
    piece_orig: cl.Buffer     # (P,) int32 input face of each piece
    n_input: np.int32
    count: np.int32
    width: np.int32
    height: np.int32
    cull: np.int32            # modes.CULL_MODES index
    out: cl.Buffer            # (T,) RasterTri
    bbox_out: cl.Buffer       # (T,) int4 pixel bounds, empty (x0 > x1) when culled


@dataclass(frozen=True)
class SetupTriangles:
    """tris: (T,) RasterTri on the device. bbox: (T, 4) int32 inclusive pixel bounds
    x0, y0, x1, y1 on the host (empty, x0 > x1, where setup dropped the face)."""

    tris: cl.Buffer
    bbox: np.ndarray


def run_setup(ctx: Context, geo: ScreenGeometry, key: RasterKey, width: int, height: int,
              faces_buffer: cl.Buffer | None = None) -> SetupTriangles:
    """`faces_buffer`: geo.faces already on the device (a scene's cached buffer), used
    when nothing was clipped (the faces are then the input's own)."""
    n_faces = geo.faces.shape[0]
    tris = ctx.buffer(RASTER_TRI_DTYPE.itemsize * n_faces)
    bbox = np.empty((n_faces, 4), np.int32)
    if n_faces:
        bbox_dev = ctx.buffer(bbox.nbytes)
        faces = faces_buffer if faces_buffer is not None and not geo.piece_orig.size \
            else ctx.upload(geo.faces)
        args = SetupArgs(
            faces=faces, vx=ctx.upload(geo.x), vy=ctx.upload(geo.y),
            depth_hi=ctx.upload(geo.depth_hi), depth_lo=ctx.upload(geo.depth_lo),
            inv_w=ctx.upload(geo.inv_w),
            skip=None if geo.skip is None else ctx.upload(geo.skip),
            has_skip=np.int32(geo.skip is not None), piece_orig=ctx.upload(geo.piece_orig),
            n_input=np.int32(geo.n_input_faces), count=np.int32(n_faces),
            width=np.int32(width), height=np.int32(height),
            cull=np.int32(CULL_MODES.index(key.cull)), out=tris, bbox_out=bbox_dev)
        ctx.launch(args, (), (n_faces,))
        cl.enqueue_copy(ctx.queue, bbox, bbox_dev)
    return SetupTriangles(tris=tris, bbox=bbox)
