"""The per-pixel passes of clraster.torch's differentiable operations on the OpenCL
device (kernels/diff.cl), numpy arrays in and out: the barycentrics of rasterize,
interpolate and antialias, forward and backward. clraster.torch wraps them in autograd
functions.

The barycentrics and interpolate take the covered pixels only: `covered` (N,) flat
indices b H W + y W + x (rows bottom-up, nvdiffrast's) and `ids` (N,) the triangle at
each; antialias takes every pixel. Arrays are float32, or float64 where the device has
cl_khr_fp64 (gradient checks). Gradients that many pixels add into one vertex come
back per pixel, for the caller to sum (np.bincount): no kernel needs floating-point
atomics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from .context import Context, KernelArgs, kernel_args

# Covered pixels per work-group.
GROUP = 256


@dataclass(kw_only=True)
class _BaryArgs(KernelArgs):
    """What both barycentric passes take first."""

    clip: cl.Buffer           # (V, 4) the view's clip-space corners
    faces: cl.Buffer          # (T, 3) int32
    covered: cl.Buffer        # (N,) int32 flat pixel indices
    ids: cl.Buffer            # (N,) int32 triangle at each
    count: np.int32
    width: np.int32
    height: np.int32


@kernel_args("diff.cl", "bary_forward")
class BaryForwardArgs(_BaryArgs):
    id_offset: np.int32       # added to the ids written into rast
    rast: cl.Buffer           # (H W, 4) out: (u, v, z/w, id + 1), zeroed
    db: cl.Buffer             # (H W, 4) out: du/dX, du/dY, dv/dX, dv/dY, zeroed


@kernel_args("diff.cl", "bary_backward")
class BaryBackwardArgs(_BaryArgs):
    g_rast: cl.Buffer         # (H W, 4) the loss's gradient of rast (its 4th ignored)
    g_db: cl.Buffer           # (H W, 4) ... of db
    grad: cl.Buffer           # (N, 3, 4) out: per pixel, its corners' clip gradients


@dataclass(kw_only=True)
class _InterpolateArgs(KernelArgs):
    """What both interpolate passes take first."""

    attr: cl.Buffer           # (B V, A) every view's vertex attributes
    faces: cl.Buffer
    covered: cl.Buffer
    ids: cl.Buffer
    count: np.int32
    pixels_per_view: np.int32
    n_vertices: np.int32
    n_attr: np.int32
    rast: cl.Buffer           # (B H W, 4)
    db: cl.Buffer             # (B H W, 4), or the placeholder without derivatives
    diff: cl.Buffer           # (D,) int32 channels whose derivatives are made
    n_diff: np.int32


@kernel_args("diff.cl", "interpolate_forward")
class InterpolateForwardArgs(_InterpolateArgs):
    out: cl.Buffer            # (B H W, A) out, zeroed
    out_da: cl.Buffer         # (B H W, D, 2) out, zeroed


@kernel_args("diff.cl", "interpolate_backward")
class InterpolateBackwardArgs(_InterpolateArgs):
    g_out: cl.Buffer          # (B H W, A)
    g_da: cl.Buffer           # (B H W, D, 2)
    g_rast: cl.Buffer         # (B H W, 4) out, zeroed
    g_db: cl.Buffer           # (B H W, 4) out, zeroed
    g_attr: cl.Buffer         # (N, 3, A) out: per pixel, its corners' attribute gradients


def _options(ctx: Context, dtype: np.dtype) -> tuple[str, ...]:
    if dtype == np.float64:
        if "cl_khr_fp64" not in ctx.device.extensions:
            raise TypeError(f"float64 tensors: the OpenCL device {ctx.name} has no float64 "
                            "(cl_khr_fp64); use float32")
        return ("-DREAL_IS_DOUBLE",)
    if dtype != np.float32:
        raise TypeError(f"expected float32 or float64 tensors, got {dtype}")
    return ()


def _home(ctx: Context, outputs: list[tuple[cl.Buffer, np.ndarray]]) -> None:
    """The lent output arrays made current, once the kernels writing them are done."""
    ctx.sync_lent([(buffer, array) for buffer, array in outputs if array.size])


def _run(ctx: Context, args: KernelArgs, dtype: np.dtype, count: int,
         outputs: list[tuple[cl.Buffer, np.ndarray]]) -> None:
    """Launch over `count` covered pixels and bring `outputs` (lent buffers) home."""
    if count:
        # fixed work-groups (Context.work_range): a fitting step had taken 0.4 s
        # compiling the kernel again for each new count
        ctx.launch(args, _options(ctx, dtype), *ctx.work_range((count,), (GROUP,)))
    _home(ctx, outputs)


def pixel_range(ctx: Context, width: int, height: int, views: int = 1
                ) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """The antialias kernels' range, a work-item a pixel: (W, H, B), W rounded up to
    whole work-groups of a row (fixed, as GROUP is), and the work-group."""
    return ctx.work_range((width, height, views), (GROUP, 1, 1))


def _run_pixels(ctx: Context, args: KernelArgs, dtype: np.dtype, shape: tuple[int, ...],
                outputs: list[tuple[cl.Buffer, np.ndarray]]) -> None:
    """Launch over every pixel of views (B, H, W, ...) and bring `outputs` home."""
    ctx.launch(args, _options(ctx, dtype), *pixel_range(ctx, shape[2], shape[1], shape[0]))
    _home(ctx, outputs)


def _written(ctx: Context, array: np.ndarray) -> tuple[cl.Buffer, np.ndarray]:
    return ctx.lend_writable(array), array


def barycentrics(ctx: Context, clip: np.ndarray, faces: np.ndarray, covered: np.ndarray,
                 ids: np.ndarray, height: int, width: int, id_offset: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """rast (H W, 4) = (u, v, z/w, id + 1 + id_offset) and db (H W, 4) at the covered
    pixels of one view, 0 elsewhere."""
    rast, db = (np.zeros((height * width, 4), clip.dtype) for _ in range(2))
    outputs = [_written(ctx, rast), _written(ctx, db)]
    _run(ctx, BaryForwardArgs(
        clip=ctx.lend(clip), faces=ctx.lend(faces), covered=ctx.lend(covered),
        ids=ctx.lend(ids), count=np.int32(len(covered)), width=np.int32(width),
        height=np.int32(height), id_offset=np.int32(id_offset), rast=outputs[0][0],
        db=outputs[1][0]), clip.dtype, len(covered), outputs)
    return rast, db


def barycentrics_backward(ctx: Context, clip: np.ndarray, faces: np.ndarray,
                          covered: np.ndarray, ids: np.ndarray, height: int, width: int,
                          g_rast: np.ndarray, g_db: np.ndarray) -> np.ndarray:
    """(N, 3, 4) each covered pixel's gradient to its triangle's clip-space corners."""
    grad = np.zeros((len(covered), 3, 4), clip.dtype)
    outputs = [_written(ctx, grad)]
    _run(ctx, BaryBackwardArgs(
        clip=ctx.lend(clip), faces=ctx.lend(faces), covered=ctx.lend(covered),
        ids=ctx.lend(ids), count=np.int32(len(covered)), width=np.int32(width),
        height=np.int32(height), g_rast=ctx.lend(g_rast), g_db=ctx.lend(g_db),
        grad=outputs[0][0]), clip.dtype, len(covered), outputs)
    return grad


def _interpolate_args(ctx: Context, attr: np.ndarray, faces: np.ndarray, covered: np.ndarray,
                      ids: np.ndarray, pixels_per_view: int, rast: np.ndarray,
                      db: np.ndarray | None, diff: np.ndarray) -> dict:
    return {"attr": ctx.lend(attr), "faces": ctx.lend(faces), "covered": ctx.lend(covered),
            "ids": ctx.lend(ids), "count": np.int32(len(covered)),
            "pixels_per_view": np.int32(pixels_per_view),
            "n_vertices": np.int32(attr.shape[1]), "n_attr": np.int32(attr.shape[2]),
            "rast": ctx.lend(rast), "db": ctx.placeholder if db is None else ctx.lend(db),
            "diff": ctx.lend(diff), "n_diff": np.int32(len(diff))}


def interpolate(ctx: Context, attr: np.ndarray, faces: np.ndarray, covered: np.ndarray,
                ids: np.ndarray, rast: np.ndarray, db: np.ndarray | None, diff: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """attr (B, V, A) at the covered pixels of rast (B, H, W, 4): (B H W, A), and the
    screen derivatives of the channels `diff` (B H W, D, 2) (db (B, H, W, 4) needed
    where D > 0)."""
    pixels = rast.shape[0] * rast.shape[1] * rast.shape[2]
    out = np.zeros((pixels, attr.shape[2]), attr.dtype)
    out_da = np.zeros((pixels, len(diff), 2), attr.dtype)
    outputs = [_written(ctx, out), _written(ctx, out_da)]
    _run(ctx, InterpolateForwardArgs(
        **_interpolate_args(ctx, attr, faces, covered, ids, rast.shape[1] * rast.shape[2],
                            rast, db, diff),
        out=outputs[0][0], out_da=outputs[1][0]), attr.dtype, len(covered), outputs)
    return out, out_da


def interpolate_backward(ctx: Context, attr: np.ndarray, faces: np.ndarray,
                         covered: np.ndarray, ids: np.ndarray, rast: np.ndarray,
                         db: np.ndarray | None, diff: np.ndarray, g_out: np.ndarray,
                         g_da: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gradients to rast and db (B H W, 4 each) and, per covered pixel, to its
    triangle's corners' attributes (N, 3, A)."""
    pixels = rast.shape[0] * rast.shape[1] * rast.shape[2]
    g_rast, g_db = (np.zeros((pixels, 4), attr.dtype) for _ in range(2))
    g_attr = np.zeros((len(covered), 3, attr.shape[2]), attr.dtype)
    outputs = [_written(ctx, g_rast), _written(ctx, g_db), _written(ctx, g_attr)]
    _run(ctx, InterpolateBackwardArgs(
        **_interpolate_args(ctx, attr, faces, covered, ids, rast.shape[1] * rast.shape[2],
                            rast, db, diff),
        g_out=ctx.lend(g_out), g_da=ctx.lend(g_da), g_rast=outputs[0][0],
        g_db=outputs[1][0], g_attr=outputs[2][0]), attr.dtype, len(covered), outputs)
    return g_rast, g_db, g_attr


