"""Transparency (materials of alpha_mode "blend"): the opaque surfaces as a frame
without them, then up to `layers` transparent surfaces a pixel, found nearest first by
depth peeling, shaded, and laid over the opaque colour from the farthest to the
nearest, whatever the order of the faces.

Layer k is a raster pass of the blended faces alone (every other face dropped through
the faces' own cull modes, modes.FACE_DROPPED) keeping, per pixel, the nearest
candidate behind layer k - 1's (depth, input face) and in front of the opaque
surface's depth (raster.cl's PEEL): the visibility order's next surface, exactly, on
every raster form and tile size. One pass more counts the pixels with more layers
than `layers` (Frame.dropped_layers): their farthest surfaces are left out. The
layers' planes share buffers as multisampling's (frame/msaa.py). Every channel but
colour is the opaque surface's.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from .assemble import SceneBuffers
from .clock import StageClock
from .msaa import plane_stride
from .raster import DeviceFragments, VisibilityPlane, alpha_tables
from .variant import VariantKey

# Pixels per work-group of the compositing kernel.
BLEND_GROUP = 256


@kernel_args("blend.cl", "blend_layers")
class BlendArgs(KernelArgs):
    ids: cl.Buffer            # (layers, stride) int32 each layer's triangle, -1 none
    bary: cl.Buffer           # (layers, stride) float2 their weights
    colors: cl.Buffer         # (layers, stride) float4 their shaded colours
    plane_stride: np.int32
    n_pixels: np.int32
    layers: np.int32
    face_material: cl.Buffer
    opacity: cl.Buffer        # (K,) float32 each material's
    faces: cl.Buffer | None = None        # a texture's alpha (None without a texture)
    mat_texture: cl.Buffer | None = None
    uvs: cl.Buffer | None = None
    texels: cl.Buffer | None = None
    tex_levels: cl.Buffer | None = None
    textures: cl.Buffer | None = None
    vertex_alpha: cl.Buffer | None = None  # (N,) float32 (None without VERTEX_ALPHA)
    color: cl.Buffer          # (n_pixels,) float4 the opaque colour in, laid over out


# raster(planes, floor (depth, id), ceiling) -> one layer's DeviceFragments
LayerRaster = Callable[[VisibilityPlane, tuple[cl.Buffer, cl.Buffer], cl.Buffer],
                       DeviceFragments]


def run_transparency(ctx: Context, buffers: SceneBuffers, key: VariantKey,
                     opaque: DeviceFragments, color: cl.Buffer, raster: LayerRaster,
                     shade_plane: Callable[[DeviceFragments, cl.Buffer], object],
                     clock: StageClock) -> cl.Buffer:
    """The transparent layers over `color` (the opaque surfaces' shaded colour, in
    place), kernels still running; returns the ids of the pass after the last layer
    (where it covers, a pixel had more layers than key.layers)."""
    height, width, count = opaque.height, opaque.width, key.layers
    n_pixels = height * width
    stride = plane_stride(ctx, n_pixels)
    ids = ctx.scratch("blend.ids", 4 * stride * (count + 1))
    depth = ctx.scratch("blend.depth", 4 * stride * (count + 1))
    bary = ctx.scratch("blend.bary", 8 * stride * (count + 1))
    colors = ctx.scratch("blend.colors", 16 * stride * count)
    # before the first layer, no floor: -inf and no face
    floor = (ctx.scratch("blend.no_floor_depth", 4 * n_pixels),
             ctx.scratch("blend.no_floor_id", 4 * n_pixels))
    cl.enqueue_fill_buffer(ctx.queue, floor[0], np.float32(-np.inf), 0, 4 * n_pixels)
    cl.enqueue_fill_buffer(ctx.queue, floor[1], np.int32(-1), 0, 4 * n_pixels)
    layers = []
    for k in range(count + 1):
        plane = tuple(ctx.sub_buffer(buffer, size * stride * k, size * n_pixels)
                      for buffer, size in ((ids, 4), (depth, 4), (bary, 8)))
        layer = raster(plane, floor, opaque.depth)
        floor = (layer.depth, layer.tri_id)
        layers.append(layer)
    for k, layer in enumerate(layers[:count]):
        shade_plane(layer, ctx.sub_buffer(colors, 16 * stride * k, 16 * n_pixels))
    alpha_from: dict[str, cl.Buffer] = {}
    if key.textured:  # the tables a texture's alpha is read from, as the cut-outs'
        tables = alpha_tables(buffers, key)
        alpha_from = {name: tables[name] for name in ("faces", "mat_texture", "uvs", "texels",
                                                      "tex_levels", "textures")}
    if key.vertex_alpha:
        alpha_from.update(faces=buffers.named("faces"),
                          vertex_alpha=buffers.named("vertex_alpha"))
    options = (("-DTEXTURED", *key.texel_options) if key.textured else ()) + (
        ("-DVERTEX_ALPHA",) if key.vertex_alpha else ())
    group = min(BLEND_GROUP, ctx.device.max_work_group_size)
    clock.kernel("shade", ctx.launch(BlendArgs(
        ids=ids, bary=bary, colors=colors, plane_stride=np.int32(stride),
        n_pixels=np.int32(n_pixels), layers=np.int32(count),
        face_material=buffers.named("face_mesh"), opacity=buffers.named("material_opacity"),
        **alpha_from, color=color), options, (-(-n_pixels // group) * group,), (group,)))
    return layers[count].tri_id


def dropped_layers(ctx: Context, beyond: cl.Buffer, n_pixels: int) -> int:
    """How many pixels have a transparent surface past the last layer kept."""
    return int(np.count_nonzero(ctx.read(beyond, (n_pixels,), np.int32) >= 0))
