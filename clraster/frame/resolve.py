"""Resolve stage: the frame's output channels made from the shaded samples and the
visibility buffer, then read back into numpy, only the channels asked for.

Colour is box-filtered over each pixel's samples; every other channel is that of the
sample nearest the pixel centre (kernels/outputs.cl). At one sample per pixel depth
and triangle ids are the raster's own buffers, read as they are.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from .assemble import SceneBuffers
from .bin import check_lists
from .raster import DeviceFragments
from .variant import VariantKey
from .vertex import VertexOutput

# Each channel: components per pixel and dtype (one component: an (H, W) array).
CHANNELS: dict[str, tuple[int, type]] = {
    "color": (4, np.float32), "depth": (1, np.float32), "tri_id": (1, np.int32),
    "mesh_id": (1, np.int32), "normal": (3, np.float32), "position": (3, np.float32),
    "uv": (2, np.float32), "bary": (2, np.float32), "view_depth": (1, np.float32)}


def channel_bytes(outputs: tuple[str, ...]) -> int:
    """Device bytes per output pixel of these channels."""
    return sum(n * np.dtype(dtype).itemsize for n, dtype in
               (CHANNELS[o] for o in outputs))


@kernel_args("outputs.cl", "resolve_color")
class ResolveColorArgs(KernelArgs):
    color_in: cl.Buffer
    factor: np.int32           # samples per pixel side
    width: np.int32            # output pixels
    height: np.int32
    color_out: cl.Buffer


@kernel_args("outputs.cl", "write_outputs")
class WriteOutputsArgs(KernelArgs):
    tri_id: cl.Buffer          # the visibility buffer (samples)
    bary: cl.Buffer
    depth: cl.Buffer
    factor: np.int32           # samples per pixel side
    width: np.int32            # output pixels
    n_pixels: np.int32
    faces: cl.Buffer
    face_mesh: cl.Buffer
    positions: cl.Buffer | None = None  # (N, 4) float32 world space (normal, position)
    normals: cl.Buffer | None = None    # (N, 4) float32 (normal, smooth shading)
    eye: np.ndarray
    uvs: cl.Buffer | None = None        # (N, 2) float32 (uv)
    mat_texture: cl.Buffer | None = None  # the rest: per-pixel mappings (uv)
    obj_positions: cl.Buffer | None = None
    obj_normals: cl.Buffer | None = None
    mappings: cl.Buffer | None = None
    mapping_kinds: cl.Buffer | None = None
    vertex_view_depth: cl.Buffer | None = None  # (N,) float32 (view_depth)
    tri_id_out: cl.Buffer | None = None
    depth_out: cl.Buffer | None = None
    mesh_id_out: cl.Buffer | None = None
    normal_out: cl.Buffer | None = None
    position_out: cl.Buffer | None = None
    uv_out: cl.Buffer | None = None
    bary_out: cl.Buffer | None = None
    view_depth_out: cl.Buffer | None = None


@kernel_args("outputs.cl", "write_outputs_vec")
class WriteOutputsVecArgs(WriteOutputsArgs):
    """write_outputs' arguments, for its VW-pixels-per-work-item form."""


# Pixels a work-group of the output kernels: a fixed size, as every kernel's (PoCL
# builds a kernel again for each group size: a new frame size would rebuild); PoCL's
# own choice measured the same as 256 to 4096 (the bunny at 512x512 with normals).
OUTPUT_GROUP_PIXELS = 256