@kernel_args("diff.cl", "silhouette_edges")
class SilhouetteArgs(KernelArgs):
    pos: cl.Buffer            # (B V, 4) or (V, 4) clip-space positions
    vertices_per_view: np.int32  # V, or 0 where every view shares pos
    faces: cl.Buffer          # (T, 3) int32
    opposite: cl.Buffer       # (T, 3) int32 the vertex across each edge, -1 none
    n_faces: np.int32
    silhouettes: cl.Buffer    # (B, T) uint8 out: bit k, edge k is a silhouette


def silhouette_range(ctx: Context, n_faces: int, views: int = 1
                     ) -> tuple[tuple[int, int], tuple[int, int]]:
    """silhouette_edges' range, a work-item a (face, view), and its work-group."""
    return ctx.work_range((n_faces, views), (GROUP, 1))


@dataclass(kw_only=True)
class _AntialiasArgs(KernelArgs):
    """What both antialias passes take first."""

    color: cl.Buffer          # (B H W, C)
    channels: np.int32
    ids: cl.Buffer            # (B H W,) int32 triangle at each pixel, -1 empty
    depth: cl.Buffer          # (B H W,) z/w
    pos: cl.Buffer            # (B V, 4) or (V, 4) clip-space positions
    vertices_per_view: np.int32  # V, or 0 where every view shares pos (range mode)
    faces: cl.Buffer          # (T, 3) int32
    silhouettes: cl.Buffer    # (B, T) uint8 from SilhouetteArgs' kernel
    n_faces: np.int32
    width: np.int32
    height: np.int32
    y_sign: np.generic        # 1: rows run up (nvdiffrast's), -1: down (clraster's frames)


