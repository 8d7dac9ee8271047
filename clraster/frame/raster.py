"""Raster stage: each non-empty tile's triangles tested at its pixel centres, in
submission order, into a visibility buffer (triangle id, weights, depth) on the device.

`rasterize()` is the rasterizer alone as a public call: clip, setup, bin and raster
of clip-space triangles, read back as Fragments.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from .. import validate
from ..context import Context, KernelArgs, kernel_args
from ..modes import CULL_MODES, SUBPIXEL
from .assemble import SceneBuffers
from .bin import TileBins, bin_on_device, bin_triangles, check_lists
from .clip import ScreenGeometry, screen_geometry
from .clock import StageClock
from .setup import SetupTriangles, offset_setup, run_setup
from .variant import RasterKey, VariantKey

# Every buffer the raster kernel writes, per pixel: id, depth, two weights.
RASTER_BYTES_PER_PIXEL = 4 + 4 + 8
# Work-items of the stamp kernel a compute unit: each takes listed tiles one after
# another until none is left, so a few each keep every unit busy to the end.
STAMP_ITEMS_PER_UNIT = 4
# The most pixel samples of a tile the stamp kernel keeps (its private depth and
# winner arrays, 8 bytes each: 128 KB) when it tests every sample in one pass: any
# count at tiles of 16 and 32, up to 4 samples at 64; past it a pass a sample.
ONE_PASS_TILE_SAMPLES = 16384


@dataclass(frozen=True)
class Fragments:
    """What covers each pixel centre.

    tri_id: (H, W) int32 index of the covering input triangle; -1 where none does.
    bary: (H, W, 2) float32 perspective-correct barycentric weights of vertices 1
        and 2 of that triangle (vertex 0's is 1 - b1 - b2); 0 where empty.
    depth: (H, W) float32 NDC z mapped to [0, 1]; +inf where empty.
    """

    tri_id: np.ndarray
    bary: np.ndarray
    depth: np.ndarray


@dataclass(frozen=True)
class DeviceFragments:
    """The visibility buffer left on the device for the shade stage (Fragments'
    layout, but `bary` undefined where tri_id is -1: read() zeroes it); `rows`: rows
    [first, end) outside which every pixel is empty. `lists`: where the device laid the
    tile lists out, their summary and capacity (TileBins), for bin.check_lists once the
    frame has been waited for; None where they were sized on the host. `bary` and
    `depth` None: a multisampled frame's later plane whose weights and depths the
    raster did not write (rasterize_samples_to_device's first_plane_weights; their ids
    then hold at SampleOutputs' mixed pixels alone)."""

    height: int
    width: int
    tri_id: cl.Buffer
    bary: cl.Buffer | None
    depth: cl.Buffer | None
    rows: tuple[int, int]
    lists: tuple[cl.Buffer, int] | None = None

    def read(self, ctx: Context) -> Fragments:
        h, w = self.height, self.width
        reads = [(self.tri_id, (h, w), np.int32), (self.bary, (h, w, 2), np.float32),
                 (self.depth, (h, w), np.float32)]
        if self.lists is not None:
            reads.append((self.lists[0], (2,), np.int32))
        tri_id, bary, depth, *summary = ctx.read_all(reads)
        if summary:
            check_lists(ctx, summary[0], self.lists[1])
        bary[tri_id < 0] = 0.0  # undefined on the device (not cleared)
        return Fragments(tri_id=tri_id, bary=bary, depth=depth)


# A visibility buffer's (tri_id, depth, bary) buffers.
VisibilityPlane = tuple[cl.Buffer, cl.Buffer, cl.Buffer]


@dataclass(frozen=True)
class SampleOutputs:
    """What a multisampled raster writes over all its planes (frame/msaa.py): the
    planes' whole buffers (plane s at s * stride elements); `mixed`, a byte a pixel
    (mixed_bytes), 1 where the pixel's samples do not all see one input face (or one and
    nothing); and each later plane s's list of the pixels whose sample s is the first of
    theirs to see its face, at (s - 1) * stride in `lists` (int32), their lengths in
    `counts` (int32, zeroed before)."""

    planes: VisibilityPlane
    stride: int
    mixed: cl.Buffer
    lists: cl.Buffer
    counts: cl.Buffer


@dataclass(kw_only=True)
class _RasterArgs(KernelArgs):
    """Both raster kernels take the same arguments."""

    tiles: cl.Buffer           # the non-empty tiles (TileBins.nonempty)
    tile_offsets: cl.Buffer    # TileBins.offsets
    tile_tris: cl.Buffer       # TileBins.tri_index
    bin_summary: cl.Buffer     # (2,) int32 the pairs the lists need, the non-empty tiles
    capacity: np.int32         # the pairs tile_tris holds: more needed, nothing is drawn
    next_tile: cl.Buffer       # int32 0: the stamp kernel's count of tiles taken
    tris: cl.Buffer            # RasterTri from setup
    clip_weights: cl.Buffer    # (P, 3, 3) float32 weights of clipped pieces' vertices
    tiles_x: np.int32
    width: np.int32
    height: np.int32
    features: np.ndarray       # VariantKey.runtime_features (read by an ubershader only)
    out_id: cl.Buffer
    out_depth: cl.Buffer
    out_bary: cl.Buffer
    plane_stride: np.int32     # elements between the output planes (RasterKey.samples)
    # with samples > 1 (SampleOutputs; None otherwise)
    out_mixed: cl.Buffer | None = None
    later_lists: cl.Buffer | None = None
    later_counts: cl.Buffer | None = None
    # the alpha test (RasterKey.cutouts; None otherwise): RasterSurface's buffers
    faces: cl.Buffer | None = None
    face_material: cl.Buffer | None = None
    mat_texture: cl.Buffer | None = None
    materials: cl.Buffer | None = None
    uvs: cl.Buffer | None = None
    texels: cl.Buffer | None = None
    tex_levels: cl.Buffer | None = None
    textures: cl.Buffer | None = None
    vertex_alpha: cl.Buffer | None = None
    # a layer of transparency (RasterKey.peel; None otherwise): per pixel, the layer
    # before's depth and input face, and the opaque surface's depth
    floor_depth: cl.Buffer | None = None
    floor_id: cl.Buffer | None = None
    ceil_depth: cl.Buffer | None = None


@dataclass(frozen=True)
class RasterSurface:
    """What visibility needs from the scene beyond positions: each input face's own cull
    mode (uint8, modes.CULL_MODES or FACE_DROPPED; None: only the key's), for cut-outs
    the tables the alpha test reads (`cutout`: the _RasterArgs fields faces ...
    vertex_alpha, those the key's cut-outs read), and for a layer of transparency its
    floor and ceiling (`peel`: the fields floor_depth, floor_id, ceil_depth)."""

    face_cull: cl.Buffer | None = None
    cutout: dict[str, cl.Buffer] | None = None
    peel: dict[str, cl.Buffer] | None = None


def raster_surface(buffers: SceneBuffers, key: VariantKey, face_cull: str = "face_cull"
                   ) -> RasterSurface | None:
    """Per-mesh culling and the cut-outs' tables of a scene's buffers for the raster
    stage (None: neither); `face_cull`: the faces' cull modes by name (transparency's
    passes name their own)."""
    if not (key.face_cull or key.cutouts):
        return None
    cutout = None
    if key.cutouts:  # the cutoffs, and what the alpha test multiplies
        cutout = alpha_tables(buffers, key) if key.cutout_textures else {
            "face_material": buffers.named("face_mesh"), "materials": buffers.named("materials")}
        if key.cutout_vertex_alpha:
            cutout.update(faces=buffers.named("faces"),
                          vertex_alpha=buffers.named("vertex_alpha"))
    return RasterSurface(face_cull=buffers.named(face_cull) if key.face_cull else None,
                         cutout=cutout)


def alpha_tables(buffers: SceneBuffers, key: VariantKey) -> dict[str, cl.Buffer]:
    """The tables a face's texture alpha is read from at a fragment (the cut-outs' alpha
    test here, transparency's alpha in frame/blend.py), by their kernel names; the
    texels in key's format."""
    named = buffers.named
    return {"faces": named("faces"), "face_material": named("face_mesh"),
            "mat_texture": named("material_texture"), "materials": named("materials"),
            "uvs": named("uv"), "texels": named(key.texels_array), "tex_levels": named("levels"),
            "textures": named("textures")}


@kernel_args("raster.cl", "raster_tiles_stamps")
class StampRasterArgs(_RasterArgs):
    pass


@kernel_args("raster.cl", "raster_tiles")
class PixelRasterArgs(_RasterArgs):
    pass


@kernel_args("raster.cl", "classify_samples")
class ClassifySamplesArgs(KernelArgs):
    plane_ids: cl.Buffer
    plane_stride: np.int32
    samples: np.int32
    n_pixels: np.int32
    out_mixed: cl.Buffer
    later_lists: cl.Buffer
    later_counts: cl.Buffer


@kernel_args("raster.cl", "clear_planes")
class ClearPlanesArgs(KernelArgs):
    ids: cl.Buffer
    depth: cl.Buffer
    mixed: cl.Buffer | None
    n_ids: np.int32    # elements set to -1
    n_depth: np.int32  # elements set to +inf
    n_mixed: np.int32  # words of `mixed` set to 0


# Elements a work-item of clear_planes sets: a run of vector stores on CPUs (the stamp
# kernel's devices), one on GPUs (kernels/raster.cl's CLEAR_CHUNK), in groups of
# CLEAR_GROUP.
CLEAR_CHUNK_STAMPS = 64
CLEAR_GROUP = 64
# Below this many bytes to clear the driver's fills do it: the kernel's launch costs
# the host about 10 us more than two fills' (an empty frame at 480x270: 0.64 against
# 0.63 ms), and a small fill runs while the host prepares setup anyway (its 150-220 us).
CLEAR_BY_KERNEL_BYTES = 4 << 20
# Bytes the flags of mixed pixels (SampleOutputs.mixed) are padded to a multiple of:
# the shading loads a vector's flags at once, the last vector's too.
MIXED_ALIGN = 64


def mixed_bytes(n_pixels: int) -> int:
    """The size of a frame's flags of mixed pixels (SampleOutputs.mixed)."""
    return -(-n_pixels // MIXED_ALIGN) * MIXED_ALIGN


def new_planes(ctx: Context, n_pixels: int, *, weights_internal: bool = False
               ) -> VisibilityPlane:
    """Uncleared buffers for a raster pass's ids, depths and weights: frame buffers, as
    a frame may hand them out. `weights_internal`: the weights in a buffer reused by
    every frame, for a frame that reads them on the device only (render's, whose "bary"
    channel kernels/outputs.cl writes from them: a buffer fewer to make, about 10 us)."""
    return (ctx.frame_buffer(4 * n_pixels), ctx.frame_buffer(4 * n_pixels),
            ctx.scratch("raster.weights", 8 * n_pixels) if weights_internal
            else ctx.frame_buffer(8 * n_pixels))


def clear_planes(ctx: Context, key: RasterKey, n_pixels: int,
                 planes: VisibilityPlane | None = None, plane_stride: int = 0,
                 mixed: cl.Buffer | None = None) -> VisibilityPlane:
    """The buffers a raster pass writes (`planes`, else new frame buffers; with
    key.samples > 1 every sample's, plane s at s * plane_stride elements, and the flags
    of mixed pixels `mixed`), cleared: ids -1, depths +inf and flags 0 (the later
    planes' only where key.sample_weights: else they are read at flagged pixels alone),
    by raster.cl's clear_planes (on a CPU both threads, twice the
    driver's fill) or, for small frames, the driver's fills; the raster kernels visit
    only the tiles that some triangle reaches (the stamp kernel writing every tile's
    empty pixels itself had taken 8-11 ms at 1920x1080). The weights of empty pixels
    are left undefined: every kernel reads them only where tri_id >= 0. Enqueued before
    the frame's setup, the clearing runs while the host prepares it."""
    out_id, out_depth, out_bary = planes if planes is not None else new_planes(ctx, n_pixels)
    # every plane and between, or the first alone
    cleared = plane_stride * (key.samples - 1) + n_pixels if key.sample_weights else n_pixels
    mixed_words = mixed_bytes(n_pixels) // 4 if mixed is not None else 0
    if 4 * (2 * cleared + mixed_words) < CLEAR_BY_KERNEL_BYTES:
        cl.enqueue_fill_buffer(ctx.queue, out_id, np.int32(-1), 0, 4 * cleared)
        cl.enqueue_fill_buffer(ctx.queue, out_depth, np.float32(np.inf), 0, 4 * cleared)
        if mixed is not None:
            cl.enqueue_fill_buffer(ctx.queue, mixed, np.int32(0), 0, 4 * mixed_words)
    else:
        chunk = CLEAR_CHUNK_STAMPS if key.stamps else 1
        ctx.launch(ClearPlanesArgs(ids=out_id, depth=out_depth, mixed=mixed, n_ids=cleared,
                                   n_depth=cleared, n_mixed=mixed_words), key.build_options,
                   *ctx.work_range((-(-cleared // chunk),), (CLEAR_GROUP,)))
    return out_id, out_depth, out_bary


def run_raster(ctx: Context, setup: SetupTriangles, bins: TileBins, clip_weights: np.ndarray,
               key: RasterKey, height: int, width: int, clock: StageClock,
               planes: VisibilityPlane, *,
               features: np.ndarray | None = None,
               cutout: dict[str, cl.Buffer] | None = None,
               peel: dict[str, cl.Buffer] | None = None,
               samples: SampleOutputs | None = None,
               rows: tuple[int, int] | None = None) -> DeviceFragments:
    """The visibility buffer of the binned triangles, by the kernel key.stamp_lanes
    names: one work-item per tile walking each triangle's own stamps (on CPU devices,
    where it visits far fewer pixels, a stamp's at once), or one work-item per pixel
    (on GPUs). Both give identical results. `planes`: the buffers to write, cleared
    (clear_planes; one sample's of a multisampled frame; with key.samples > 1 every
    sample's, `samples.planes`, with its flags and lists; cleared). The result names
    the first plane.
    `rows`:
    rows outside which no triangle covers a pixel (ScreenGeometry.pixel_rows), for lists
    laid out on the device, whose non-empty tiles the host does not know.
    """
    out_id, out_depth, out_bary = planes
    serial_tiles = key.stamps
    host_lists = isinstance(bins.nonempty, np.ndarray)
    if host_lists:
        listed, lists, rows = bins.nonempty.size, None, (0, 0)
        if listed:  # the rows from the first non-empty tile's to the last's (sorted)
            first, last = bins.nonempty[[0, -1]] // bins.tiles_x
            rows = (int(first) * key.tile_size, min(height, (int(last) + 1) * key.tile_size))
    else:  # the kernels read how many tiles are listed; launched for them all
        listed, lists, rows = bins.tiles_x * bins.tiles_y, (bins.summary, bins.capacity), \
            rows or (0, height)
    if listed:
        pairs = int(bins.offsets[-1]) if host_lists else bins.capacity
        record = StampRasterArgs if serial_tiles else PixelRasterArgs
        args = record(
            tiles=ctx.upload(bins.nonempty) if host_lists else bins.nonempty,
            tile_offsets=ctx.upload(bins.offsets) if host_lists else bins.offsets,
            tile_tris=ctx.upload(bins.tri_index) if isinstance(bins.tri_index, np.ndarray)
            else bins.tri_index,
            bin_summary=ctx.upload(np.array([pairs, listed], np.int32)) if host_lists
            else bins.summary, capacity=pairs,
            next_tile=ctx.upload(np.zeros(1, np.int32), writable=True),
            tris=setup.tris,
            # read only for clipped pieces (none: the placeholder)
            clip_weights=ctx.upload(clip_weights.reshape(-1)) if clip_weights.size else None,
            tiles_x=bins.tiles_x, width=width, height=height,
            features=features if features is not None else np.zeros(8, np.int32),
            out_id=out_id, out_depth=out_depth, out_bary=out_bary,
            plane_stride=samples.stride if samples else 0,
            **(dict(out_mixed=samples.mixed, later_lists=samples.lists,
                    later_counts=samples.counts) if samples else {}),
            **(cutout or {}),
            **(peel or {}))
        if serial_tiles:
            items = min(listed, STAMP_ITEMS_PER_UNIT * ctx.device.max_compute_units)
            event = ctx.launch(args, key.build_options, (items,), (1,))
        else:
            group = min(key.tile_size, 16)
            per_tile = (key.tile_size // group) ** 2
            event = ctx.launch(args, key.build_options,
                               (group * per_tile * listed, group), (group, group))
        clock.kernel("raster", event)
    return DeviceFragments(height=height, width=width, tri_id=out_id, bary=out_bary,
                           depth=out_depth, rows=rows, lists=lists)


def rasterize_to_device(ctx: Context, clip: np.ndarray, faces: np.ndarray, height: int,
                        width: int, key: RasterKey, clock: StageClock, *,
                        features: np.ndarray | None = None,
                        faces_buffer: cl.Buffer | None = None,
                        host_binning: bool = False,
                        surface: RasterSurface | None = None,
                        screen: ScreenGeometry | None = None,
                        sample_offset: tuple[int, int] = (0, 0),
                        planes: VisibilityPlane | None = None, cleared: bool = False,
                        lists_on_device: bool = False) -> DeviceFragments:
    """Clip, setup, bin and raster (arguments already checked), each timed on `clock`.
    `host_binning`: bin in numpy (bin.bin_triangles, the reference) instead of on the
    device; the visibility buffer is the same. `surface`: per-face culling and
    cut-outs (RasterSurface). `screen`: the clip stage's result already made on the
    device (vertex.project_on_device; then `clip` is unused). `sample_offset`: the
    sample of each pixel rasterized, in fixed point from its centre (run_setup), and
    `planes` the buffers it goes to (frame/msaa.py; `cleared`: they are cleared already,
    clear_planes' work enqueued before). `lists_on_device`: the tile lists
    laid out on the device, with no wait for the host (bin_on_device): the caller then
    owes bin.check_lists on the result's `lists` once it has waited for the frame."""
    return rasterize_samples_to_device(
        ctx, clip, faces, height, width, key, clock, [sample_offset], [planes],
        features=features, faces_buffer=faces_buffer, host_binning=host_binning,
        surface=surface, screen=screen, cleared=cleared, lists_on_device=lists_on_device)[0]


def rasterize_samples_to_device(ctx: Context, clip: np.ndarray, faces: np.ndarray,
                                height: int, width: int, key: RasterKey, clock: StageClock,
                                offsets: list[tuple[int, int]],
                                planes: list[VisibilityPlane | None], *,
                                features: np.ndarray | None = None,
                                faces_buffer: cl.Buffer | None = None,
                                host_binning: bool = False,
                                surface: RasterSurface | None = None,
                                screen: ScreenGeometry | None = None,
                                shared: SampleOutputs | None = None,
                                cleared: bool = False, lists_on_device: bool = False,
                                first_plane_weights: bool = False
                                ) -> list[DeviceFragments]:
    """rasterize_to_device at each of `offsets` (fixed point, multisampling's samples)
    into `planes`, with one clip, setup and bin for all. One offset: setup moves the
    triangles itself. Several: setup grows the bounds and tile tests by the largest;
    where `shared` gives the buffers over all planes (SampleOutputs; `offsets` then the
    standard positions of their count) and the stamp kernel runs, it tests every sample
    in one pass (RasterKey.samples, up to ONE_PASS_TILE_SAMPLES a tile), else each
    sample's raster reads setup's triangles as that sample sees them
    (setup.offset_setup), and with `shared` classify_samples then writes its flags and
    lists.
    Either way the planes are those of a whole pass a sample
    (tests/test_frame_msaa.py checks it bit for bit); `host_binning` with one only, as
    `lists_on_device` (rasterize_to_device). `first_plane_weights`: the one pass may
    leave the later planes' weights and depths unwritten (their DeviceFragments' bary
    and depth None; a multisampled frame's shading solves the weights where it needs
    them and reads only their ids). `cleared`: rasterize_to_device's."""
    single = len(offsets) == 1
    if (host_binning or lists_on_device) and not single:
        raise ValueError("host_binning, lists_on_device: one sample a pass")
    surface = surface or RasterSurface()
    n_pixels = height * width
    one_pass = (shared is not None and not single and key.stamps
                and key.tile_size ** 2 * len(offsets) <= ONE_PASS_TILE_SAMPLES)
    if one_pass:  # every sample in one pass over the planes' whole buffers
        pass_key = dataclasses.replace(key, samples=len(offsets),
                                       sample_weights=not first_plane_weights)
        clear_planes(ctx, pass_key, n_pixels, shared.planes, shared.stride, shared.mixed)
    else:
        planes = [plane if cleared else clear_planes(ctx, key, n_pixels, plane)
                  for plane in planes]
    geo = screen if screen is not None else screen_geometry(clip, faces, height, width)
    clock.lap("clip")
    setup = run_setup(ctx, geo, key, width, height, faces_buffer, surface.face_cull,
                      offsets[0] if single else (0, 0),
                      0 if single else max(max(abs(dx), abs(dy)) for dx, dy in offsets),
                      read_counts=not lists_on_device, clock=clock)
    clock.lap("setup")
    if host_binning:
        bins = bin_triangles(setup.bbox(ctx), geo, key, height, width)
    else:
        bins = bin_on_device(ctx, setup, key, height, width, clock)
    clock.lap("bin")
    if one_pass:
        first = run_raster(ctx, setup, bins, geo.clip_weights, pass_key, height, width, clock,
                           shared.planes, features=features, cutout=surface.cutout,
                           samples=shared)
        frags = [dataclasses.replace(first, tri_id=plane[0], depth=plane[1], bary=plane[2])
                 for plane in planes]
    else:
        frags = [run_raster(ctx, setup if single else offset_setup(ctx, setup, offset),
                            bins, geo.clip_weights, key, height, width, clock, plane,
                            features=features, cutout=surface.cutout, peel=surface.peel,
                            rows=geo.pixel_rows(height) if lists_on_device else None)
                 for offset, plane in zip(offsets, planes)]
        if shared is not None and not single:
            clock.kernel("raster", ctx.launch(ClassifySamplesArgs(
                plane_ids=shared.planes[0], plane_stride=shared.stride, samples=len(offsets),
                n_pixels=n_pixels, out_mixed=shared.mixed, later_lists=shared.lists,
                later_counts=shared.counts), key.build_options,
                *ctx.work_range((n_pixels,))))
    clock.lap("raster")
    if first_plane_weights:  # a pass a sample wrote them all: treated alike all the same
        frags[1:] = [dataclasses.replace(f, bary=None, depth=None) for f in frags[1:]]
    return frags


def check_geometry(clip: object, faces: object) -> tuple[np.ndarray, np.ndarray]:
    """clip (N, 4) finite floats and faces (M, 3) indices into it, as float32 / int32."""
    clip = validate.float_array("clip", clip, (None, 4))
    faces = validate.index_array("faces", faces, (None, 3), clip.shape[0])
    return clip, faces


def rasterize(ctx: Context, clip: object, faces: object, resolution: tuple[int, int], *,
              tile_size: int = validate.DEFAULT_TILE_SIZE, cull: str = "none",
              sample_offset: tuple[float, float] = (0.0, 0.0)) -> Fragments:
    """Rasterize clip-space triangles (OpenGL conventions) into a visibility buffer.

    clip: (N, 4) float32 clip-space positions, x, y, z in [-w, w] inside the view.
    faces: (M, 3) int32 vertex indices; counter-clockwise in NDC is front-facing.
    resolution: (H, W); image row 0 is the top, pixel centres at (x + 0.5, y + 0.5).
    cull: "none", "back" or "front".
    sample_offset: (dx, dy) in pixels, x right and y down: test the points that far
        from each pixel centre instead (multisampling's sample positions, jitter), each
        a multiple of 1/256 pixel (the raster's fixed point: exact) within [-1/2, 1/2].
    """
    return _rasterized(ctx, clip, faces, resolution, tile_size, cull,
                       fixed_offset(sample_offset)).read(ctx)


def fixed_offset(sample_offset: object) -> tuple[int, int]:
    """A sample offset in pixels as fixed-point steps, checked."""
    try:
        dx, dy = (float(v) for v in sample_offset)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise TypeError(f"sample_offset: expected (dx, dy) in pixels, got "
                        f"{sample_offset!r}") from None
    steps = []
    for v in (dx, dy):
        step = v * SUBPIXEL
        if not abs(v) <= 0.5 or step != round(step):
            raise ValueError(f"sample_offset: {sample_offset!r}: each must be a multiple of "
                             f"1/{SUBPIXEL} pixel within [-1/2, 1/2]")
        steps.append(int(step))
    return steps[0], steps[1]


def rasterize_ids(ctx: Context, clip: object, faces: object, resolution: tuple[int, int], *,
                  tile_size: int = validate.DEFAULT_TILE_SIZE, cull: str = "none"
                  ) -> np.ndarray:
    """rasterize()'s tri_id alone (H, W) int32, the only buffer read back (clraster.torch
    makes the rest itself)."""
    frags = _rasterized(ctx, clip, faces, resolution, tile_size, cull)
    return ctx.read(frags.tri_id, (frags.height, frags.width), np.int32)


def _rasterized(ctx: Context, clip: object, faces: object, resolution: tuple[int, int],
                tile_size: int, cull: str, sample_offset: tuple[int, int] = (0, 0)
                ) -> DeviceFragments:
    clip, faces = check_geometry(clip, faces)
    height, width = validate.resolution(resolution)
    key = RasterKey(tile_size=validate.tile_size(tile_size),
                    cull=validate.choice("cull", cull, CULL_MODES),
                    stamp_lanes=ctx.policy.stamp_lanes)
    return rasterize_to_device(ctx, clip, faces, height, width, key, StageClock(),
                               sample_offset=sample_offset)
