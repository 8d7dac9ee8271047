"""Setup stage, on the device: per face, exact integer edge functions (in pixel steps,
the top-left fill rule folded in), the area sign after snapping (zero area: culled),
the cull mode, depth and 1/w, pixel bounds, and for the bin stage each tile's count of
triangles and the slots of the faces that lie in one tile."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from ..modes import CULL_MODES, RASTER_TRI_DTYPE
from .clip import ScreenGeometry
from .clock import StageClock
from .variant import RasterKey

# Faces per setup work-group: large, so each group's flush of its local tile counts
# (one pass over the tile table) is shared by many faces; but at least GROUPS_PER_UNIT
# groups for each compute unit where the mesh is small, so none idles (the textured
# spot's 5,856 faces in two groups of 4096 left one of two cores a third of the work:
# its setup at 480x270, alternating, 0.41 -> 0.32 ms in groups of 512).
SETUP_GROUP = 4096
SETUP_GROUP_MIN = 256
GROUPS_PER_UNIT = 4


@kernel_args("setup.cl", "setup_triangles")
class SetupArgs(KernelArgs):
    faces: cl.Buffer          # (T, 3) int32: input faces, then clipped pieces
    vertices: cl.Buffer       # (V,) modes.SCREEN_VERTEX_DTYPE: ScreenGeometry.vertices
    skip: cl.Buffer | None    # (M,) uint8 input faces to drop (None: drop none)
    has_skip: np.int32
    piece_orig: cl.Buffer     # (P,) int32 input face of each piece
    n_input: np.int32
    count: np.int32
    width: np.int32
    height: np.int32
    cull: np.int32            # modes.CULL_MODES index
    face_cull: cl.Buffer | None  # (M,) uint8 each input face's own cull mode (None: none)
    has_face_cull: np.int32
    tile_shift: np.int32      # log2 of the tile size
    tiles_x: np.int32
    n_tiles: np.int32
    use_local: np.int32       # count per work-group in local_counts first
    sample_dx: np.int32       # the sample's offset from the pixel centre, fixed point
    sample_dy: np.int32       # (multisampling; 0 at the centre)
    sample_margin: np.int32   # bounds and tile tests grown for samples this far (fixed point)
    out: cl.Buffer            # (T,) RasterTri
    tile_span: cl.Buffer      # (T,) short4 tile range (tx0, ty0, tx1, ty1), empty if dropped
    counts: cl.Buffer         # (2, tiles) int32, zeroed: triangles per tile, then the
                              # single-tile faces among them
    tile_slot: cl.Buffer      # (T,) int32 out: a single-tile face's slot among those
    local_counts: cl.LocalMemory  # (tiles,) int32 per work-group, or 4 bytes unused


@dataclass(frozen=True)
class SetupTriangles:
    """On the device: tris (T,) RasterTri; tile_span (T,) short4 tile ranges; tile_slot
    (T,) int32, a face in a single tile its slot among that tile's single-tile faces
    (which come first in its list); counts (2, tiles_x * tiles_y) int32, how many
    triangles each tile's list will hold, then how many of them lie in that tile alone.
    On the host where run_setup read them back (the stage's one wait for the device;
    None otherwise): tile_counts and single_counts, the two rows of counts."""

    count: int
    tris: cl.Buffer
    tile_span: cl.Buffer
    tile_slot: cl.Buffer
    counts: cl.Buffer
    tile_counts: np.ndarray | None
    single_counts: np.ndarray | None
    sample_margin: int = 0    # run_setup's: the bin stage's tile test grows by as much

    def bbox(self, ctx: Context) -> np.ndarray:
        """(T, 4) int32 inclusive pixel bounds x0, y0, x1, y1 (x0 > x1 where setup
        dropped the face: its tile span is empty, its RasterTri unwritten), read back
        for the numpy reference binning."""
        tris = ctx.read(self.tris, (self.count,), RASTER_TRI_DTYPE)
        span = ctx.read(self.tile_span, (self.count, 4), np.int16)
        bbox = np.array(tris["bbox"])
        bbox[span[:, 0] > span[:, 2]] = (1, 0, 0, 0)
        return bbox


def setup_lanes(ctx: Context) -> int:
    """The faces a setup work-item takes at once, one a lane: as many as a vector holds
    int64 lanes (the edge constants' width), half the shading's float width (AVX2: 4,
    AVX-512: 8); 1 on GPUs and where that is under 4. Wider, the int64 vectors span
    several registers (and PoCL warns of the calling convention at every build)."""
    lanes = ctx.policy.vector_width // 2
    return lanes if lanes >= 4 else 1


def setup_options(ctx: Context) -> tuple[str, ...]:
    """setup.cl's build options (its lanes)."""
    lanes = setup_lanes(ctx)
    return (f"-DVW={lanes}", "-DGROUP_COUNTED_IN_ORDER") if lanes > 1 else ()


def run_setup(ctx: Context, geo: ScreenGeometry, key: RasterKey, width: int, height: int,
              faces_buffer: cl.Buffer | None = None, face_cull: cl.Buffer | None = None,
              sample_offset: tuple[int, int] = (0, 0), sample_margin: int = 0,
              read_counts: bool = True, clock: StageClock | None = None) -> SetupTriangles:
    """`faces_buffer`: geo.faces already on the device (a scene's cached buffer), used
    when nothing was clipped (the faces are then the input's own). `face_cull`: (M,)
    uint8 cull mode of each input face, applied besides key.cull. `sample_offset`:
    (dx, dy) in fixed point (1 / SUBPIXEL pixel), y down: the triangles as seen from the
    sample that far from each pixel centre (exact: a move by whole fixed-point steps).
    `sample_margin`: the bounds and tiles of every sample up to that far from the pixel
    centres along each axis (fixed point), so that offset_tris can place each sample's
    triangles in the same tile lists (multisampling). `read_counts`: read the tile
    counts back (a wait) for the host to lay the lists out; else they stay on the device
    for bin.cl's bin_layout. `clock`: where the kernel's time is charged ("setup")."""
    n_faces = geo.faces.shape[0]
    tiles_x, tiles_y = key.tiles(width, height)
    tris = ctx.scratch("setup.tris", RASTER_TRI_DTYPE.itemsize * n_faces)
    tile_span = ctx.scratch("setup.tile_span", 8 * n_faces)
    n_tiles = tiles_x * tiles_y
    both = np.zeros((2, n_tiles), np.int32) if read_counts else None  # read back here
    counts_bytes = 8 * n_tiles  # tile counts, single-tile counts
    # Per-work-group counts in local memory where the tile table fits comfortably.
    use_local = 4 * n_tiles <= ctx.device.local_mem_size // 2
    # Both tables in one buffer, filled and read with one command each: two commands
    # fewer in a frame whose commands PoCL runs one after another.
    counts_buffer = ctx.scratch("setup.counts", counts_bytes)
    tile_slot = ctx.scratch("setup.tile_slot", 4 * n_faces)
    if n_faces:
        cl.enqueue_fill_buffer(ctx.queue, counts_buffer, np.int32(0), 0, counts_bytes)
        faces = faces_buffer if faces_buffer is not None and not geo.piece_orig.size \
            else ctx.upload(geo.faces)
        # With the counts read below, geo outlives the wait for them and the device may
        # read it in place; without, nothing here waits: it is copied.
        share = ctx.lend if read_counts else ctx.upload
        vertices = geo.vertices if isinstance(geo.vertices, cl.Buffer) \
            else share(geo.vertices)
        args = SetupArgs(
            faces=faces, vertices=vertices,
            skip=None if geo.skip is None else ctx.upload(geo.skip),
            has_skip=int(geo.skip is not None),
            # nothing clipped: the kernel reads the placeholder's first and drops it
            piece_orig=ctx.upload(geo.piece_orig) if geo.piece_orig.size else None,
            n_input=geo.n_input_faces, count=n_faces, width=width, height=height,
            cull=CULL_MODES.index(key.cull), face_cull=face_cull,
            has_face_cull=int(face_cull is not None),
            tile_shift=key.tile_shift, tiles_x=tiles_x,
            n_tiles=n_tiles, use_local=int(use_local),
            sample_dx=sample_offset[0], sample_dy=sample_offset[1],
            sample_margin=sample_margin, out=tris,
            tile_span=tile_span, counts=counts_buffer, tile_slot=tile_slot,
            local_counts=cl.LocalMemory(4 * n_tiles if use_local else 4))
        lanes = setup_lanes(ctx)
        balanced = n_faces // (GROUPS_PER_UNIT * ctx.device.max_compute_units)
        # faces a work-group (work_range narrows it to what the device allows)
        group = min(SETUP_GROUP, max(SETUP_GROUP_MIN, 1 << max(balanced, 1).bit_length() - 1))
        event = ctx.launch(args, setup_options(ctx),
                           *ctx.work_range((-(-n_faces // lanes),), (group // lanes,)))
        if read_counts:  # the stage's own time then includes the kernel's
            cl.enqueue_copy(ctx.queue, both, counts_buffer)
        elif clock is not None:  # it runs while the frame waits at its read-back
            clock.kernel("setup", event)
    elif not read_counts:  # no faces: nothing in any list
        cl.enqueue_fill_buffer(ctx.queue, counts_buffer, np.int32(0), 0, counts_bytes)
    return SetupTriangles(count=n_faces, tris=tris, tile_span=tile_span, tile_slot=tile_slot,
                          counts=counts_buffer,
                          tile_counts=None if both is None else both[0],
                          single_counts=None if both is None else both[1],
                          sample_margin=sample_margin)


@kernel_args("setup.cl", "offset_tris")
class OffsetTrisArgs(KernelArgs):
    tris: cl.Buffer           # setup's RasterTri
    tile_span: cl.Buffer      # setup's tile ranges (empty: dropped, left unwritten)
    count: np.int32
    sample_dx: np.int32       # the sample's offset from the pixel centre, fixed point
    sample_dy: np.int32
    out: cl.Buffer            # (T,) RasterTri as the sample sees them


def offset_setup(ctx: Context, setup: SetupTriangles, sample_offset: tuple[int, int]
                 ) -> SetupTriangles:
    """`setup` (made with a sample_margin covering the offset) as seen from the sample
    that far from each pixel centre: the same tile lists serve it."""
    if sample_offset == (0, 0) or not setup.count:
        return setup
    tris = ctx.scratch("setup.offset_tris", RASTER_TRI_DTYPE.itemsize * setup.count)
    ctx.launch(OffsetTrisArgs(tris=setup.tris, tile_span=setup.tile_span,
                              count=setup.count, sample_dx=sample_offset[0],
                              sample_dy=sample_offset[1], out=tris), setup_options(ctx),
               *ctx.work_range((setup.count,), (SETUP_GROUP_MIN,)))
    return dataclasses.replace(setup, tris=tris)
