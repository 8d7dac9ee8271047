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
    """Triangles after clipping and snapping, in submission order.

    xy: (T, 3, 2) int64 fixed-point screen coordinates (y down, 8 fractional bits).
    depth: (T, 3) float64 NDC z mapped to [0, 1].
    inv_w: (T, 3) float64 1 / w of each vertex.
    orig_id: (T,) int32 index of the input triangle each one comes from.
    clip_index: (T,) int32, -1 for an unclipped triangle, else its row of clip_weights.
    clip_weights: (P, 3, 3) float32, row k: weights of vertex k w.r.t. the input triangle.
    """

    xy: np.ndarray
    depth: np.ndarray
    inv_w: np.ndarray
    orig_id: np.ndarray
    clip_index: np.ndarray
    clip_weights: np.ndarray


def _project(pos: np.ndarray, height: int, width: int):
    """Clip-space points (..., 4) with w > 0 to fixed-point xy, depth in [0, 1], 1 / w."""
    inv_w = 1.0 / pos[..., 3]
    sx = (pos[..., 0] * inv_w + 1.0) * (0.5 * width)
    sy = (1.0 - pos[..., 1] * inv_w) * (0.5 * height)
    xy = np.rint(np.stack([sx, sy], axis=-1) * SUBPIXEL).astype(np.int64)
    depth = pos[..., 2] * inv_w * 0.5 + 0.5
    return xy, depth, inv_w


def screen_triangles(pos: np.ndarray, tris: np.ndarray, height: int, width: int
                     ) -> ScreenTriangles:
    """Cull what lies wholly outside the view, clip what crosses a plane, snap the rest."""
    planes = clip_planes(height, width)
    pos = pos.astype(np.float64, copy=False)
    outside_clip = plane_distances(pos, planes) < 0            # (N, 6)
    outside_view = plane_distances(pos, _VIEW_PLANES) < 0      # (N, 5)
    culled = (outside_clip[tris].all(axis=1).any(axis=1)
              | outside_view[tris].all(axis=1).any(axis=1))
    vertex_needs_clip = outside_clip.any(axis=1)
    needs_clip = vertex_needs_clip[tris].any(axis=1) & ~culled
    plain = np.flatnonzero(~culled & ~needs_clip)
    clipped = np.flatnonzero(needs_clip)

    safe = np.where(vertex_needs_clip[:, None], [0.0, 0.0, 0.0, 1.0], pos)
    v_xy, v_depth, v_inv_w = _project(safe, height, width)
    plain_tris = tris[plain]
    xy, depth, inv_w = v_xy[plain_tris], v_depth[plain_tris], v_inv_w[plain_tris]
    orig_id = plain
    clip_index = np.full(plain.size, -1, dtype=np.int64)
    clip_weights = np.zeros((0, 3, 3), dtype=np.float32)

    if clipped.size:
        pieces = clip_triangles(pos[tris[clipped]], planes)
        p_xy, p_depth, p_inv_w = _project(pieces.pos, height, width)
        xy = np.concatenate([xy, p_xy])
        depth = np.concatenate([depth, p_depth])
        inv_w = np.concatenate([inv_w, p_inv_w])
        orig_id = np.concatenate([orig_id, clipped[pieces.source]])
        clip_index = np.concatenate([clip_index, np.arange(pieces.source.size)])
        clip_weights = pieces.weights.astype(np.float32)
        order = np.argsort(orig_id, kind="stable")  # back into submission order
        xy, depth, inv_w = xy[order], depth[order], inv_w[order]
        orig_id, clip_index = orig_id[order], clip_index[order]

    return ScreenTriangles(xy=xy, depth=depth, inv_w=inv_w,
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
    x, y = st.xy[..., 0], st.xy[..., 1]
    j, k = [1, 2, 0], [2, 0, 1]
    a = y[:, j] - y[:, k]
    b = x[:, k] - x[:, j]
    c = x[:, j] * y[:, k] - x[:, k] * y[:, j]
    area2 = c.sum(axis=1)  # E0 + E1 + E2 is constant: the a and b terms cancel
    # Screen y points down, so a counter-clockwise (front) triangle has area2 < 0.
    keep = {"none": area2 != 0, "back": area2 < 0, "front": area2 > 0}[cull]
    sign = np.where(area2 < 0, -1, 1)[:, None]
    a, b, c = a * sign, b * sign, c * sign

    lo, hi = st.xy.min(axis=1), st.xy.max(axis=1)
    # Pixel centres p * 256 + 128 that lie within [lo, hi].
    p0 = np.maximum(-((HALF_PIXEL - lo) // SUBPIXEL), 0)
    p1 = np.minimum((hi - HALF_PIXEL) // SUBPIXEL, [width - 1, height - 1])
    keep &= (p0 <= p1).all(axis=1)

    idx = np.flatnonzero(keep)
    out = np.zeros(idx.size, dtype=RASTER_TRI_DTYPE)
    out["c"] = c[idx]
    out["a"] = a[idx]
    out["b"] = b[idx]
    out["bbox"] = np.concatenate([p0[idx], p1[idx]], axis=1)
    depth = st.depth[idx]
    out["z0"] = depth[:, 0]
    out["dz1"] = depth[:, 1] - depth[:, 0]
    out["dz2"] = depth[:, 2] - depth[:, 0]
    out["inv_area"] = 1.0 / np.abs(area2[idx]).astype(np.float64)
    inv_w = st.inv_w[idx]
    out["inv_w"] = inv_w / inv_w.max(axis=1, keepdims=True)
    out["orig_id"] = st.orig_id[idx]
    out["clip_index"] = st.clip_index[idx]
    top_left = (a[idx] > 0) | ((a[idx] == 0) & (b[idx] > 0))
    out["top_left"] = top_left @ np.array([1, 2, 4])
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
