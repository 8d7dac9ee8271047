"""The shade stage's texture sampler and per-pixel mapping, run on given points: the
kernels' own code (kernels/sample.cl), for tests and for users who shade in numpy."""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from .. import validate
from ..context import Context, KernelArgs, kernel_args
from ..modes import FILTERS
from ..scene.mapping import Mapping
from ..scene.textures import Texture
from .assemble import mapping_rows, pack


@kernel_args("sample.cl", "sample_points")
class SamplePointsArgs(KernelArgs):
    texels: cl.Buffer
    levels: cl.Buffer
    tex: np.ndarray            # the texture's int4 atlas row
    st: cl.Buffer
    dst_dx: cl.Buffer
    dst_dy: cl.Buffer
    count: np.int32
    max_aniso: np.float32
    lod_bias: np.float32
    out: cl.Buffer


@kernel_args("sample.cl", "map_points")
class MapPointsArgs(KernelArgs):
    mapping: cl.Buffer         # assemble.mapping_rows
    kind: np.ndarray           # int4 (surface, ray, 0, 0)
    p: cl.Buffer
    dp_dx: cl.Buffer
    dp_dy: cl.Buffer
    n: cl.Buffer
    dn_dx: cl.Buffer
    dn_dy: cl.Buffer
    count: np.int32
    st: cl.Buffer
    dst_dx: cl.Buffer
    dst_dy: cl.Buffer


def from_rgba(rgba: np.ndarray, channels: int) -> np.ndarray:
    """The inverse of textures.as_rgba: (K, 4) back to (K, channels)."""
    return rgba[:, {1: [0], 2: [0, 3], 3: [0, 1, 2], 4: [0, 1, 2, 3]}[channels]]


def sample(ctx: Context, texture: Texture, st: object, dst_dx: object, dst_dy: object, *,
           filter: str = "trilinear", max_aniso: float = 16, lod_bias: float = 0.0
           ) -> np.ndarray:
    """The kernels' own sampler at K points; returns (K, C) float32.

    st: (K, 2) texture coordinates; dst_dx, dst_dy: (K, 2) their derivatives per screen
    pixel along x and y (they set the level of detail; non-finite ones are allowed
    and give a defined, clamped level). filter: one of FILTERS; max_aniso: the most
    probes of "aniso", from 1 to 64; lod_bias: added to the level of detail.
    """
    if not isinstance(texture, Texture):
        raise TypeError(f"texture: expected a clraster.Texture, got {type(texture).__name__}")
    st = validate.float_array("st", st, (None, 2))
    k = st.shape[0]
    dst_dx = validate.float_array("dst_dx", dst_dx, (k, 2), finite=False)
    dst_dy = validate.float_array("dst_dy", dst_dy, (k, 2), finite=False)
    validate.choice("filter", filter, FILTERS)
    if isinstance(max_aniso, bool) or not isinstance(max_aniso, int | float) \
            or not 1 <= max_aniso <= 64:
        raise ValueError(f"max_aniso: {max_aniso!r} must be a number from 1 to 64")
    if isinstance(lod_bias, bool) or not isinstance(lod_bias, int | float) \
            or not np.isfinite(lod_bias):
        raise ValueError(f"lod_bias: {lod_bias!r} must be a finite number")
    if k == 0:
        return np.zeros((0, texture.channels), np.float32)
    atlas = pack([texture])
    args = SamplePointsArgs(
        texels=ctx.upload(atlas.texels), levels=ctx.upload(atlas.levels), tex=atlas.textures[0],
        st=ctx.upload(st), dst_dx=ctx.upload(dst_dx), dst_dy=ctx.upload(dst_dy),
        count=np.int32(k), max_aniso=np.float32(max_aniso), lod_bias=np.float32(lod_bias),
        out=ctx.buffer(16 * k))
    ctx.launch(args, (f"-DTEX_FILTER={FILTERS.index(filter)}",), *ctx.work_range((k,)))
    rgba = np.empty((k, 4), np.float32)
    cl.enqueue_copy(ctx.queue, rgba, args.out)
    return from_rgba(rgba, texture.channels)


def map_on_device(ctx: Context, mapping: Mapping, points: np.ndarray, normals: np.ndarray,
                  dp_dx: np.ndarray, dp_dy: np.ndarray, dn_dx: np.ndarray, dn_dy: np.ndarray,
                  *, eye: np.ndarray | None = None, centroid: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The per-pixel (kernel) mapping of K points: (s, t) and its derivatives along
    the two axes along which the points and normals move by dp_* and dn_*."""
    # keyed by the kernel's argument names, checked under the caller's
    arrays = {arg: validate.float_array(name, a, (None, 3)) for arg, name, a in (
        ("p", "points", points), ("dp_dx", "dp_dx", dp_dx), ("dp_dy", "dp_dy", dp_dy),
        ("n", "normals", normals), ("dn_dx", "dn_dx", dn_dx), ("dn_dy", "dn_dy", dn_dy))}
    k = arrays["p"].shape[0]
    if any(a.shape[0] != k for a in arrays.values()):
        raise ValueError("map_on_device: all arrays must have the same length")
    if mapping.ray == "reflected" and eye is None:
        raise ValueError("mapping: the reflected ray needs the eye position")
    if mapping.ray == "centroid" and mapping.centroid is None and centroid is None:
        raise ValueError("mapping: the centroid ray needs the object's centroid")
    rows, kind = mapping_rows(mapping, centroid=centroid, eye=eye)
    args = MapPointsArgs(mapping=ctx.upload(rows), kind=kind,
                         **{name: ctx.upload(a) for name, a in arrays.items()},
                         count=np.int32(k), st=ctx.buffer(8 * k), dst_dx=ctx.buffer(8 * k),
                         dst_dy=ctx.buffer(8 * k))
    if k:
        ctx.launch(args, ("-DTEX_FILTER=0",), *ctx.work_range((k,)))
    results = [np.empty((k, 2), np.float32) for _ in range(3)]
    for host, dev in zip(results, (args.st, args.dst_dx, args.dst_dy)):
        cl.enqueue_copy(ctx.queue, host, dev)
    return results[0], results[1], results[2]
