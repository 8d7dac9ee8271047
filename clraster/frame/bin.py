"""Bin stage: per-tile triangle lists (CSR).

The setup kernel has counted each tile's triangles; a prefix sum over the tiles turns
the counts into list offsets and kernels/bin.cl scatters the triangle indices into the
lists on the device: O(n). The prefix sum runs on the host after reading the counts
back (a wait), or on the device (bin_layout), where a frame goes on without waiting:
then the lists get the room of earlier frames (`list_capacity`), and where that is too
little the frame draws nothing and is made again, the room grown (ListsTooShort). Lists
are always sized by counting, so no triangle is ever dropped. A triangle that spans
several tiles is tested edge by edge against each tile.

`bin_triangles` is the same binning in numpy from the pixel bounds, kept as the
reference the device path is tested against (the same pairs; each list here in
submission order, on the device in any order, which the raster kernels allow).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from ..modes import HALF_PIXEL, SUBPIXEL
from .clip import ScreenGeometry
from .clock import StageClock
from .setup import SetupTriangles
from .variant import RasterKey

# Faces per work-group of the scatter kernel.
BIN_GROUP = 256

# Work-items of the layout kernel's one work-group (each sums a run of tiles), at most.
LAYOUT_GROUP = 256
# bin.cl's build options, the same for both its kernels (one program)
BIN_OPTIONS = (f"-DLAYOUT_GROUP={LAYOUT_GROUP}",)


@kernel_args("bin.cl", "bin_layout")
class BinLayoutArgs(KernelArgs):
    counts: cl.Buffer         # setup's (2, tiles) counts
    n_tiles: np.int32
    tile_offsets: cl.Buffer   # (tiles + 1,) int32 out
    tile_cursor: cl.Buffer    # (tiles,) int32 out: the scatter's cursors
    nonempty: cl.Buffer       # (tiles,) int32 out: the non-empty tiles, in order
    summary: cl.Buffer        # (2,) int32 out: pairs listed, non-empty tiles


@kernel_args("bin.cl", "bin_scatter")
class BinScatterArgs(KernelArgs):
    tris: cl.Buffer           # setup's RasterTri
    tile_span: cl.Buffer      # setup's short4 tile ranges
    tile_slot: cl.Buffer      # setup's slots of single-tile faces
    tile_offsets: cl.Buffer   # (tiles,) int32 first slot of each tile's list
    count: np.int32
    tile_shift: np.int32
    tiles_x: np.int32
    width: np.int32
    height: np.int32
    sample_margin: np.int32   # setup's (tile tests grown for multisampling's samples)
    capacity: np.int32        # the pairs tile_tris has room for: none written past it
    tile_cursor: cl.Buffer    # (tiles,) int32, starts at each list's offset
    tile_tris: cl.Buffer      # (pairs,) int32 out


def edge_functions(x: np.ndarray, y: np.ndarray, faces: np.ndarray):
    """Host mirror of setup.cl's edge functions for some faces, for the tile test:
    (a, b, c) each (3, K) int64, oriented positive inside, and the top-left bits (3, K)."""
    fx = x[faces.T].astype(np.int64)
    fy = y[faces.T].astype(np.int64)
    area2 = (fx[1] - fx[0]) * (fy[2] - fy[0]) - (fy[1] - fy[0]) * (fx[2] - fx[0])
    sign = np.where(area2 < 0, -1, 1)
    j, k = [1, 2, 0], [2, 0, 1]
    a = (fy[j] - fy[k]) * sign
    b = (fx[k] - fx[j]) * sign
    c = (fx[j] * fy[k] - fx[k] * fy[j]) * sign
    return a, b, c, (a > 0) | ((a == 0) & (b > 0))


@dataclass(frozen=True)
class TileBins:
    """Per-tile triangle lists as CSR, each list in submission order.

    tile_size: pixels per tile side; tiles_x, tiles_y: tiles per row and column.
    offsets: (tiles_x * tiles_y + 1,) int32; tile t's triangles are
        tri_index[offsets[t]:offsets[t + 1]], indices into the setup stage's RasterTri array.
    tri_index: (K,) int32, on the device (bin_on_device) or the host (bin_triangles).
    nonempty: (E,) int32 indices of the tiles with at least one triangle.
    Where the device laid the lists out (bin_on_device of counts left there), offsets and
    nonempty are device buffers and `summary` one more: (2,) int32 the pairs the counts
    asked for and E; `capacity` is the pairs tri_index had room for (the lists are short,
    and the raster draws nothing, where the first exceeds it: check_lists).
    """

    tile_size: int
    tiles_x: int
    tiles_y: int
    offsets: np.ndarray | cl.Buffer
    tri_index: cl.Buffer | np.ndarray
    nonempty: np.ndarray | cl.Buffer
    summary: cl.Buffer | None = None
    capacity: int | None = None


class ListsTooShort(Exception):
    """A frame's tile lists, laid out on the device, had room for fewer pairs than its
    triangles needed: the frame drew nothing and must be made again (the room is grown
    for the next: list_capacity)."""


def _offsets(counts: np.ndarray) -> np.ndarray:
    offsets = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    _check_pairs(int(offsets[-1]))
    return offsets.astype(np.int32)


def _check_pairs(pairs: int) -> None:
    if pairs >= 2**31 - 1:
        raise MemoryError(f"binning: {pairs} triangle/tile pairs exceed what int32 lists "
                          "address; use a larger tile_size")


def list_capacity(ctx: Context, faces: int, tiles: int) -> int:
    """The pairs to give lists laid out on the device: the most an earlier frame of this
    context needed, with a quarter more, or, before any, two a face and two a tile
    (a dense mesh's faces mostly lie in one tile each)."""
    return max(ctx.caches.get("bin.capacity", 0), 2 * faces + 2 * tiles)


def check_lists(ctx: Context, summary: np.ndarray, capacity: int) -> None:
    """After the frame's wait: raise ListsTooShort where the lists needed more room than
    they had (`summary` read back from TileBins.summary), and grow the room of later
    frames to fit them."""
    pairs = int(summary[0])
    if pairs > capacity:
        _check_pairs(pairs)
        ctx.caches["bin.capacity"] = max(ctx.caches.get("bin.capacity", 0), pairs + pairs // 4)
        raise ListsTooShort(f"the tile lists needed {pairs} pairs, had room for {capacity}")


def bin_on_device(ctx: Context, setup: SetupTriangles, key: RasterKey, height: int,
                  width: int, clock: StageClock) -> TileBins:
    """The tile lists of setup's counts, filled on the device (the scatter kernel's
    time charged to "bin" on `clock`): laid out by the host where setup read the counts
    back, else on the device (TileBins.summary; check_lists once the frame is done)."""
    tiles_x, tiles_y = key.tiles(width, height)
    n_tiles = tiles_x * tiles_y
    if setup.tile_counts is not None:
        counts = setup.tile_counts
        offsets = _offsets(counts)
        capacity = int(offsets[-1])
        # Faces spanning several tiles follow each tile's single-tile faces.
        cursor = ctx.upload(offsets[:-1] + setup.single_counts, writable=True)
        offsets_buffer = ctx.upload(offsets[:-1])
        layout = dict(offsets=offsets, nonempty=np.flatnonzero(counts).astype(np.int32))
    else:
        capacity = list_capacity(ctx, setup.count, n_tiles)
        cursor = ctx.scratch("bin.cursor", 4 * n_tiles)
        offsets_buffer = ctx.scratch("bin.offsets", 4 * (n_tiles + 1))
        layout = dict(offsets=offsets_buffer, nonempty=ctx.scratch("bin.nonempty", 4 * n_tiles),
                      summary=ctx.scratch("bin.summary", 8))
        group = min(LAYOUT_GROUP, ctx.device.max_work_group_size)
        clock.kernel("bin", ctx.launch(BinLayoutArgs(
            counts=setup.counts, n_tiles=n_tiles, tile_offsets=offsets_buffer,
            tile_cursor=cursor, nonempty=layout["nonempty"], summary=layout["summary"]),
            BIN_OPTIONS, (group,), (group,)))
    tile_tris = ctx.scratch("bin.tile_tris", 4 * max(capacity, 1))
    if capacity:
        # Groups of BIN_GROUP faces: PoCL's own are small enough for their scheduling to
        # show (the bunny's bin stage at 480x270: about 2.2 -> 1.3 ms).
        group = min(BIN_GROUP, ctx.device.max_work_group_size)
        clock.kernel("bin", ctx.launch(BinScatterArgs(
            tris=setup.tris, tile_span=setup.tile_span, tile_slot=setup.tile_slot,
            tile_offsets=offsets_buffer, count=setup.count,
            tile_shift=key.tile_shift, tiles_x=tiles_x,
            width=width, height=height,
            sample_margin=setup.sample_margin, capacity=capacity,
            tile_cursor=cursor, tile_tris=tile_tris), BIN_OPTIONS,
            (-(-max(setup.count, 1) // group) * group,), (group,)))
    return TileBins(tile_size=key.tile_size, tiles_x=tiles_x, tiles_y=tiles_y,
                    tri_index=tile_tris, capacity=capacity, **layout)


def bin_triangles(bbox: np.ndarray, geometry: ScreenGeometry, key: RasterKey, height: int,
                  width: int) -> TileBins:
    """Every (triangle, tile) pair whose tile holds a pixel centre the triangle may cover.

    bbox: (T, 4) int32 inclusive pixel bounds from setup (empty, x0 > x1, when culled).
    Lists are sized by counting first, so no triangle is ever dropped; a triangle that
    spans several tiles is also tested against each tile's pixel centres, edge by edge.
    """
    tile_size = key.tile_size
    tiles_x, tiles_y = key.tiles(width, height)
    n_tiles = tiles_x * tiles_y
    shift = key.tile_shift
    tx0, ty0 = bbox[:, 0] >> shift, bbox[:, 1] >> shift
    span_x = np.maximum((bbox[:, 2] >> shift) - tx0 + 1, 0)
    span_y = np.maximum((bbox[:, 3] >> shift) - ty0 + 1, 0)
    span_x[bbox[:, 0] > bbox[:, 2]] = 0
    count = span_x * span_y

    single = count == 1                  # the common case of small triangles: no expansion
    multi_tri = np.flatnonzero(count > 1)
    tri_single = np.flatnonzero(single)
    tile_single = ty0[tri_single] * tiles_x + tx0[tri_single]
    if multi_tri.size:
        tri_multi, tile_multi = _spanning_pairs(multi_tri, count[multi_tri], span_x, tx0, ty0,
                                                geometry, tile_size, tiles_x, height, width)
        tri = np.concatenate([tri_single, tri_multi])
        tile = np.concatenate([tile_single, tile_multi])
        order = np.argsort(tri, kind="stable")  # back into submission order
        tri, tile = tri[order], tile[order]
    else:
        tri, tile = tri_single, tile_single
    if geometry.piece_orig.size:
        # Pieces of a clipped face take its place in submission order.
        m = geometry.n_input_faces
        submission = np.where(tri < m, tri, geometry.piece_orig[np.maximum(tri - m, 0)])
        order = np.argsort(submission, kind="stable")
        tri, tile = tri[order], tile[order]

    # A stable sort keeps submission order inside a tile; 16-bit keys sort by radix.
    key = tile.astype(np.uint16 if n_tiles <= 2**16 else np.uint32)
    order = np.argsort(key, kind="stable")
    counts = np.bincount(tile, minlength=n_tiles)
    return TileBins(tile_size=tile_size, tiles_x=tiles_x, tiles_y=tiles_y,
                    offsets=_offsets(counts),
                    tri_index=tri[order].astype(np.int32),
                    nonempty=np.flatnonzero(counts).astype(np.int32))


def _spanning_pairs(multi_tri: np.ndarray, count: np.ndarray, span_x: np.ndarray,
                    tx0: np.ndarray, ty0: np.ndarray, geometry: ScreenGeometry, tile_size: int,
                    tiles_x: int, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The (triangle, tile) pairs of triangles whose bounds span several tiles, less the
    tiles that one edge rejects for every pixel centre (tested where it is largest)."""
    tri = np.repeat(multi_tri, count)
    local = np.arange(tri.size) - np.repeat(np.cumsum(count) - count, count)
    sx = span_x[tri]
    tx = tx0[tri] + local % sx
    ty = ty0[tri] + local // sx
    a, b, e_c, top_left = edge_functions(geometry.vertices["x"], geometry.vertices["y"],
                                         geometry.faces[multi_tri])
    where = np.repeat(np.arange(multi_tri.size), count)
    xs0 = tx * tile_size
    xs1 = np.minimum(xs0 + tile_size - 1, width - 1)
    ys0 = ty * tile_size
    ys1 = np.minimum(ys0 + tile_size - 1, height - 1)
    keep = np.ones(tri.size, dtype=bool)
    for i in range(3):
        ai, bi = a[i][where], b[i][where]
        px = np.where(ai > 0, xs1, xs0).astype(np.int64) * SUBPIXEL + HALF_PIXEL
        py = np.where(bi > 0, ys1, ys0).astype(np.int64) * SUBPIXEL + HALF_PIXEL
        keep &= ai * px + bi * py + e_c[i][where] + top_left[i][where] > 0
    return tri[keep], (ty * tiles_x + tx)[keep]
