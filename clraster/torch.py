"""nvdiffrast's operations for PyTorch, with the rasterization on any OpenCL device
(`pip install "clraster[torch]"`): code written against `nvdiffrast.torch` ports by
changing its import and its context.

- `rasterize(ctx, pos, tri, resolution, ranges=None, grad_db=True) -> (rast, rast_db)`
- `interpolate(attr, rast, tri, rast_db=None, diff_attrs=None) -> (out, out_da)`
- `texture(tex, uv, uv_da=None, mip=None, filter_mode="auto", boundary_mode="wrap",
  max_mip_level=None)`
- `antialias(color, rast, pos, tri, topology_hash=None, pos_gradient_boost=1.0)`

Which triangle covers each pixel centre is decided by clraster's exact rasterizer on
the OpenCL device (not differentiable, as in nvdiffrast); everything that depends on
the vertex positions continuously is then evaluated again in PyTorch from `pos`, so
autograd carries gradients from the barycentrics, depth and their screen derivatives
to `pos`, from interpolated attributes to `attr` and `rast`, and from texture lookups
to `tex` (every mip level, through the pyramid), `uv` and `uv_da`.

Conventions are nvdiffrast's: clip-space `pos` (B, V, 4) (instanced mode) or (V, 4) with
`ranges` (B, 2) of (first triangle, count) (range mode); `rast` (B, H, W, 4) =
(u, v, z/w, triangle_id + 1), 0 where empty, with u, v the weights of the triangle's
vertices 0 and 1 (vertex 2's is 1 - u - v); image rows bottom-up (OpenGL's y up: row 0
is NDC y = -1); `rast_db` (B, H, W, 4) = (du/dX, du/dY, dv/dX, dv/dY) per pixel;
texture coordinates with (0, 0) at the first texel's corner. Where this differs from
nvdiffrast: mip-mapped filters need texture sides that halve down to 1 (powers of
two); boundary_mode "cube" is not supported; `topology_hash` is a `Topology` (made by
`Topology(tri)`, not `antialias_construct_topology_hash`); tensors live on the CPU (the
OpenCL device holds only the rasterization); the work is in PyTorch operations, not
fused kernels, so large images cost more than on nvdiffrast's GPU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F

from .context import Context
from .frame.raster import rasterize as cl_rasterize

FILTER_MODES = ("auto", "nearest", "linear", "linear-mipmap-nearest", "linear-mipmap-linear")
BOUNDARY_MODES = ("wrap", "clamp", "zero")


class RasterizeCLContext:
    """nvdiffrast's RasterizeGLContext / RasterizeCudaContext: here an OpenCL device
    (`device`: an index, a name substring or None for CLRASTER_DEVICE / the first)."""

    def __init__(self, device: str | int | None = None) -> None:
        self.cl = Context(device)


def rasterize(ctx: RasterizeCLContext, pos: torch.Tensor, tri: torch.Tensor,
              resolution: Sequence[int], ranges: torch.Tensor | None = None,
              grad_db: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """The visibility of each pixel centre and its barycentrics (see the module's
    conventions). Gradients flow from u, v, z/w and rast_db to `pos`."""
    if not isinstance(ctx, RasterizeCLContext):
        raise TypeError(f"ctx: expected a RasterizeCLContext, got {type(ctx).__name__}")
    height, width = (int(r) for r in resolution)
    tri = _triangles(tri)
    views = _views(pos, tri, ranges)
    rasts, dbs = [], []
    for clip, faces, first in views:
        frags = cl_rasterize(ctx.cl, clip.detach().to(torch.float32).numpy(),
                             faces.numpy(), (height, width))
        ids = torch.from_numpy(np.ascontiguousarray(frags.tri_id[::-1]).astype(np.int64))
        rast, db = _barycentrics(clip, faces, ids, height, width)
        rast = torch.cat([rast[..., :3], torch.where(ids >= 0, ids + 1 + first, 0)
                          .to(rast.dtype)[..., None]], dim=-1)
        rasts.append(rast)
        dbs.append(db)
    rast, db = torch.stack(rasts), torch.stack(dbs)
    return rast, db if grad_db else torch.zeros_like(db)


def _triangles(tri: torch.Tensor) -> torch.Tensor:
    if not isinstance(tri, torch.Tensor) or tri.ndim != 2 or tri.shape[1] != 3:
        raise ValueError(f"tri: expected a (T, 3) integer tensor, got "
                         f"{getattr(tri, 'shape', type(tri).__name__)}")
    if tri.dtype not in (torch.int32, torch.int64):
        raise TypeError(f"tri: expected int32 indices, got {tri.dtype}")
    return tri.to(torch.int64)


def _views(pos: torch.Tensor, tri: torch.Tensor, ranges: torch.Tensor | None
           ) -> list[tuple[torch.Tensor, torch.Tensor, int]]:
    """Each view's clip positions, its triangles and the id of its first triangle."""
    if not isinstance(pos, torch.Tensor) or pos.shape[-1] != 4 or pos.ndim not in (2, 3):
        raise ValueError(f"pos: expected (B, V, 4) or (V, 4) clip-space positions, got "
                         f"{getattr(pos, 'shape', type(pos).__name__)}")
    n = pos.shape[-2]
    if tri.numel() and (tri.min() < 0 or tri.max() >= n):
        raise ValueError(f"tri: indices must lie in [0, {n}) (pos has {n} vertices)")
    if pos.ndim == 3:
        if ranges is not None:
            raise ValueError("ranges: only with (V, 4) positions (range mode)")
        return [(pos[b], tri, 0) for b in range(pos.shape[0])]
    if ranges is None:
        raise ValueError("pos: (V, 4) positions need `ranges` (range mode); give (B, V, 4) "
                         "for instanced mode")
    ranges = torch.as_tensor(ranges).to(torch.int64)
    if ranges.ndim != 2 or ranges.shape[1] != 2:
        raise ValueError(f"ranges: expected (B, 2) (first triangle, count), got "
                         f"{tuple(ranges.shape)}")
    out = []
    for first, count in ranges.tolist():
        if first < 0 or count < 0 or first + count > len(tri):
            raise ValueError(f"ranges: ({first}, {count}) lies outside the {len(tri)} "
                             "triangles")
        out.append((pos, tri[first:first + count], first))
    return out


