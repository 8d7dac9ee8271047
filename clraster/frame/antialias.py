"""Antialias stage (render's aa="analytic"): after shading, each silhouette edge's two
pixels blended by how much of each the edge covers (Laine et al. 2020, "Modular
Primitives for High-Performance Differentiable Rendering", section 4: nvdiffrast's
antialias), on the samples before they are resolved.

Wherever two neighbouring samples see different triangles (or a triangle and the
background), the front triangle's edge that crosses the segment between their centres,
if it is a silhouette (the face across it turns away, or there is none), moves colour
from one to the other by how far from the midpoint it crosses. The kernel is
clraster.torch's antialias (kernels/diff.cl, in float), reading the visibility buffer,
the shaded colour and the clip-space positions, after a pass over the faces that
marks their silhouette edges in this view; the edge adjacency is the scene's, by
position (scene.meshes.edge_opposites), made once with its buffers.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from ..context import Context
from ..diff import AntialiasForwardArgs, SilhouetteArgs, pixel_range, silhouette_range
from .assemble import SceneBuffers
from .clock import StageClock
from .raster import DeviceFragments
from .vertex import VertexOutput


def run_antialias(ctx: Context, color: cl.Buffer, frags: DeviceFragments,
                  buffers: SceneBuffers, vertex: VertexOutput, clock: StageClock,
                  out: cl.Buffer | None = None) -> cl.Buffer:
    """`color` (float4 per sample) antialiased into `out` (None: a new buffer), its
    kernel still running (charged to "antialias" on `clock`)."""
    out = out if out is not None else ctx.frame_buffer(16 * frags.height * frags.width)
    clip, faces = vertex.clip_buffer(ctx), buffers.named("faces")
    n_faces = len(buffers.arrays.flat.faces)
    silhouettes = ctx.scratch("antialias.silhouettes", n_faces)
    clock.kernel("antialias", ctx.launch(SilhouetteArgs(
        pos=clip, vertices_per_view=np.int32(0), faces=faces,
        opposite=buffers.named("edge_opposites"), n_faces=np.int32(n_faces),
        silhouettes=silhouettes), (), *silhouette_range(ctx, n_faces)))
    clock.kernel("antialias", ctx.launch(AntialiasForwardArgs(
        color=color, channels=np.int32(4), ids=frags.tri_id, depth=frags.depth, pos=clip,
        vertices_per_view=np.int32(0), faces=faces, silhouettes=silhouettes,
        n_faces=np.int32(n_faces), width=np.int32(frags.width),
        height=np.int32(frags.height), y_sign=np.float32(-1), out=out),
        (), *pixel_range(ctx, frags.width, frags.height)))
    return out
