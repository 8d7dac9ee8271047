"""Projection, culling and tile binning on the host (vectorized numpy); the
per-triangle setup itself runs on the device (kernels/setup.cl).

Stage boundary types:
  clip-space pos (N, 4) + tris (M, 3)  ->  ScreenGeometry (snapped vertices, clipped
                                             pieces appended, faces to drop)
  ScreenGeometry -> device setup         ->  RasterTri array and pixel bounds (T, 4)
  pixel bounds (+ edges of big triangles) ->  TileBins (per-tile triangle lists, CSR)

Fixed point: screen coordinates carry SUBPIXEL_BITS = 8 fractional bits. The guard
band (clipping.py) keeps every snapped coordinate below 2**17 pixels, i.e. 2**25
fixed-point units (int32), so an edge coefficient a = Yj - Yk is below 2**26 (int32)
and an edge constant c = Xj Yk - Xk Yj below 2**51; with pixel centres below 2**22
units (16384 pixels), a x + b y + c stays below 2**53: int64 never overflows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clipping import clip_planes, clip_triangles, plane_distances

SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS
HALF_PIXEL = SUBPIXEL // 2
CULL_MODES = ("none", "back", "front")

# Planes used only to discard triangles wholly outside the view (never to cut).
_VIEW_PLANES = np.array([
    [0.0, 0.0, -1.0, 1.0, 0.0],   # far: z <= w
    [-1.0, 0.0, 0.0, 1.0, 0.0],   # x <= w
    [1.0, 0.0, 0.0, 1.0, 0.0],    # x >= -w
    [0.0, -1.0, 0.0, 1.0, 0.0],   # y <= w
    [0.0, 1.0, 0.0, 1.0, 0.0],    # y >= -w
])


@dataclass(frozen=True)
class ScreenGeometry:
    """Snapped vertices and the faces the device setup turns into triangles.

    x, y: (V,) int32 fixed-point screen coordinates (y down, 8 fractional bits) of
        the N input vertices, then of the 3 vertices of each clipped piece. An input
        vertex outside a clip plane holds 0: no face that setup keeps uses it.
    depth_hi, depth_lo: (V,) float32 NDC z mapped to [0, 1], as a float64 split in two
        float32 (depth = hi + lo), so depth differences keep float64 accuracy.
    inv_w: (V,) float32 1 / w.
    faces: (T, 3) int32: the M input faces, then one per clipped piece.
    skip: (M,) uint8 where setup must drop an input face (wholly outside a plane, or
        replaced by its pieces), or None when it drops none.
    piece_orig: (P,) int32 input face of each piece; clip_weights: (P, 3, 3) float32,
        row k the weights of piece vertex k with respect to that input face.
    """

    x: np.ndarray
    y: np.ndarray
    depth_hi: np.ndarray
    depth_lo: np.ndarray
    inv_w: np.ndarray
    faces: np.ndarray
    skip: np.ndarray | None
    piece_orig: np.ndarray
    clip_weights: np.ndarray

    @property
    def n_input_faces(self) -> int:
        return self.faces.shape[0] - self.piece_orig.shape[0]


def _project(pos: np.ndarray, height: int, width: int):
    """Clip-space points (..., 4) with w > 0 to fixed-point x, y (int32), depth split
    in two float32, and 1 / w (float32)."""
    with np.errstate(all="ignore"):
        inv_w = 1.0 / pos[..., 3]
        sx = (pos[..., 0] * inv_w + 1.0) * (0.5 * width * SUBPIXEL)
        sy = (1.0 - pos[..., 1] * inv_w) * (0.5 * height * SUBPIXEL)
        depth = pos[..., 2] * inv_w * 0.5 + 0.5
    # Clipping keeps points inside the guard band (|coordinates| < 2**25); the clamp
    # only makes sure a point on its boundary can never cast out of the int32 range.
    limit = 2.0**26
    x = np.rint(np.clip(np.nan_to_num(sx), -limit, limit)).astype(np.int32)
    y = np.rint(np.clip(np.nan_to_num(sy), -limit, limit)).astype(np.int32)
    hi = depth.astype(np.float32)
    lo = (depth - hi).astype(np.float32)
    return x, y, hi, lo, inv_w.astype(np.float32)


def _outcodes(pos: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Per point, bit i set where it lies outside plane i (at most 16 planes)."""
    outside = plane_distances(pos, planes) < 0
    return np.packbits(outside, axis=1, bitorder="little").view("<u2")[:, 0] \
        if planes.shape[0] > 8 else np.packbits(outside, axis=1, bitorder="little")[:, 0]


