"""Multisampling (render's `msaa`): coverage and depth per sample, colour shaded once
per pixel for each triangle that covers any of its samples.

Sample s of every pixel lies at its centre plus modes.SAMPLE_POSITIONS[msaa][s] (the
standard positions of Direct3D 11 and Vulkan, in sixteenths of a pixel: whole steps
of the raster's fixed point, so each sample is rasterized exactly, as the same setup,
bin and raster kernels do the triangles moved by minus the offset; on a CPU the stamp
kernel tests every sample in one pass). Each sample gets a visibility plane of its
own; the planes share buffers, plane s at s * stride. The raster also flags the
mixed pixels, whose samples do not all see one face (a byte a pixel), and lists in
plane s's list the pixels whose sample s (s >= 1) is the first of the pixel's samples
to see its face (raster.SampleOutputs): the one pass over every sample as it writes
the planes out, a pass a sample by a kernel after (classify_samples). Only the mixed
pixels read the later planes (where the shading solves the later planes' weights,
only they have their ids written; the rest is not even cleared). Then:

  shade: plane 0 as a frame without multisampling, into the frame's colour (while the
      lists' lengths come home); then planes 1.. only their listed pixels, packed
      vector_width a work-item whichever pixels they are (a later plane's samples to
      shade lie along the edges, a tenth to a third of a dense mesh's pixels); each
      pixel at the centroid of the samples its triangle covers there, the centre where
      it covers them all (shade.SamplePlaneIds: never outside the triangle, and a pixel
      inside one shaded where a frame without multisampling shades it). The shading
      resolves as it goes: each colour counts for its triangle's share of the pixel's
      samples, plane 0 writing it with the background's share of the empty samples,
      the later planes adding theirs (one after another on the queue); a pixel whose
      samples all see one triangle is plane 0's colour as it was shaded.

Every channel but colour is the pixel's first sample's (plane 0). With spp > 1 the
planes are those of the supersampled frame: spp x msaa samples a pixel, shaded up to
spp times for each triangle, as GPUs combine the two.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from .. import validate
from ..context import Context
from ..modes import MSAA_COUNTS, SAMPLE_POSITION_UNIT, SAMPLE_POSITIONS, SUBPIXEL
from .clock import StageClock
from .raster import (
    DeviceFragments,
    Fragments,
    SampleOutputs,
    VisibilityPlane,
    check_geometry,
    mixed_bytes,
    rasterize_samples_to_device,
)
from .shade import SamplePlaneIds
from .variant import RasterKey


def sample_offsets(msaa: int) -> list[tuple[int, int]]:
    """Each sample's offset from the pixel centre in fixed point (x, y down)."""
    step = SUBPIXEL // SAMPLE_POSITION_UNIT
    return [(dx * step, dy * step) for dx, dy in SAMPLE_POSITIONS[msaa]]


@dataclass(frozen=True)
class SamplePlanes:
    """The visibility planes of a multisampled frame: `planes[s]` sample s's, views
    into the buffers of `outputs` (every plane's, with the flags of mixed pixels and the
    later planes' lists of the pixels they shade)."""

    planes: tuple[DeviceFragments, ...]
    outputs: SampleOutputs

    @property
    def samples(self) -> int:
        return len(self.planes)


# Elements a plane's start is a multiple of, past the device's own alignment: the
# shading reads the ids of every plane at a vector's pixels as one load (any width).
PLANE_ALIGN = 16


