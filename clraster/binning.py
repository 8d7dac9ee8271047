"""Triangle setup and tile binning, vectorized on the host.

Stage boundary types:
  clip-space pos (N, 4) + tris (M, 3)  ->  ScreenTriangles (clipped, snapped)
  ScreenTriangles                        ->  RasterSetup (per-triangle edge functions)
  RasterSetup                            ->  TileBins (per-tile triangle lists, CSR)

Fixed point: screen coordinates carry SUBPIXEL_BITS = 8 fractional bits. The guard
band (clipping.py) keeps every snapped coordinate below 2**17 pixels, i.e. 2**25
fixed-point units, so an edge coefficient a = Yj - Yk is below 2**26 (int32) and an
edge constant c = Xj Yk - Xk Yj below 2**51; with pixel centres below 2**22 units
(16384 pixels), a x + b y + c stays below 2**53: int64 never overflows.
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
class ScreenTriangles:
    """Triangles after clipping and snapping, in submission order. Per-vertex arrays
    are (3, T), vertex k of every triangle in row k (contiguous columns for numpy).

    x, y: (3, T) int64 fixed-point screen coordinates (y down, 8 fractional bits).
    depth: (3, T) float64 NDC z mapped to [0, 1].
    inv_w: (3, T) float64 1 / w of each vertex.
    orig_id: (T,) int32 index of the input triangle each one comes from.
    clip_index: (T,) int32, -1 for an unclipped triangle, else its row of clip_weights.
    clip_weights: (P, 3, 3) float32, row k: weights of vertex k w.r.t. the input triangle.
    """

    x: np.ndarray
    y: np.ndarray
    depth: np.ndarray
    inv_w: np.ndarray
    orig_id: np.ndarray
    clip_index: np.ndarray
    clip_weights: np.ndarray


def _project(pos: np.ndarray, height: int, width: int):
    """Clip-space points (..., 4) with w > 0 to fixed-point x, y, depth in [0, 1], 1 / w."""
    inv_w = 1.0 / pos[..., 3]
    x = np.rint((pos[..., 0] * inv_w + 1.0) * (0.5 * width * SUBPIXEL)).astype(np.int64)
    y = np.rint((1.0 - pos[..., 1] * inv_w) * (0.5 * height * SUBPIXEL)).astype(np.int64)
    depth = pos[..., 2] * inv_w * 0.5 + 0.5
    return x, y, depth, inv_w


def _outcodes(pos: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Per point, bit i set where it lies outside plane i."""
    code = np.zeros(len(pos), np.uint16)
    for i, d in enumerate(plane_distances(pos, planes).T):
        code |= (d < 0).astype(np.uint16) << np.uint16(i)
    return code


def screen_triangles(pos: np.ndarray, tris: np.ndarray, height: int, width: int
                     ) -> ScreenTriangles:
    """Cull what lies wholly outside the view, clip what crosses a plane, snap the rest."""
    planes = clip_planes(height, width)
    pos = pos.astype(np.float64, copy=False)
    clip_mask = (1 << len(planes)) - 1
    code = _outcodes(pos, np.concatenate([planes, _VIEW_PLANES]))
    corner = tris.T                                             # (3, M)
    c0, c1, c2 = code[corner[0]], code[corner[1]], code[corner[2]]
    culled = (c0 & c1 & c2) != 0          # all three outside one plane
    needs_clip = (((c0 | c1 | c2) & clip_mask) != 0) & ~culled
    plain = np.flatnonzero(~culled & ~needs_clip)
    clipped = np.flatnonzero(needs_clip)

    safe = np.where(((code & clip_mask) != 0)[:, None], [0.0, 0.0, 0.0, 1.0], pos)
    vx, vy, vdepth, vinv_w = _project(safe, height, width)
    idx = corner[:, plain]
    x, y, depth, inv_w = vx[idx], vy[idx], vdepth[idx], vinv_w[idx]
    orig_id = plain
    clip_index = np.full(plain.size, -1, dtype=np.int64)
    clip_weights = np.zeros((0, 3, 3), dtype=np.float32)

    if clipped.size:
        pieces = clip_triangles(pos[tris[clipped]], planes)
        px, py, pdepth, pinv_w = (a.T for a in _project(pieces.pos, height, width))
        x, y = np.concatenate([x, px], axis=1), np.concatenate([y, py], axis=1)
        depth = np.concatenate([depth, pdepth], axis=1)
        inv_w = np.concatenate([inv_w, pinv_w], axis=1)
        orig_id = np.concatenate([orig_id, clipped[pieces.source]])
        clip_index = np.concatenate([clip_index, np.arange(pieces.source.size)])
        clip_weights = pieces.weights.astype(np.float32)
        order = np.argsort(orig_id, kind="stable")  # back into submission order
        x, y, depth, inv_w = x[:, order], y[:, order], depth[:, order], inv_w[:, order]
        orig_id, clip_index = orig_id[order], clip_index[order]

    return ScreenTriangles(x=x, y=y, depth=depth, inv_w=inv_w,
                           orig_id=orig_id.astype(np.int32),
                           clip_index=clip_index.astype(np.int32),
                           clip_weights=clip_weights)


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