def screen_geometry(pos: np.ndarray, tris: np.ndarray, height: int, width: int
                    ) -> ScreenGeometry:
    """Snap the vertices; cull faces wholly outside a plane and clip those crossing one
    (only when some vertex lies outside a clip plane is anything per face done here)."""
    planes = clip_planes(height, width)
    pos = pos.astype(np.float64, copy=False)
    clip_mask = (1 << len(planes)) - 1
    code = _outcodes(pos, np.concatenate([planes, _VIEW_PLANES])).astype(np.uint16)
    outside_clip = (code & clip_mask) != 0
    safe = np.where(outside_clip[:, None], [0.0, 0.0, 0.0, 1.0], pos) \
        if outside_clip.any() else pos
    x, y, hi, lo, inv_w = _project(safe, height, width)
    no_pieces = (np.zeros(0, np.int32), np.zeros((0, 3, 3), np.float32))
    if not outside_clip.any():
        # Setup culls what lies off the screen itself; nothing needs cutting.
        return ScreenGeometry(x, y, hi, lo, inv_w, tris, None, *no_pieces)
    c0, c1, c2 = code[tris[:, 0]], code[tris[:, 1]], code[tris[:, 2]]
    culled = (c0 & c1 & c2) != 0                      # all three outside one plane
    needs_clip = (((c0 | c1 | c2) & clip_mask) != 0) & ~culled
    skip = (culled | needs_clip).astype(np.uint8)
    clipped = np.flatnonzero(needs_clip)
    if not clipped.size:
        return ScreenGeometry(x, y, hi, lo, inv_w, tris, skip, *no_pieces)
    pieces = clip_triangles(pos[tris[clipped]], planes)
    px, py, phi, plo, pinv_w = _project(pieces.pos.reshape(-1, 4), height, width)
    n = len(pos)
    piece_faces = n + np.arange(3 * len(pieces.source), dtype=np.int32).reshape(-1, 3)
    return ScreenGeometry(
        x=np.concatenate([x, px]), y=np.concatenate([y, py]),
        depth_hi=np.concatenate([hi, phi]), depth_lo=np.concatenate([lo, plo]),
        inv_w=np.concatenate([inv_w, pinv_w]),
        faces=np.concatenate([tris, piece_faces]), skip=skip,
        piece_orig=clipped[pieces.source].astype(np.int32),
        clip_weights=pieces.weights.astype(np.float32))


# The layout of `RasterTri` in kernels/raster_common.h; tests check they agree.
RASTER_TRI_DTYPE = np.dtype([
    ("c", np.int64, 3),        # edge constants, edge i is opposite vertex i
    ("a", np.int32, 3),        # d/dx of the edge functions (per fixed-point unit)
    ("b", np.int32, 3),        # d/dy
    ("bbox", np.int32, 4),     # inclusive pixel bounds x0, y0, x1, y1, inside the frame
    ("z0", np.float32),        # depth at vertex 0
    ("dz1", np.float32),       # depth at vertex 1 minus z0
    ("dz2", np.float32),       # depth at vertex 2 minus z0
    ("inv_area", np.float32),  # 1 / (a x + b y + c summed over the three edges)
    ("inv_w", np.float32, 3),  # 1 / w per vertex, scaled so the largest is 1
    ("orig_id", np.int32),
    ("clip_index", np.int32),
    ("top_left", np.int32),    # bit i: edge i is a top or left edge and owns its pixels
], align=True)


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
        tri_index[offsets[t]:offsets[t + 1]], indices into the RasterSetup array.
    tri_index: (K,) int32.
    nonempty: (E,) int32 indices of the tiles with at least one triangle.
    """

    tile_size: int
    tiles_x: int
    tiles_y: int
    offsets: np.ndarray
    tri_index: np.ndarray
    nonempty: np.ndarray


def bin_triangles(bbox: np.ndarray, geometry: ScreenGeometry, height: int, width: int,
                  tile_size: int) -> TileBins:
    """Every (triangle, tile) pair whose tile holds a pixel centre the triangle may cover.

    bbox: (T, 4) int32 inclusive pixel bounds from setup (empty, x0 > x1, when culled).
    Lists are sized by counting first, so no triangle is ever dropped; a triangle that
    spans several tiles is also tested against each tile's pixel centres, edge by edge.
    """
    tiles_x = -(-width // tile_size)
    tiles_y = -(-height // tile_size)
    n_tiles = tiles_x * tiles_y
    shift = tile_size.bit_length() - 1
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
        c = count[multi_tri]
        tri = np.repeat(multi_tri, c)
        local = np.arange(tri.size) - np.repeat(np.cumsum(c) - c, c)
        sx = span_x[tri]
        tx = tx0[tri] + local % sx
        ty = ty0[tri] + local // sx
        # Drop tiles that one edge rejects for every pixel centre of the tile: test
        # the edge at the tile's pixel centre where it is largest.
        a, b, e_c, top_left = edge_functions(geometry.x, geometry.y, geometry.faces[multi_tri])
        where = np.repeat(np.arange(multi_tri.size), c)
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
        tri = np.concatenate([tri_single, tri[keep]])
        tile = np.concatenate([tile_single, (ty * tiles_x + tx)[keep]])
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
    offsets = np.zeros(n_tiles + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    if offsets[-1] >= 2**31:
        raise MemoryError(f"binning: {offsets[-1]} triangle/tile pairs exceed the 2**31 "
                          "that int32 lists address; use a larger tile_size")
    return TileBins(tile_size=tile_size, tiles_x=tiles_x, tiles_y=tiles_y,
                    offsets=offsets.astype(np.int32),
                    tri_index=tri[order].astype(np.int32),
                    nonempty=np.flatnonzero(counts).astype(np.int32))
