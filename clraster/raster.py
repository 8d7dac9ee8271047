"""The rasterizer alone: clip-space triangles in, a visibility buffer out."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pyopencl as cl

from . import validate
from .binning import (
    CULL_MODES,
    RASTER_TRI_DTYPE,
    bin_triangles,
    screen_geometry,
)
from .context import Context
from .variant import raster_options

# Every buffer the raster kernel writes, per pixel: id, depth, two weights.
RASTER_BYTES_PER_PIXEL = 4 + 4 + 8


@dataclass(frozen=True)
class Fragments:
    """What covers each pixel centre.

    tri_id: (H, W) int32 index of the covering input triangle; -1 where none does.
    bary: (H, W, 2) float32 perspective-correct barycentric weights of vertices 1
        and 2 of that triangle (vertex 0's is 1 - b1 - b2); 0 where empty.
    depth: (H, W) float32 NDC z mapped to [0, 1]; +inf where empty.
    """

    tri_id: np.ndarray
    bary: np.ndarray
    depth: np.ndarray


@dataclass
class DeviceFragments:
    """The visibility buffer left on the device for the shade stage (same layout)."""

    height: int
    width: int
    tri_id: cl.Buffer
    bary: cl.Buffer
    depth: cl.Buffer
    timings: dict[str, float] = field(default_factory=dict)

    def read(self, ctx: Context) -> Fragments:
        h, w = self.height, self.width
        return Fragments(tri_id=ctx.read(self.tri_id, (h, w), np.int32),
                         bary=ctx.read(self.bary, (h, w, 2), np.float32),
                         depth=ctx.read(self.depth, (h, w), np.float32))


def check_geometry(pos: object, tris: object) -> tuple[np.ndarray, np.ndarray]:
    """pos (N, 4) finite floats and tris (M, 3) indices into pos, as float32 / int32."""
    pos = validate.float_array("pos", pos, (None, 4))
    tris = validate.index_array("tris", tris, (None, 3), pos.shape[0])
    return pos, tris


def rasterize(ctx: Context, pos: object, tris: object, resolution: tuple[int, int], *,
              tile_size: int = 16, cull: str = "none") -> Fragments:
    """Rasterize clip-space triangles (OpenGL conventions) into a visibility buffer.

    pos: (N, 4) float32 clip-space positions, x, y, z in [-w, w] inside the view.
    tris: (M, 3) int32 vertex indices; counter-clockwise in NDC is front-facing.
    resolution: (H, W); image row 0 is the top, pixel centres at (x + 0.5, y + 0.5).
    cull: "none", "back" or "front".
    """
    pos, tris = check_geometry(pos, tris)
    height, width = validate.resolution(resolution)
    tile_size = validate.tile_size(tile_size)
    validate.choice("cull", cull, CULL_MODES)
    frags = rasterize_to_device(ctx, pos, tris, height, width, tile_size=tile_size, cull=cull)
    return frags.read(ctx)


def rasterize_to_device(ctx: Context, pos: np.ndarray, tris: np.ndarray, height: int,
                        width: int, *, tile_size: int, cull: str,
                        options: tuple[str, ...] | None = None,
                        features: np.ndarray | None = None,
                        serial_tiles: bool | None = None,
                        faces_buffer: cl.Buffer | None = None) -> DeviceFragments:
    """Clip, set up, bin on the host; rasterize on the device; leave results there.

    Arguments must already be checked. `options` are raster.cl's build options
    (variant.raster_options); by default perspective-correct weights. `features`
    is VariantKey.runtime_features (read by an ubershader build only).
    `serial_tiles`: one work-item per tile walking each triangle's own pixels (the
    default on CPU devices, where it visits far fewer pixels) instead of one per pixel
    (the default on GPUs); both give identical results. `faces_buffer`: `tris`
    already on the device (a scene's cached buffer), used when nothing is clipped.
    """
    timings: dict[str, float] = {}
    t = time.perf_counter()
    geo = screen_geometry(pos, tris, height, width)
    timings["clip"] = time.perf_counter() - t

    t = time.perf_counter()
    q = ctx.queue
    n_faces = geo.faces.shape[0]
    setup = ctx.buffer(RASTER_TRI_DTYPE.itemsize * n_faces)
    bbox_dev = ctx.buffer(16 * n_faces)
    bbox = np.empty((n_faces, 4), np.int32)
    if n_faces:
        kernel = ctx.kernel("setup.cl", (), "setup_triangles")
        skip = geo.skip if geo.skip is not None else np.zeros(1, np.uint8)
        kernel(q, (n_faces,), None, faces_buffer if faces_buffer is not None and
               geo.faces is tris else ctx.upload(geo.faces), ctx.upload(geo.x),
               ctx.upload(geo.y), ctx.upload(geo.depth_hi), ctx.upload(geo.depth_lo),
               ctx.upload(geo.inv_w), ctx.upload(skip), np.int32(geo.skip is not None),
               ctx.upload(geo.piece_orig), np.int32(geo.n_input_faces), np.int32(n_faces),
               np.int32(width), np.int32(height), np.int32(CULL_MODES.index(cull)),
               setup, bbox_dev)
        cl.enqueue_copy(q, bbox, bbox_dev)
    timings["setup"] = time.perf_counter() - t

    t = time.perf_counter()
    bins = bin_triangles(bbox, geo, height, width, tile_size)
    timings["bin"] = time.perf_counter() - t

    t = time.perf_counter()
    n_pixels = height * width
    out_id = ctx.buffer(4 * n_pixels)
    out_depth = ctx.buffer(4 * n_pixels)
    out_bary = ctx.buffer(8 * n_pixels)
    if serial_tiles is None:
        serial_tiles = bool(ctx.device.type & cl.device_type.CPU)
    if not serial_tiles or not bins.nonempty.size:  # the serial kernel writes every pixel
        cl.enqueue_fill_buffer(q, out_id, np.int32(-1), 0, 4 * n_pixels)
        cl.enqueue_fill_buffer(q, out_depth, np.float32(np.inf), 0, 4 * n_pixels)
        cl.enqueue_fill_buffer(q, out_bary, np.float32(0), 0, 8 * n_pixels)
    timings["upload"] = 0.0
    if bins.nonempty.size:
        options = options or raster_options(tile_size, False)
        n_tiles = bins.tiles_x * bins.tiles_y
        tiles = np.arange(n_tiles, dtype=np.int32) if serial_tiles else bins.nonempty
        args = (ctx.upload(tiles), ctx.upload(bins.offsets), ctx.upload(bins.tri_index),
                setup, ctx.upload(geo.clip_weights.reshape(-1)),
                np.int32(bins.tiles_x), np.int32(width), np.int32(height),
                features if features is not None else np.zeros(8, np.int32),
                out_id, out_depth, out_bary)
        timings["upload"] = time.perf_counter() - t
        t = time.perf_counter()
        if serial_tiles:
            kernel = ctx.kernel("raster.cl", options, "raster_tiles_serial")
            kernel(q, (n_tiles,), (1,), *args)
        else:
            group = min(tile_size, 16)
            per_tile = (tile_size // group) ** 2
            kernel = ctx.kernel("raster.cl", options, "raster_tiles")
            kernel(q, (group * per_tile * bins.nonempty.size, group), (group, group), *args)
    q.finish()
    timings["raster"] = time.perf_counter() - t
    return DeviceFragments(height=height, width=width, tri_id=out_id, bary=out_bary,
                           depth=out_depth, timings=timings)