def setup_triangles(st: ScreenTriangles, height: int, width: int, cull: str) -> np.ndarray:
    """Edge functions, fill-rule bits and pixel bounds; drops culled and empty triangles.

    Returns a RASTER_TRI_DTYPE array in submission order.
    """
    x, y = st.x, st.y
    # Screen y points down, so a counter-clockwise (front) triangle has area2 < 0.
    area2 = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0])
    keep = {"none": area2 != 0, "back": area2 < 0, "front": area2 > 0}[cull]
    lo_x = np.minimum(np.minimum(x[0], x[1]), x[2])
    hi_x = np.maximum(np.maximum(x[0], x[1]), x[2])
    lo_y = np.minimum(np.minimum(y[0], y[1]), y[2])
    hi_y = np.maximum(np.maximum(y[0], y[1]), y[2])
    # Pixel centres p * 256 + 128 that lie within [lo, hi].
    px0 = np.maximum(-((HALF_PIXEL - lo_x) // SUBPIXEL), 0)
    py0 = np.maximum(-((HALF_PIXEL - lo_y) // SUBPIXEL), 0)
    px1 = np.minimum((hi_x - HALF_PIXEL) // SUBPIXEL, width - 1)
    py1 = np.minimum((hi_y - HALF_PIXEL) // SUBPIXEL, height - 1)
    keep &= (px0 <= px1) & (py0 <= py1)

    idx = np.flatnonzero(keep)
    x, y, area2 = x[:, idx], y[:, idx], area2[idx]
    sign = np.where(area2 < 0, -1, 1)
    out = np.empty(idx.size, dtype=RASTER_TRI_DTYPE)
    top_left = np.zeros(idx.size, np.int32)
    for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1))):
        a = (y[j] - y[k]) * sign
        b = (x[k] - x[j]) * sign
        out["a"][:, i] = a
        out["b"][:, i] = b
        out["c"][:, i] = (x[j] * y[k] - x[k] * y[j]) * sign
        top_left |= (((a > 0) | ((a == 0) & (b > 0))).astype(np.int32) << i)
    out["bbox"][:, 0], out["bbox"][:, 1] = px0[idx], py0[idx]
    out["bbox"][:, 2], out["bbox"][:, 3] = px1[idx], py1[idx]
    depth = st.depth[:, idx]
    out["z0"] = depth[0]
    out["dz1"] = depth[1] - depth[0]
    out["dz2"] = depth[2] - depth[0]
    out["inv_area"] = 1.0 / np.abs(area2).astype(np.float64)
    inv_w = st.inv_w[:, idx]
    scale = 1.0 / np.maximum(np.maximum(inv_w[0], inv_w[1]), inv_w[2])
    for k in range(3):
        out["inv_w"][:, k] = inv_w[k] * scale
    out["orig_id"] = st.orig_id[idx]
    out["clip_index"] = st.clip_index[idx]
    out["top_left"] = top_left
    return out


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


def bin_triangles(setup: np.ndarray, height: int, width: int, tile_size: int) -> TileBins:
    """Every (triangle, tile) pair whose tile holds a pixel centre the triangle may cover.

    Lists are sized by counting first, so no triangle is ever dropped.
    """
    tiles_x = -(-width // tile_size)
    tiles_y = -(-height // tile_size)
    n_tiles = tiles_x * tiles_y
    bbox = setup["bbox"].astype(np.int64)
    t0 = bbox[:, :2] // tile_size
    t1 = bbox[:, 2:] // tile_size
    span = t1 - t0 + 1
    count = span[:, 0] * span[:, 1]

    tri = np.repeat(np.arange(setup.size), count)
    local = np.arange(tri.size) - np.repeat(np.cumsum(count) - count, count)
    tx = t0[tri, 0] + local % span[tri, 0]
    ty = t0[tri, 1] + local // span[tri, 0]

    # Drop tiles that one edge rejects for every pixel centre of the tile: test the
    # edge at the centre where it is largest (only triangles spanning several tiles).
    multi = np.flatnonzero(count[tri] > 1)
    if multi.size:
        t, x_t, y_t = tri[multi], tx[multi], ty[multi]
        xs = np.stack([x_t * tile_size, np.minimum(x_t * tile_size + tile_size - 1, width - 1)])
        ys = np.stack([y_t * tile_size, np.minimum(y_t * tile_size + tile_size - 1, height - 1)])
        a = setup["a"][t].astype(np.int64)
        b = setup["b"][t].astype(np.int64)
        px = np.where(a > 0, xs[1][:, None], xs[0][:, None]) * SUBPIXEL + HALF_PIXEL
        py = np.where(b > 0, ys[1][:, None], ys[0][:, None]) * SUBPIXEL + HALF_PIXEL
        e = a * px + b * py + setup["c"][t]
        bias = (setup["top_left"][t][:, None] >> np.arange(3)) & 1
        rejected = ((e + bias) <= 0).any(axis=1)
        keep = np.ones(tri.size, dtype=bool)
        keep[multi[rejected]] = False
        tri, tx, ty = tri[keep], tx[keep], ty[keep]

    tile = ty * tiles_x + tx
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