def _write_outputs(ctx: Context, frags: DeviceFragments, key: VariantKey,
                   buffers: SceneBuffers, vertex: VertexOutput, factor: int, height: int,
                   width: int, into: dict[str, np.ndarray] | None) -> dict[str, cl.Buffer]:
    """write_outputs for the channels it makes (key.written_outputs), their buffers
    (written straight into `into`'s arrays where it gives them)."""
    named = buffers.named
    n = height * width
    out = {name: ctx.lend_writable(into[name]) if into is not None
           else ctx.frame_buffer(channel_bytes((name,)) * n) for name in key.written_outputs}
    uses = set(key.written_outputs)
    pixel_mapped = key.pixel_mapped_uv
    lanes = key.vector_width
    record = WriteOutputsVecArgs if lanes > 1 else WriteOutputsArgs
    args = record(
        tri_id=frags.tri_id, bary=frags.bary, depth=frags.depth, factor=factor,
        width=width, n_pixels=n, faces=named("faces"),
        face_mesh=named("face_mesh"),
        positions=named("positions_f32x4") if uses & {"normal", "position"} else None,
        normals=named("normals_f32x4") if key.smooth_normals else None,
        eye=vertex.eye, uvs=named("uv") if "uv" in uses else None,
        mat_texture=named("material_texture") if pixel_mapped else None,
        obj_positions=named("obj_positions") if pixel_mapped else None,
        obj_normals=named("obj_normals") if pixel_mapped else None,
        mappings=ctx.upload(vertex.mappings) if pixel_mapped else None,
        mapping_kinds=named("mapping_kinds") if pixel_mapped else None,
        vertex_view_depth=ctx.upload(vertex.view_depth) if "view_depth" in uses else None,
        **{f"{name}_out": buf for name, buf in out.items()})
    ctx.launch(args, key.output_options,
               *ctx.work_range((-(-n // lanes),), (OUTPUT_GROUP_PIXELS // lanes,)))
    return out


def run_resolve(ctx: Context, color: cl.Buffer | None, frags: DeviceFragments,
                key: VariantKey, buffers: SceneBuffers, vertex: VertexOutput, height: int,
                width: int, into: dict[str, np.ndarray] | None = None,
                lent: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Every channel of key.outputs, (H, W) or (H, W, C), read back with one wait:
    mapped from the device buffers, or, with `into` (a batch's slices, returned), in
    those arrays: kernels write the channels they make straight into them (`lent`
    names those the caller's buffers already hold, as the shaded colour), the raster's
    own buffers are copied."""
    factor = key.spp_factor
    device: dict[str, cl.Buffer] = {}
    made = set(lent)
    if key.shaded:
        device["color"] = color
        if factor > 1:
            args = ResolveColorArgs(
                color_in=color, factor=factor, width=width,
                height=height,
                color_out=ctx.lend_writable(into["color"]) if into is not None
                else ctx.frame_buffer(16 * height * width))
            ctx.launch(args, (), *ctx.work_range((width, height)))
            device["color"] = args.color_out
            made.add("color")
    device |= {name: getattr(frags, name) for name in key.raster_outputs}
    if key.written_outputs:
        written = _write_outputs(ctx, frags, key, buffers, vertex, factor, height, width,
                                 into)
        device |= written
        made |= set(written)
    # Tile lists laid out on the device: the pairs they needed, read with the channels
    # (bin.check_lists: a frame whose lists were short drew nothing and is made again).
    lists, summary = frags.lists, np.zeros(2, np.int32)
    if into is not None:
        ctx.sync_lent([(device[name], into[name]) for name in key.outputs if name in made])
        ctx.read_into([(device[name], into[name]) for name in key.outputs
                       if name not in made] + ([(lists[0], summary)] if lists else []))
        channels = into
    else:
        reads = [(device[name], channel_shape(name, height, width), CHANNELS[name][1])
                 for name in key.outputs] + ([(lists[0], (2,), np.int32)] if lists else [])
        mapped = ctx.read_all(reads)
        if lists:
            summary = mapped.pop()
        channels = dict(zip(key.outputs, mapped))
    if lists:
        check_lists(ctx, summary, lists[1])
    return channels


def channel_shape(name: str, height: int, width: int) -> tuple[int, ...]:
    """(H, W) for a one-component channel, else (H, W, C)."""
    components = CHANNELS[name][0]
    return (height, width) if components == 1 else (height, width, components)

