"""Antialias stage (render's aa="analytic"): after shading, each silhouette edge's two
pixels blended by how much of each the edge covers (Laine et al. 2020, "Modular
Primitives for High-Performance Differentiable Rendering", section 4: nvdiffrast's
antialias), on the samples before they are resolved.

Wherever two neighbouring samples see different triangles (or a triangle and the
background), the front triangle's edge that crosses the segment between their centres,
if it is a silhouette (the face across it turns away, or there is none), moves colour
from one to the other by how far from the midpoint it crosses. The arithmetic is
clraster.torch's antialias (kernels/diff.cl, in float), reading the visibility buffer,
the shaded colour and the clip-space positions, after a pass over the faces that
marks their silhouette edges in this view; the edge adjacency is the scene's, by
position (scene.meshes.edge_opposites), made once with its buffers. Here in place, the
same values: the pixels it changes listed with their values, then written over the
colour (diff.cl's antialias_changes and antialias_write), so the frame is not copied.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from ..context import Context
from ..diff import (
    GROUP,
    AntialiasChangesArgs,
    AntialiasWriteArgs,
    SilhouetteArgs,
    pixel_range,
    silhouette_range,
)
from ..modes import AA_SPAN
from .assemble import SceneBuffers
from .clock import StageClock
from .raster import DeviceFragments
from .vertex import VertexOutput


def run_antialias(ctx: Context, color: cl.Buffer, frags: DeviceFragments,
                  buffers: SceneBuffers, vertex: VertexOutput, clock: StageClock) -> cl.Buffer:
    """`color` (float4 per sample) antialiased in place and returned, its kernels still
    running (charged to "antialias" on `clock`)."""
    n_pixels = frags.height * frags.width
    clip, faces = vertex.clip_buffer(ctx), buffers.named("faces")
    n_faces = len(buffers.arrays.flat.faces)
    silhouettes = ctx.scratch("antialias.silhouettes", n_faces)
    clock.kernel("antialias", ctx.launch(SilhouetteArgs(
        pos=clip, vertices_per_view=np.int32(0), faces=faces,
        opposite=buffers.named("edge_opposites"), n_faces=np.int32(n_faces),
        silhouettes=silhouettes), (), *silhouette_range(ctx, n_faces)))
    count = ctx.scratch("antialias.count", 4)
    changed = ctx.scratch("antialias.changed", 4 * n_pixels)
    new_values = ctx.scratch("antialias.values", 16 * n_pixels)  # the first count's touched
    cl.enqueue_fill_buffer(ctx.queue, count, np.int32(0), 0, 4)
    clock.kernel("antialias", ctx.launch(AntialiasChangesArgs(
        color=color, channels=np.int32(4), ids=frags.tri_id, depth=frags.depth, pos=clip,
        vertices_per_view=np.int32(0), faces=faces, silhouettes=silhouettes,
        n_faces=np.int32(n_faces), width=np.int32(frags.width),
        height=np.int32(frags.height), y_sign=np.float32(-1), count=count,
        changed=changed, new_values=new_values), (),
        *pixel_range(ctx, -(-frags.width // AA_SPAN), frags.height)))
    # a few groups striding over however many changed (the count stays on the device)
    clock.kernel("antialias", ctx.launch(AntialiasWriteArgs(
        count=count, changed=changed, new_values=new_values, channels=np.int32(4),
        color=color), (),
        *ctx.work_range((GROUP * ctx.device.max_compute_units,), (GROUP,))))
    return color