def _barycentrics(clip: torch.Tensor, faces: torch.Tensor, ids: torch.Tensor,
                  height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(H, W, 3) (u, v, z/w) and (H, W, 4) their screen derivatives, at the pixel
    centres of the covered pixels (rows bottom-up), from the clip positions: the
    perspective-correct weights are 2D-homogeneous, b_i ~ r_i . (x, y, 1) with r_i the
    rows of adj([v0 v1 v2]) over (x, y, w)."""
    dtype = clip.dtype if clip.dtype.is_floating_point else torch.float32
    rast = torch.zeros((height, width, 3), dtype=dtype)
    db = torch.zeros((height, width, 4), dtype=dtype)
    covered = ids >= 0
    if not covered.any():
        return rast, db
    rows, cols = torch.nonzero(covered, as_tuple=True)
    corners = clip[faces[ids[rows, cols]]]                       # (N, 3, 4)
    v = corners[..., [0, 1, 3]]                                  # (x, y, w)
    r = torch.stack([torch.linalg.cross(v[:, 1], v[:, 2], dim=-1),
                     torch.linalg.cross(v[:, 2], v[:, 0], dim=-1),
                     torch.linalg.cross(v[:, 0], v[:, 1], dim=-1)], dim=1)  # (N, 3, 3)
    x = (cols.to(dtype) + 0.5) * (2.0 / width) - 1.0
    y = (rows.to(dtype) + 0.5) * (2.0 / height) - 1.0          # bottom-up rows: y up
    s = r[..., 0] * x[:, None] + r[..., 1] * y[:, None] + r[..., 2]   # (N, 3)
    total = s.sum(dim=1, keepdim=True)
    b = s / total
    point = (b[..., None] * corners).sum(dim=1)                 # the clip-space point
    zw = point[:, 2] / point[:, 3]
    # d b_i / d x = (r_ix - b_i sum_j r_jx) / S; per pixel: times 2 / W (2 / H for y)
    dbx = (r[..., 0] - b * r[..., 0].sum(dim=1, keepdim=True)) / total * (2.0 / width)
    dby = (r[..., 1] - b * r[..., 1].sum(dim=1, keepdim=True)) / total * (2.0 / height)
    rast = rast.index_put((rows, cols), torch.stack([b[:, 0], b[:, 1], zw], dim=1))
    db = db.index_put((rows, cols), torch.stack([dbx[:, 0], dby[:, 0], dbx[:, 1], dby[:, 1]],
                                                dim=1))
    return rast, db


def interpolate(attr: torch.Tensor, rast: torch.Tensor, tri: torch.Tensor,
                rast_db: torch.Tensor | None = None,
                diff_attrs: str | Sequence[int] | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """Vertex attributes (B, V, A) or (V, A) at every pixel of `rast`: (B, H, W, A), 0
    where empty; with `diff_attrs` ("all" or attribute indices) and `rast_db`, their
    screen derivatives (B, H, W, 2 len): d/dX then d/dY of each. Gradients flow to
    `attr`, `rast` and `rast_db`."""
    tri = _triangles(tri)
    if attr.ndim == 2:
        attr = attr[None].expand(rast.shape[0], -1, -1)
    if attr.ndim != 3 or attr.shape[0] != rast.shape[0]:
        raise ValueError(f"attr: expected (B, V, A) with B = {rast.shape[0]} or (V, A), "
                         f"got {tuple(attr.shape)}")
    ids = rast[..., 3].round().to(torch.int64) - 1               # (B, H, W)
    covered = ids >= 0
    safe = torch.where(covered, ids, 0)
    corner = tri[safe]                                           # (B, H, W, 3)
    batch = torch.arange(rast.shape[0])[:, None, None, None]
    a = attr[batch, corner]                                      # (B, H, W, 3, A)
    u, v = rast[..., 0:1], rast[..., 1:2]
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    mask = covered[..., None].to(attr.dtype)
    out = (u * a0 + v * a1 + (1 - u - v) * a2) * mask
    if diff_attrs is None:
        return out, torch.zeros((*out.shape[:3], 0), dtype=out.dtype)
    if rast_db is None:
        raise ValueError("diff_attrs: the derivatives need rast_db")
    chosen = list(range(attr.shape[-1])) if diff_attrs == "all" else list(diff_attrs)
    d0, d1 = a0[..., chosen] - a2[..., chosen], a1[..., chosen] - a2[..., chosen]
    ddx = d0 * rast_db[..., 0:1] + d1 * rast_db[..., 2:3]
    ddy = d0 * rast_db[..., 1:2] + d1 * rast_db[..., 3:4]
    out_da = torch.stack([ddx, ddy], dim=-1).flatten(-2) * mask
    return out, out_da


def texture(tex: torch.Tensor, uv: torch.Tensor, uv_da: torch.Tensor | None = None,
            mip: Sequence[torch.Tensor] | None = None, filter_mode: str = "auto",
            boundary_mode: str = "wrap", max_mip_level: int | None = None) -> torch.Tensor:
    """Texture lookups: `tex` (B or 1, H, W, C) at `uv` (B, h, w, 2), filtered by
    `filter_mode` ("auto": linear-mipmap-linear with `uv_da`, else linear); the level of
    detail from `uv_da` (B, h, w, 4) = (du/dX, du/dY, dv/dX, dv/dY), as the larger
    footprint axis in texels. `mip`: the levels below level 0, or None (built by 2x2
    means, differentiable: gradients reach `tex` through them). Returns (B, h, w, C)."""
    if filter_mode not in FILTER_MODES:
        raise ValueError(f"filter_mode: {filter_mode!r} is not one of {FILTER_MODES}")
    if boundary_mode not in BOUNDARY_MODES:
        raise ValueError(f"boundary_mode: {boundary_mode!r} is not one of {BOUNDARY_MODES} "
                         "(cube maps are not supported)")
    if tex.ndim != 4 or uv.ndim != 4 or uv.shape[-1] != 2:
        raise ValueError(f"tex (B, H, W, C) and uv (B, h, w, 2) expected, got "
                         f"{tuple(tex.shape)} and {tuple(uv.shape)}")
    if filter_mode == "auto":
        filter_mode = "linear-mipmap-linear" if uv_da is not None else "linear"
    if tex.shape[0] == 1 and uv.shape[0] > 1:
        tex = tex.expand(uv.shape[0], -1, -1, -1)
    if filter_mode in ("nearest", "linear"):
        return _sample(tex, uv, boundary_mode, nearest=filter_mode == "nearest")
    if uv_da is None:
        raise ValueError(f"filter_mode: {filter_mode!r} needs uv_da")
    levels = [tex, *(mip if mip is not None else _pyramid(tex))]
    if max_mip_level is not None:
        levels = levels[:max(0, int(max_mip_level)) + 1]
    h, w = tex.shape[1:3]
    fx = torch.sqrt((uv_da[..., 0] * w) ** 2 + (uv_da[..., 2] * h) ** 2)
    fy = torch.sqrt((uv_da[..., 1] * w) ** 2 + (uv_da[..., 3] * h) ** 2)
    rho = torch.clamp(torch.maximum(fx, fy), min=1e-30)
    level = torch.clamp(torch.log2(rho), 0.0, float(len(levels) - 1))
    if filter_mode == "linear-mipmap-nearest":
        pick = torch.round(level).to(torch.int64)
        out = torch.zeros((*uv.shape[:3], tex.shape[-1]), dtype=tex.dtype)
        for k, lv in enumerate(levels):
            here = (pick == k)[..., None].to(tex.dtype)
            out = out + here * _sample(lv, uv, boundary_mode)
        return out
    low = torch.floor(level).detach()
    frac = level - low
    out = torch.zeros((*uv.shape[:3], tex.shape[-1]), dtype=tex.dtype)
    for k, lv in enumerate(levels):
        weight = torch.where(low == k, 1 - frac, torch.where(low == k - 1, frac, 0.0))
        if bool((weight != 0).any()):
            out = out + weight[..., None] * _sample(lv, uv, boundary_mode)
    return out


class Topology:
    """The edge adjacency `antialias` needs (nvdiffrast's topology hash): for each
    triangle's edge k (the one opposite its vertex k), the vertex across it in the one
    other triangle sharing it, or -1 (a boundary, or an edge of more than two
    triangles: always a silhouette candidate). Made once per `tri` and reusable."""

    def __init__(self, tri: torch.Tensor) -> None:
        faces = _triangles(tri).numpy()
        # edge k of a face joins its vertices k+1 and k+2; the face's vertex k faces it
        a = faces[:, [1, 2, 0]].reshape(-1)
        b = faces[:, [2, 0, 1]].reshape(-1)
        across = faces.reshape(-1)
        key = np.minimum(a, b).astype(np.int64) * (faces.max(initial=0) + 1) + np.maximum(a, b)
        order = np.argsort(key, kind="stable")
        sorted_key = key[order]
        first = np.searchsorted(sorted_key, sorted_key, "left")
        count = np.searchsorted(sorted_key, sorted_key, "right") - first
        opposite = np.full(len(key), -1, np.int64)
        pair = count == 2
        mate = np.where(order[first] == order, order[np.minimum(first + 1, len(order) - 1)],
                        order[first])
        opposite[order[pair]] = across[mate[pair]]
        self.opposite = torch.from_numpy(opposite.reshape(-1, 3))


def antialias(color: torch.Tensor, rast: torch.Tensor, pos: torch.Tensor,
              tri: torch.Tensor, topology_hash: Topology | None = None,
              pos_gradient_boost: float = 1.0) -> torch.Tensor:
    """Analytic antialiasing of silhouette edges (Laine et al. 2020, section 4, as
    nvdiffrast's antialias): wherever two neighbouring pixels (right, and the next row)
    see different triangles, the front one's silhouette edge that crosses the segment
    between their centres blends the two colours by how far from the midpoint it
    crosses. The crossing depends on the vertex positions, so gradients reach `pos` (the
    visibility gradients that let silhouettes move; times `pos_gradient_boost`) as well
    as `color`. `topology_hash`: a Topology of `tri`, made here when None."""
    if color.ndim != 4 or rast.shape[:3] != color.shape[:3]:
        raise ValueError(f"color: expected (B, H, W, C) matching rast {tuple(rast.shape)}, "
                         f"got {tuple(color.shape)}")
    tri = _triangles(tri)
    topology = topology_hash if topology_hash is not None else Topology(tri)
    b_count, height, width, _ = color.shape
    ids = rast[..., 3].detach().round().to(torch.int64) - 1
    depth = rast[..., 2].detach()
    out = color.clone()
    for down in (0, 1):
        a_ids = ids[:, :-1, :] if down else ids[:, :, :-1]
        b_ids = ids[:, 1:, :] if down else ids[:, :, 1:]
        bb, yy, xx = torch.nonzero(a_ids != b_ids, as_tuple=True)
        if not bb.numel():
            continue
        y1, x1 = yy + down, xx + 1 - down
        t0, t1 = ids[bb, yy, xx], ids[bb, y1, x1]
        front = torch.where((t1 < 0) | ((t0 >= 0) & (depth[bb, yy, xx] < depth[bb, y1, x1])),
                            t0, t1)
        ds = torch.where(front == t0, 1.0, -1.0).to(color.dtype)
        ox = torch.where(front == t0, xx, x1)  # the pixel the front triangle covers
        oy = torch.where(front == t0, yy, y1)
        clip = pos[bb] if pos.ndim == 3 else pos[None].expand(b_count, -1, -1)[bb]
        corner = tri[front]                                      # (N, 3)
        opposite = topology.opposite[front]
        opposite = torch.where(opposite >= 0, opposite, corner)  # none: always a silhouette
        rows = torch.arange(len(bb))[:, None]
        v, o = clip[rows, corner], clip[rows, opposite]          # (N, 3, 4)
        fx = (ox.to(color.dtype) + 0.5 - width / 2)[:, None]
        fy = (oy.to(color.dtype) + 0.5 - height / 2)[:, None]
        px, py = v[..., 0] / v[..., 3] * (width / 2) - fx, v[..., 1] / v[..., 3] * (height / 2) - fy
        qx, qy = o[..., 0] / o[..., 3] * (width / 2) - fx, o[..., 1] / o[..., 3] * (height / 2) - fy
        k1, k2 = [1, 2, 0], [2, 0, 1]
        area = (px[:, 1] - px[:, 0]) * (py[:, 2] - py[:, 0]) - \
            (px[:, 2] - px[:, 0]) * (py[:, 1] - py[:, 0])
        # the wing of edge k: the triangle with its own vertex k swapped for the one
        # across; the same winding as the triangle: the neighbour folds away, a silhouette
        wing = (px[:, k1] - qx) * (py[:, k2] - qy) - (px[:, k2] - qx) * (py[:, k1] - qy)
        silhouette = (wing > 0) == (area[:, None] > 0)
        if down:  # the segment runs along y: swap the axes
            px, py = py, px
        ex, ey = px[:, k2] - px[:, k1], py[:, k2] - py[:, k1]
        crosses = (py[:, k1] > 0) != (py[:, k2] > 0)
        # where edge k meets the segment's line, along it (from the front pixel)
        at = ds[:, None] * (px[:, k1] * ey - py[:, k1] * ex) / torch.where(crosses, ey, 1.0)
        at = torch.where(crosses, at, torch.full_like(at, -math.inf))
        k = torch.argmax(at.detach(), dim=1)
        chosen = at[rows[:, 0], k]
        steep = ey.abs()[rows[:, 0], k] >= ex.abs()[rows[:, 0], k]
        eps = 1.0 / 16  # no more than 1/16 pixel of error expected
        valid = silhouette[rows[:, 0], k] & steep & (chosen > -eps) & (chosen < 1 + eps)
        if not valid.any():
            continue
        crossing = chosen[valid].clamp(0.0, 1.0)
        if pos_gradient_boost != 1.0:  # the same value, its gradient scaled
            crossing = crossing.detach() + (crossing - crossing.detach()) * pos_gradient_boost
        alpha = ds[valid] * (0.5 - crossing)
        b, ya, xa, yb, xb = bb[valid], yy[valid], xx[valid], y1[valid], x1[valid]
        change = alpha[:, None] * (color[b, yb, xb] - color[b, ya, xa])
        to_first = alpha > 0  # the pixel the edge leaves less of its own surface
        out = out.index_put((b[to_first], ya[to_first], xa[to_first]), change[to_first],
                            accumulate=True)
        out = out.index_put((b[~to_first], yb[~to_first], xb[~to_first]), change[~to_first],
                            accumulate=True)
    return out


def _pyramid(tex: torch.Tensor) -> list[torch.Tensor]:
    """Levels 1.. of `tex` (B, H, W, C), each the 2x2 mean of the one above."""
    h, w = tex.shape[1:3]
    if (h & (h - 1)) or (w & (w - 1)):
        raise ValueError(f"tex: mip-mapped filters need sides that are powers of two, "
                         f"got {h}x{w} (or pass `mip`)")
    levels, level = [], tex.permute(0, 3, 1, 2)
    while level.shape[2] > 1 or level.shape[3] > 1:
        level = F.avg_pool2d(level, kernel_size=(min(2, level.shape[2]),
                                                 min(2, level.shape[3])))
        levels.append(level.permute(0, 2, 3, 1))
    return levels


def _sample(tex: torch.Tensor, uv: torch.Tensor, boundary_mode: str,
            nearest: bool = False) -> torch.Tensor:
    """Bilinear (or nearest) lookups of one level at uv, with the boundary mode."""
    b, h, w, _ = tex.shape
    x = uv[..., 0] * w - 0.5
    y = uv[..., 1] * h - 0.5
    batch = torch.arange(uv.shape[0])[:, None, None]

    def texel(ix: torch.Tensor, iy: torch.Tensor) -> torch.Tensor:
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        if boundary_mode == "wrap":
            ix, iy = ix % w, iy % h
        else:
            ix, iy = ix.clamp(0, w - 1), iy.clamp(0, h - 1)
        value = tex[batch.expand_as(ix) % b, iy, ix]
        return value * inside[..., None].to(tex.dtype) if boundary_mode == "zero" else value

    if nearest:
        return texel(torch.floor(x + 0.5).to(torch.int64), torch.floor(y + 0.5).to(torch.int64))
    x0, y0 = torch.floor(x).detach(), torch.floor(y).detach()
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    ix, iy = x0.to(torch.int64), y0.to(torch.int64)
    top = (1 - fx) * texel(ix, iy) + fx * texel(ix + 1, iy)
    bottom = (1 - fx) * texel(ix, iy + 1) + fx * texel(ix + 1, iy + 1)
    return (1 - fy) * top + fy * bottom
