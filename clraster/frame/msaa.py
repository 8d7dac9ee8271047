"""Multisampling (render's `msaa`): coverage and depth per sample, colour shaded once
per pixel for each triangle that covers any of its samples.

Sample s of every pixel lies at its centre plus modes.SAMPLE_POSITIONS[msaa][s] (the
standard positions of Direct3D 11 and Vulkan, in sixteenths of a pixel: whole steps
of the raster's fixed point, so each sample is rasterized exactly, by the same setup,
bin and raster kernels with the triangles moved by minus the offset). Each sample gets
a visibility plane of its own; the planes share buffers, plane s at s * stride. Then:

  msaa_shade_ids: per pixel, the samples that are the first to see their triangle
  ->  shade: plane 0 as a frame without multisampling, into the frame's colour;
      planes 1.. only those samples, into scratch (nothing else of them is read), and
      only the vectors of pixels that hold one (msaa_vector_lists: a later plane's
      samples to shade lie along the edges, a few in a hundred);
      each at the sample's own weights (never outside the triangle, as centroid
      sampling)
  ->  msaa_resolve: at the pixels whose samples see more than one triangle (plane 0
      alone is the answer elsewhere), each shaded sample's colour times its
      triangle's share of the pixel's samples (the background's for the empty ones).

Every channel but colour is the pixel's first sample's (plane 0). With spp > 1 the
planes are those of the supersampled frame: spp x msaa samples a pixel, shaded up to
spp times for each triangle, as GPUs combine the two.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from ..modes import SAMPLE_POSITION_UNIT, SAMPLE_POSITIONS, SUBPIXEL
from .clock import StageClock
from .raster import DeviceFragments, VisibilityPlane

# Pixels per work-group of both kernels.
MSAA_GROUP = 256


@kernel_args("msaa.cl", "msaa_shade_ids")
class ShadeIdsArgs(KernelArgs):
    ids: cl.Buffer            # (samples, stride) int32 the planes' triangles
    plane_stride: np.int32
    n_pixels: np.int32
    vector_width: np.int32    # pixels a shading work-item takes (VariantKey.vector_width)
    n_vectors: np.int32       # vectors of them in a plane
    shade_ids: cl.Buffer      # (samples - 1, stride) int32 out: planes 1.. to shade
    edge: cl.Buffer           # (n_pixels,) uint8 out: the samples see several
    vector_flags: cl.Buffer   # (samples - 1, n_vectors) uint8, zeroed: out, 1 to shade


@kernel_args("msaa.cl", "msaa_vector_lists")
class VectorListsArgs(KernelArgs):
    vector_flags: cl.Buffer
    n_vectors: np.int32
    list_stride: np.int32     # elements between the planes' lists
    counts: cl.Buffer         # (samples - 1,) int32, zeroed: out, each plane's
    lists: cl.Buffer          # (samples - 1, list_stride) int32 out: the vectors to shade


@kernel_args("msaa.cl", "msaa_resolve")
class ResolveArgs(KernelArgs):
    ids: cl.Buffer
    edge: cl.Buffer
    colors: cl.Buffer         # (samples - 1, stride) float4 planes 1..'s shaded colours
    plane_stride: np.int32
    n_pixels: np.int32
    background: np.ndarray    # float4 the scene's, of the empty samples
    color: cl.Buffer          # (n_pixels,) float4 plane 0's colour in, the pixels' out


def sample_offsets(msaa: int) -> list[tuple[int, int]]:
    """Each sample's offset from the pixel centre in fixed point (x, y down)."""
    step = SUBPIXEL // SAMPLE_POSITION_UNIT
    return [(dx * step, dy * step) for dx, dy in SAMPLE_POSITIONS[msaa]]


@dataclass(frozen=True)
class SamplePlanes:
    """The visibility planes of a multisampled frame: `planes[s]` sample s's, views
    into shared buffers (`tri_id` holds every plane's ids, plane s at s * stride)."""

    planes: tuple[DeviceFragments, ...]
    tri_id: cl.Buffer
    stride: int

    @property
    def samples(self) -> int:
        return len(self.planes)