@kernel_args("diff.cl", "antialias_forward")
class AntialiasForwardArgs(_AntialiasArgs):
    out: cl.Buffer            # (B H W, C) out


@kernel_args("diff.cl", "antialias_changes")
class AntialiasChangesArgs(_AntialiasArgs):
    count: cl.Buffer          # int32, zeroed: how many pixels change
    changed: cl.Buffer        # (B H W,) int32 out: those pixels, the first `count`
    new_values: cl.Buffer     # (B H W, C) out: their antialiased values (C <= 4)


@kernel_args("diff.cl", "antialias_write")
class AntialiasWriteArgs(KernelArgs):
    count: cl.Buffer          # antialias_changes'
    changed: cl.Buffer
    new_values: cl.Buffer
    channels: np.int32
    color: cl.Buffer          # (B H W, C) the values written over it


@kernel_args("diff.cl", "antialias_backward")
class AntialiasBackwardArgs(_AntialiasArgs):
    g_out: cl.Buffer          # (B H W, C)
    boost: np.generic         # pos_gradient_boost, in REAL
    g_color: cl.Buffer        # (B H W, C) out
    rows: cl.Buffer           # (B H W, 2, 2) int32 out: the rows of pos ...
    grad: cl.Buffer           # (B H W, 2, 2, 4) out: ... and their gradients


