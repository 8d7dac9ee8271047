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
the vertex positions continuously is then evaluated from `pos` by kernels of their own,
forward and backward (clraster.diff, autograd functions here), so gradients flow from
the barycentrics, depth and their screen derivatives to `pos`, from interpolated
attributes to `attr` and `rast`, and from the antialiased colours to `color` and `pos`.
Texture lookups are PyTorch operations, with gradients to `tex` (every mip level,
through the pyramid), `uv` and `uv_da`. interpolate and antialias take no context (as
nvdiffrast's): they run on the device of the most recently made RasterizeCLContext.

Conventions are nvdiffrast's: clip-space `pos` (B, V, 4) (instanced mode) or (V, 4) with
`ranges` (B, 2) of (first triangle, count) (range mode); `rast` (B, H, W, 4) =
(u, v, z/w, triangle_id + 1), 0 where empty, with u, v the weights of the triangle's
vertices 0 and 1 (vertex 2's is 1 - u - v); image rows bottom-up (OpenGL's y up: row 0
is NDC y = -1); `rast_db` (B, H, W, 4) = (du/dX, du/dY, dv/dX, dv/dY) per pixel;
texture coordinates with (0, 0) at the first texel's corner. Where this differs from
nvdiffrast: mip-mapped filters need texture sides that halve down to 1 (powers of
two); boundary_mode "cube" is not supported; `topology_hash` is a `Topology` (made by
`Topology(tri)`, not `antialias_construct_topology_hash`); tensors live on the CPU and
travel to the OpenCL device for each operation (none on a CPU device, which reads them
in place); float64 tensors need a device with cl_khr_fp64.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F

from . import diff as cl_diff
from .context import Context
from .frame.raster import rasterize_ids
from .scene.meshes import edge_opposites

FILTER_MODES = ("auto", "nearest", "linear", "linear-mipmap-nearest", "linear-mipmap-linear")
BOUNDARY_MODES = ("wrap", "clamp", "zero")


class RasterizeCLContext:
    """nvdiffrast's RasterizeGLContext / RasterizeCudaContext: here an OpenCL device
    (`device`: an index, a name substring or None for CLRASTER_DEVICE / the first)."""

    def __init__(self, device: str | int | None = None) -> None:
        global _device_context
        self.cl = _device_context = Context(device)


# The device of interpolate and antialias, which take no context (as nvdiffrast's): the
# most recently made RasterizeCLContext's, else the default device's.
_device_context: Context | None = None


def _device() -> Context:
    global _device_context
    if _device_context is None:
        _device_context = Context()
    return _device_context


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
        if clip.dtype not in (torch.float32, torch.float64):
            clip = clip.to(torch.float32)
        visible = rasterize_ids(ctx.cl, clip.detach().to(torch.float32).numpy(),
                                faces.numpy(), (height, width))
        ids = np.ascontiguousarray(visible[::-1]).reshape(-1)          # rows bottom-up
        covered = np.flatnonzero(ids >= 0).astype(np.int32)
        rast, db = _Barycentrics.apply(clip, faces.to(torch.int32).contiguous().numpy(),
                                       covered, ids[covered], height, width, first, ctx.cl)
        rasts.append(rast)
        dbs.append(db)
    rast, db = torch.stack(rasts), torch.stack(dbs)
    return rast, db if grad_db else torch.zeros_like(db)


def _sum_to_rows(keys: np.ndarray, values: np.ndarray, corner_rows: np.ndarray,
                 n_rows: int) -> np.ndarray:
    """(n_rows, K): each pixel's values (N, 3, K) for its triangle's three corners summed
    into the corners' rows; keys (N,) the pixels' triangles, corner_rows (M, 3) the
    rows of each key's corners. Summed per key first, then per row, one column at a
    time: bincounts over N and 3 M values, where one over an index of N 3 K took most
    of a backward pass."""
    n_keys, k_count = len(corner_rows), values.shape[2]
    per_key = np.empty((n_keys, 3, k_count))
    for k in range(3):
        for c in range(k_count):
            per_key[:, k, c] = np.bincount(keys, weights=values[:, k, c], minlength=n_keys)
    rows = corner_rows.reshape(-1)
    per_key = per_key.reshape(-1, k_count)
    return np.stack([np.bincount(rows, weights=per_key[:, c], minlength=n_rows)
                     for c in range(k_count)], axis=1)


def _rast_ids(rast: torch.Tensor, tri: torch.Tensor) -> np.ndarray:
    """(B H W,) int32 the triangle at each pixel of `rast`, -1 where empty; an error
    where an id lies beyond `tri` (a rast of other triangles)."""
    ids = _numpy(rast[..., 3]).round().astype(np.int32).reshape(-1) - 1
    if ids.max(initial=-1) >= len(tri):
        raise ValueError(f"rast: triangle ids up to {ids.max() + 1} for the {len(tri)} "
                         "triangles of tri")
    return ids


def _numpy(t: torch.Tensor) -> np.ndarray:
    """A tensor's values as a contiguous numpy array (shared where it can be)."""
    return t.detach().contiguous().numpy()


class _Barycentrics(torch.autograd.Function):
    """rast (H, W, 4) and db (H, W, 4) of one view at its covered pixels, on the OpenCL
    device (clraster.diff); the gradient to the clip-space positions, summed from each
    pixel's to its corners. The perspective-correct weights are 2D-homogeneous,
    b_i ~ r_i . (x, y, 1) with r_i the rows of adj([v0 v1 v2]) over (x, y, w)."""

    @staticmethod
    def forward(fctx, clip, faces, covered, ids, height, width, id_offset, device):
        rast, db = cl_diff.barycentrics(device, _numpy(clip), faces, covered, ids, height,
                                        width, id_offset)
        fctx.save_for_backward(clip)
        fctx.pixels = (faces, covered, ids, height, width, device)
        return torch.from_numpy(rast).view(height, width, 4), \
            torch.from_numpy(db).view(height, width, 4)

    @staticmethod
    def backward(fctx, g_rast, g_db):
        (clip,) = fctx.saved_tensors
        faces, covered, ids, height, width, device = fctx.pixels
        grad = cl_diff.barycentrics_backward(device, _numpy(clip), faces, covered, ids, height,
                                             width, _numpy(g_rast), _numpy(g_db))
        g_clip = _sum_to_rows(ids, grad, faces, clip.shape[0])
        return (torch.from_numpy(g_clip).to(clip.dtype).view(clip.shape),
                None, None, None, None, None, None, None)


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
    if diff_attrs is not None and rast_db is None:
        raise ValueError("diff_attrs: the derivatives need rast_db")
    n_attr = attr.shape[-1]
    chosen = [] if diff_attrs is None else (
        list(range(n_attr)) if diff_attrs == "all" else [int(c) for c in diff_attrs])
    if any(not 0 <= c < n_attr for c in chosen):
        raise ValueError(f"diff_attrs: channels must lie in [0, {n_attr}), got {chosen}")
    ids = _rast_ids(rast, tri)
    covered = np.flatnonzero(ids >= 0).astype(np.int32)
    if attr.dtype != rast.dtype:
        attr = attr.to(rast.dtype)
    out, out_da = _Interpolate.apply(
        attr, rast, rast_db if chosen else None, tri.to(torch.int32).contiguous().numpy(),
        covered, ids[covered], np.array(chosen, np.int32), _device())
    return out, out_da


class _Interpolate(torch.autograd.Function):
    """interpolate on the OpenCL device (clraster.diff); the gradient to the attributes
    summed from each pixel's to its triangle's corners."""

    @staticmethod
    def forward(fctx, attr, rast, db, faces, covered, ids, diff, device):
        b, h, w = rast.shape[:3]
        out, out_da = cl_diff.interpolate(device, _numpy(attr), faces, covered, ids,
                                          _numpy(rast), None if db is None else _numpy(db),
                                          diff)
        fctx.save_for_backward(attr, rast, db)
        fctx.pixels = (faces, covered, ids, diff, device)
        return torch.from_numpy(out).view(b, h, w, -1), \
            torch.from_numpy(out_da).view(b, h, w, 2 * len(diff))

    @staticmethod
    def backward(fctx, g_out, g_da):
        attr, rast, db = fctx.saved_tensors
        faces, covered, ids, diff, device = fctx.pixels
        g_rast, g_db, g_attr = cl_diff.interpolate_backward(
            device, _numpy(attr), faces, covered, ids, _numpy(rast),
            None if db is None else _numpy(db), diff, _numpy(g_out), _numpy(g_da))
        n_views, n_vertices = attr.shape[:2]
        view = covered // (rast.shape[1] * rast.shape[2])
        corner_rows = (np.arange(n_views)[:, None, None] * n_vertices + faces).reshape(-1, 3)
        g_attr = _sum_to_rows(view * len(faces) + ids, g_attr, corner_rows, n_views * n_vertices)
        return (torch.from_numpy(g_attr).to(attr.dtype).view(attr.shape),
                torch.from_numpy(g_rast).view(rast.shape),
                None if db is None else torch.from_numpy(g_db).view(db.shape),
                None, None, None, None, None)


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
        self.opposite = torch.from_numpy(edge_opposites(_triangles(tri).numpy()))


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
    if pos.ndim == 3 and pos.shape[0] != color.shape[0]:
        raise ValueError(f"pos: {pos.shape[0]} views for the {color.shape[0]} of color")
    ids = _rast_ids(rast, tri)
    if pos.dtype != color.dtype:
        pos = pos.to(color.dtype)
    return _Antialias.apply(color, pos, ids, _numpy(rast[..., 2]).reshape(-1),
                            tri.to(torch.int32).contiguous().numpy(),
                            topology.opposite.to(torch.int32).contiguous().numpy(),
                            float(pos_gradient_boost), _device())


class _Antialias(torch.autograd.Function):
    """antialias on the OpenCL device (clraster.diff); each pixel gathers the blends of
    the four pairs it belongs to, and the pos gradient is summed from each pair's."""

    @staticmethod
    def forward(fctx, color, pos, ids, depth, faces, opposite, boost, device):
        per_view = pos.shape[1] if pos.ndim == 3 else 0
        rows = _numpy(pos).reshape(-1, 4)
        edges = cl_diff.silhouettes(device, rows, per_view, color.shape[0], faces, opposite)
        out = cl_diff.antialias(device, _numpy(color), ids, depth, rows, per_view, faces,
                                edges)
        fctx.save_for_backward(color, pos)
        fctx.pixels = (ids, depth, faces, edges, boost, device)
        return torch.from_numpy(out).view(color.shape)

    @staticmethod
    def backward(fctx, g_out):
        color, pos = fctx.saved_tensors
        ids, depth, faces, edges, boost, device = fctx.pixels
        per_view = pos.shape[1] if pos.ndim == 3 else 0
        g_color, rows, grad = cl_diff.antialias_backward(
            device, _numpy(color), ids, depth, _numpy(pos).reshape(-1, 4), per_view, faces,
            edges, _numpy(g_out), boost)
        blends = rows.reshape(-1) >= 0
        index = (rows.reshape(-1)[blends, None].astype(np.int64) * 4 + np.arange(4)).reshape(-1)
        g_pos = np.bincount(index, weights=grad.reshape(-1, 4)[blends].reshape(-1),
                            minlength=pos.numel())
        return (torch.from_numpy(g_color).view(color.shape),
                torch.from_numpy(g_pos).to(pos.dtype).view(pos.shape),
                None, None, None, None, None, None)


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