def plane_stride(ctx: Context, n_pixels: int) -> int:
    """Elements between planes: n_pixels rounded up so that every plane of 4-byte
    elements starts where the device allows a sub-buffer to."""
    align = max(ctx.device.mem_base_addr_align // 8 // 4, 1)
    return -(-n_pixels // align) * align


def rasterize_samples(ctx: Context, msaa: int, height: int, width: int,
                      raster: Callable[[list[tuple[int, int]], list[VisibilityPlane]],
                                       list[DeviceFragments]],
                      every_sample: bool = True) -> SamplePlanes:
    """The visibility planes of `msaa` samples a pixel; `raster(offsets, planes)` is the
    raster stages for those samples (raster.rasterize_samples_to_device: one setup for
    all). `every_sample` False: only the first (all a frame without colour reads)."""
    offsets = sample_offsets(msaa)[:msaa if every_sample else 1]
    n_pixels = height * width
    stride = plane_stride(ctx, n_pixels)
    # Plane 0's ids and depth may be handed out as the frame's channels: frame buffers,
    # as a frame's raster writes; the weights live within the frame: scratch.
    ids, depth = (ctx.frame_buffer(4 * stride * len(offsets)) for _ in range(2))
    bary = ctx.scratch("msaa.bary", 8 * stride * len(offsets))
    planes = [tuple(ctx.sub_buffer(buffer, size * stride * s, size * n_pixels)
                    for buffer, size in ((ids, 4), (depth, 4), (bary, 8)))
              for s in range(len(offsets))]
    return SamplePlanes(planes=tuple(raster(offsets, planes)), tri_id=ids, stride=stride)


def run_msaa_shade(ctx: Context, samples: SamplePlanes, background: tuple[float, ...],
                   shade_plane: Callable[..., cl.Buffer], vector_width: int,
                   clock: StageClock, out: cl.Buffer | None = None) -> cl.Buffer:
    """The resolved colour (float4 per pixel) of the planes into `out` (None: a new
    buffer), its kernels still running: `shade_plane(frags, out, shaded_only, vectors)`
    shades one plane's visibility buffer (the shade stage's run_shade) into `out`
    (None: a new buffer), with `vectors` (list, count) only those vectors of
    `vector_width` pixels, and returns it."""
    first = samples.planes[0]
    n_pixels, stride, count = first.height * first.width, samples.stride, samples.samples
    n_vectors = -(-n_pixels // vector_width)
    shade_ids = ctx.scratch("msaa.shade_ids", 4 * stride * (count - 1))
    colors = ctx.scratch("msaa.colors", 16 * stride * (count - 1))
    edge = ctx.scratch("msaa.edge", n_pixels)
    flags = ctx.scratch("msaa.vector_flags", n_vectors * (count - 1))
    list_stride = plane_stride(ctx, n_vectors)  # each plane's list a sub-buffer
    lists = ctx.scratch("msaa.vector_lists", 4 * list_stride * (count - 1))
    listed = np.zeros(count - 1, np.int32)
    counts = ctx.upload(listed, writable=True)
    cl.enqueue_fill_buffer(ctx.queue, flags, np.uint8(0), 0, n_vectors * (count - 1))
    group = min(MSAA_GROUP, ctx.device.max_work_group_size)
    size = (-(-n_pixels // group) * group,)
    common = dict(plane_stride=np.int32(stride), n_pixels=np.int32(n_pixels))
    options = (f"-DSAMPLES={count}",)
    clock.kernel("shade", ctx.launch(ShadeIdsArgs(
        ids=samples.tri_id, vector_width=np.int32(vector_width),
        n_vectors=np.int32(n_vectors), shade_ids=shade_ids, edge=edge, vector_flags=flags,
        **common), options, size, (group,)))
    clock.kernel("shade", ctx.launch(VectorListsArgs(
        vector_flags=flags, n_vectors=np.int32(n_vectors), list_stride=np.int32(list_stride),
        counts=counts, lists=lists),
        (), (-(-n_vectors // group) * group, count - 1), (group, 1)))
    # Plane 0 is shaded into the frame's colour, already each pixel's whose samples all
    # see one triangle, while the lists of the later planes' few vectors come home.
    color = shade_plane(first, out, False, None)
    cl.enqueue_copy(ctx.queue, listed, counts)
    for s, plane in enumerate(samples.planes[1:], 1):
        shade_plane(dataclasses.replace(
            plane, tri_id=ctx.sub_buffer(shade_ids, 4 * stride * (s - 1), 4 * n_pixels)),
            ctx.sub_buffer(colors, 16 * stride * (s - 1), 16 * n_pixels), True,
            (ctx.sub_buffer(lists, 4 * list_stride * (s - 1), 4 * n_vectors),
             int(listed[s - 1])))
    clock.kernel("shade", ctx.launch(ResolveArgs(ids=samples.tri_id, edge=edge, colors=colors,
                                                 background=np.array(background, np.float32),
                                                 color=color, **common), options, size,
                                     (group,)))
    return color