def _check_indices(name: str, indices: np.ndarray, count: int, shape: tuple[int, ...] | None = None,
                  least: int = 0) -> None:
    """`indices` (of the given shape, if any) each from `least` to count - 1: a clear
    error before a kernel would read past the arrays they index."""
    if shape is not None and indices.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {indices.shape}")
    if indices.size and (int(indices.min()) < least or int(indices.max()) >= count):
        raise ValueError(f"{name}: indices from {int(indices.min())} to {int(indices.max())}"
                         f", outside {least} to {count - 1}")


def _vertices_a_view(pos: np.ndarray, vertices_per_view: int) -> int:
    return vertices_per_view or len(pos)


def silhouettes(ctx: Context, pos: np.ndarray, vertices_per_view: int, views: int,
                faces: np.ndarray, opposite: np.ndarray) -> np.ndarray:
    """(views, T) uint8: bit k where edge k of a face is a silhouette in that view. pos
    the clip-space positions, (B V, 4) rows (vertices_per_view V) or (V, 4) shared by
    every view (0); opposite scene.meshes.edge_opposites of the faces."""
    n = _vertices_a_view(pos, vertices_per_view)
    _check_indices("faces", faces, n)
    _check_indices("opposite (the topology)", opposite, n, faces.shape, least=-1)
    edges = np.zeros((views, len(faces)), np.uint8)
    outputs = [_written(ctx, edges)]
    if faces.size:
        ctx.launch(SilhouetteArgs(pos=ctx.lend(pos),
                                  vertices_per_view=np.int32(vertices_per_view),
                                  faces=ctx.lend(faces), opposite=ctx.lend(opposite),
                                  n_faces=np.int32(len(faces)), silhouettes=outputs[0][0]),
                   _options(ctx, pos.dtype), *silhouette_range(ctx, len(faces), views))
    _home(ctx, outputs)
    return edges


def _antialias_args(ctx: Context, color: np.ndarray, ids: np.ndarray, depth: np.ndarray,
                    pos: np.ndarray, vertices_per_view: int, faces: np.ndarray,
                    edges: np.ndarray) -> dict:
    """The arguments both passes share."""
    _check_indices("faces", faces, _vertices_a_view(pos, vertices_per_view))
    _check_indices("ids (the triangle at each pixel)", ids, len(faces), least=-1)
    h, w, c = color.shape[1:]
    return {"color": ctx.lend(color), "channels": np.int32(c), "ids": ctx.lend(ids),
            "depth": ctx.lend(depth), "pos": ctx.lend(pos),
            "vertices_per_view": np.int32(vertices_per_view), "faces": ctx.lend(faces),
            "silhouettes": ctx.lend(edges), "n_faces": np.int32(len(faces)),
            "width": np.int32(w), "height": np.int32(h), "y_sign": color.dtype.type(1)}


def antialias(ctx: Context, color: np.ndarray, ids: np.ndarray, depth: np.ndarray,
              pos: np.ndarray, vertices_per_view: int, faces: np.ndarray,
              edges: np.ndarray) -> np.ndarray:
    """color (B, H, W, C) with its silhouette edges blended: (B H W, C). ids and depth
    (B H W,) from rast; pos as silhouettes() takes it, edges what it gave."""
    out = np.empty((ids.size, color.shape[-1]), color.dtype)
    outputs = [_written(ctx, out)]
    _run_pixels(ctx, AntialiasForwardArgs(
        **_antialias_args(ctx, color, ids, depth, pos, vertices_per_view, faces, edges),
        out=outputs[0][0]), color.dtype, color.shape, outputs)
    return out


def antialias_backward(ctx: Context, color: np.ndarray, ids: np.ndarray, depth: np.ndarray,
                       pos: np.ndarray, vertices_per_view: int, faces: np.ndarray,
                       edges: np.ndarray, g_out: np.ndarray, boost: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gradient to the colours (B H W, C), and per pixel and pair (right, up) the rows
    of pos at the two ends of the edge it blends by (B H W, 2, 2) with their gradients
    (B H W, 2, 2, 4); rows -1 (and the gradients undefined) where it blends nothing."""
    g_color = np.empty((ids.size, color.shape[-1]), color.dtype)
    rows = np.empty((ids.size, 2, 2), np.int32)
    grad = np.empty((ids.size, 2, 2, 4), color.dtype)
    outputs = [_written(ctx, g_color), _written(ctx, rows), _written(ctx, grad)]
    _run_pixels(ctx, AntialiasBackwardArgs(
        **_antialias_args(ctx, color, ids, depth, pos, vertices_per_view, faces, edges),
        g_out=ctx.lend(g_out), boost=color.dtype.type(boost), g_color=outputs[0][0],
        rows=outputs[1][0], grad=outputs[2][0]), color.dtype, color.shape, outputs)
    return g_color, rows, grad