def plane_stride(ctx: Context, n_pixels: int) -> int:
    """Elements between planes: n_pixels rounded up so that every plane of 4-byte
    elements starts where the device allows a sub-buffer to, and at a multiple of
    PLANE_ALIGN (both powers of two)."""
    align = max(ctx.device.mem_base_addr_align // 8 // 4, PLANE_ALIGN)
    return -(-n_pixels // align) * align


def rasterize_samples(ctx: Context, msaa: int, height: int, width: int,
                      raster: Callable[[list[tuple[int, int]], list[VisibilityPlane],
                                        SampleOutputs], list[DeviceFragments]],
                      every_sample: bool = True) -> SamplePlanes:
    """The visibility planes of `msaa` samples a pixel; `raster(offsets, planes, shared)`
    is the raster stages for those samples (raster.rasterize_samples_to_device: one
    setup for all; `shared`: the buffers over every plane, SampleOutputs).
    `every_sample` False: only the first (all a frame without colour reads)."""
    offsets = sample_offsets(msaa)[:msaa if every_sample else 1]
    n_pixels = height * width
    stride = plane_stride(ctx, n_pixels)
    # Plane 0's ids and depth may be handed out as the frame's channels: frame buffers,
    # as a frame's raster writes; the weights live within the frame: scratch.
    ids, depth = (ctx.frame_buffer(4 * stride * len(offsets)) for _ in range(2))
    bary = ctx.scratch("msaa.bary", 8 * stride * len(offsets))
    later = max(len(offsets) - 1, 1)  # the later planes' lists (one, unused, without)
    outputs = SampleOutputs(
        planes=(ids, depth, bary), stride=stride,
        mixed=ctx.scratch("msaa.mixed", mixed_bytes(n_pixels)),
        lists=ctx.scratch("msaa.pixel_lists", 4 * stride * later),
        counts=ctx.upload(np.zeros(later, np.int32), writable=True))
    planes = [tuple(ctx.sub_buffer(buffer, size * stride * s, size * n_pixels)
                    for buffer, size in ((ids, 4), (depth, 4), (bary, 8)))
              for s in range(len(offsets))]
    return SamplePlanes(planes=tuple(raster(offsets, planes, outputs)), outputs=outputs)


def rasterize_at_samples(ctx: Context, clip: object, faces: object,
                         resolution: tuple[int, int], msaa: int, *,
                         tile_size: int = validate.DEFAULT_TILE_SIZE
                         ) -> list[Fragments]:
    """clraster.rasterize at every one of the `msaa` standard sample positions, as a
    multisampled frame makes them (one setup and binning; on a CPU one raster pass for
    all): Fragments per sample, in modes.SAMPLE_POSITIONS' order (the differential
    harness judges each against the oracle)."""
    clip, faces = check_geometry(clip, faces)
    height, width = validate.resolution(resolution)
    if isinstance(msaa, bool) or msaa not in MSAA_COUNTS[1:]:
        raise ValueError(f"msaa: {msaa!r} is not one of "
                         f"{', '.join(map(str, MSAA_COUNTS[1:]))}")
    key = RasterKey(tile_size=validate.tile_size(tile_size),
                    stamp_lanes=ctx.policy.stamp_lanes)

    def raster(offsets, planes, shared):
        return rasterize_samples_to_device(ctx, clip, faces, height, width, key,
                                           StageClock(), offsets, planes, shared=shared)
    return [plane.read(ctx) for plane in rasterize_samples(ctx, msaa, height, width,
                                                           raster).planes]


def run_msaa_shade(ctx: Context, samples: SamplePlanes, shade_plane: Callable[..., cl.Buffer],
                   clock: StageClock, out: cl.Buffer | None = None) -> cl.Buffer:
    """The resolved colour (float4 per pixel) of the planes into `out` (None: a new
    buffer), its kernels still running: `shade_plane(frags, out, pixels, centroid)`
    shades one plane's visibility buffer (the shade stage's run_shade) into `out`
    (None: a new buffer), with `pixels` (list, count) only those pixels, at the
    centroids `centroid` gives, weighted by their shares of the samples, and returns
    it."""
    first, shared = samples.planes[0], samples.outputs
    n_pixels, stride, count = first.height * first.width, shared.stride, samples.samples
    ids = shared.planes[0]
    # The raster listed the later planes' pixels: their lengths come home while plane 0
    # is shaded into the frame's colour (already each pixel's whose samples all see
    # one triangle).
    listed = np.empty(count - 1, np.int32)
    counted = cl.enqueue_copy(ctx.queue, listed, shared.counts, is_blocking=False)
    color = shade_plane(first, out, None, SamplePlaneIds(ids, stride, count, 0,
                                                         mixed=shared.mixed))
    with clock.waiting():  # the raster's kernels
        counted.wait()
    for s, plane in enumerate(samples.planes[1:], 1):
        shade_plane(plane, color, (ctx.sub_buffer(shared.lists, 4 * stride * (s - 1),
                                                  4 * n_pixels), int(listed[s - 1])),
                    SamplePlaneIds(ids, stride, count, s))
    return color
