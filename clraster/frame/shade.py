"""Shade stage: per-face (flat) or per-vertex (Gouraud) lighting records, then one pass
over the visibility buffer: interpolation, texture coordinates and their derivatives,
texture lookups, per-pixel lighting (Phong), into a float4 colour per sample."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from .assemble import SceneBuffers
from .clock import StageClock
from .raster import DeviceFragments
from .variant import VariantKey
from .vertex import VertexOutput

# Pixels per work-group of the vector shading kernel (32 work-items of 16 lanes), and
# work-items (pixels) per group of the scalar one on a CPU: measured best on PoCL.
SHADE_GROUP_PIXELS = 512
SCALAR_SHADE_GROUP = 256


@kernel_args("shade.cl", "light_points")
class LightPointsArgs(KernelArgs):
    positions: cl.Buffer       # (K, 3) float32 points to light
    normals: cl.Buffer         # (K, 3) float32 unit normals
    material_index: cl.Buffer  # (K,) int32
    colors: cl.Buffer | None = None  # (K, 3) float32 vertex (or face) colours
    materials: cl.Buffer       # float8 per material (modes.MATERIAL_FIELDS)
    lights: cl.Buffer          # vertex.light_rows
    eye: np.ndarray            # float4
    count: np.int32
    stride: np.int32           # records per point in `out` (2 with both sides lit)
    offset: np.int32           # which of them this launch writes
    normal_sign: np.float32    # +1 front side, -1 back side
    orient: np.int32           # turn normals towards the eye (flat shading)
    features: np.ndarray
    out: cl.Buffer             # key.lit_floats floats per record


@kernel_args("shade.cl", "shade_pixels")
class ShadePixelsArgs(KernelArgs):
    tri_id: cl.Buffer
    bary: cl.Buffer
    faces: cl.Buffer
    positions: cl.Buffer | None = None  # (N, 4) float32 world space, w unused (Gouraud, Phong)
    normals: cl.Buffer | None = None    # (N, 4) float32, w unused (Gouraud, Phong)
    lit: cl.Buffer | None = None        # lighting records (flat, Gouraud)
    face_material: cl.Buffer
    colors: cl.Buffer | None = None     # (N, 3) float32 vertex colours (Phong)
    materials: cl.Buffer
    lights: cl.Buffer
    eye: np.ndarray
    background: np.ndarray
    width: np.int32
    n_pixels: np.int32         # pixels below this index are shaded (the span's end)
    first_pixel: np.int32 = np.int32(0)  # the span's start, a multiple of the vector width
    # texturing; None (the placeholder) without a texture
    texels: cl.Buffer | None = None
    tex_levels: cl.Buffer | None = None
    textures: cl.Buffer | None = None
    mat_texture: cl.Buffer | None = None  # an ubershader reads it: rows of -1 mean untextured
    mat_sampling: cl.Buffer | None = None
    uvs: cl.Buffer | None = None
    obj_positions: cl.Buffer | None = None
    obj_normals: cl.Buffer | None = None
    clip: cl.Buffer | None = None       # (N, 4) float32 clip space, for weight derivatives
    mappings: cl.Buffer | None = None
    mapping_kinds: cl.Buffer | None = None
    ndc_per_pixel: np.ndarray
    features: np.ndarray
    # normal maps and emission (None: the placeholder)
    tangents: cl.Buffer | None = None      # (N, 4) float32 tangent xyz, handedness w
    mat_maps: cl.Buffer | None = None      # (K, 4) int32 normal map, emissive texture (-1)
    mat_emission: cl.Buffer | None = None  # (K, 4) float32 emissive rgb, normal_scale
    # interpolation over whole polygons (the scalar kernel; None otherwise)
    face_polygon: cl.Buffer | None = None
    polygon_offsets: cl.Buffer | None = None
    polygon_corners: cl.Buffer | None = None
    # the pixels to shade (PIXEL_LIST; None: every one)
    pixel_list: cl.Buffer | None = None
    n_listed: np.int32 = np.int32(0)
    # multisampling's planes, to shade at the centroid (CENTROID_OF; None otherwise)
    plane_ids: cl.Buffer | None = None
    plane_stride: np.int32 = np.int32(0)
    plane_sample: np.int32 = np.int32(0)
    mixed_flags: cl.Buffer | None = None   # plane 0's: SampleOutputs.mixed
    out: cl.Buffer


@dataclass(frozen=True)
class SamplePlaneIds:
    """Multisampling's planes as the shading of one of them reads them: every plane's
    triangle ids (plane s at s * stride), how many planes, and which is shaded. Its
    pixels are shaded at the centroid of the samples their triangle covers (the centre
    where it covers all), not at the plane's own sample, their colours weighted by
    those samples' share of the pixel's. `mixed`: plane 0's, SampleOutputs.mixed (it
    reads the later planes at those pixels alone); the later planes shade the pixels
    listed for them (frame/msaa.py)."""

    ids: cl.Buffer
    stride: int
    samples: int
    sample: int
    mixed: cl.Buffer | None = None

    def args(self) -> dict:
        return dict(plane_ids=self.ids, plane_stride=self.stride,
                    plane_sample=self.sample, mixed_flags=self.mixed)

    def options(self, frags: DeviceFragments) -> tuple[str, ...]:
        """The build options for shading plane `frags` (its weights solved where the
        raster did not write them)."""
        return (f"-DCENTROID_OF={self.samples}",) + (
            ("-DCENTROID_SOLVED",) if frags.bary is None else ())


@kernel_args("shade.cl", "shade_pixels_vec")
class ShadePixelsVecArgs(ShadePixelsArgs):
    """shade_pixels' arguments, for its VW-pixels-per-work-item form."""


def _light_records(ctx: Context, buffers: SceneBuffers, key: VariantKey,
                   vertex: VertexOutput, lights: cl.Buffer, clock: StageClock
                   ) -> cl.Buffer | None:
    """Flat shading lights each face at its centroid, on the side the eye sees (only
    that side can be visible); Gouraud lights each vertex on each lit side."""
    flat, named = buffers.arrays.flat, buffers.named
    f32 = np.float32
    common = dict(materials=named("materials"), lights=lights,
                  eye=vertex.eye, features=key.runtime_features)
    options = key.shade_options
    if key.shading == "flat":
        n = len(flat.faces)
        out = ctx.buffer(4 * key.lit_floats * n)
        if n:
            clock.kernel("shade", ctx.launch(LightPointsArgs(
                positions=named("face_centroids"),
                normals=named("face_normals"),
                material_index=named("face_mesh"),
                colors=_colors(buffers, key, "face_colors"), count=n,
                stride=1, offset=0, normal_sign=f32(1.0), orient=1,
                out=out, **common), options, *ctx.work_range((n,))))
        return out
    if key.shading != "gouraud":
        return None
    n = len(flat.positions)
    both = key.lit_sides == 3
    out = ctx.buffer(4 * key.lit_floats * (2 if both else 1) * n)
    for side, sign in ((1, 1.0), (2, -1.0)):
        if n and key.lit_sides & side:
            clock.kernel("shade", ctx.launch(LightPointsArgs(
                positions=named("positions_f32"),
                normals=named("normals_f32"),
                material_index=named("vertex_mesh"),
                colors=_colors(buffers, key, "colors"), count=n,
                stride=2 if both else 1, offset=side - 1 if both else 0,
                normal_sign=f32(sign), orient=0, out=out, **common), options,
                *ctx.work_range((n,))))
    return out


def _colors(buffers: SceneBuffers, key: VariantKey, name: str) -> cl.Buffer | None:
    """Vertex colours ("colors") or flat shading's face colours ("face_colors") as
    float32 on the device; white for an ubershader's scene without any."""
    flat = buffers.arrays.flat
    values = getattr(flat, name)
    if values is None and key.ubershader:
        count = len(flat.faces) if name == "face_colors" else len(flat.positions)
        values = np.ones((count, 3))
    if values is None:
        return None
    return buffers.device(f"{name}_f32", lambda: values.astype(np.float32))


def _texturing(ctx: Context, buffers: SceneBuffers, key: VariantKey,
               vertex: VertexOutput) -> dict[str, cl.Buffer | None]:
    """The texturing arguments of shade_pixels (empty: all placeholders)."""
    arrays, named = buffers.arrays, buffers.named
    # emissive rgb, and the normal maps' scale in w
    emission = {"mat_emission": named("material_emission")} \
        if key.emission or key.normal_maps or key.ubershader else {}
    if not key.textured:
        if not key.ubershader:
            return emission
        # An ubershader's texture code runs only for materials these tables mark.
        return {"mat_texture": buffers.device("no_texture", lambda: np.tile(
            np.array([-1, 0, -1, 0], np.int32), (len(arrays.materials), 1))),
                "mat_maps": buffers.device("no_maps", lambda: np.full(
                    (len(arrays.materials), 4), -1, np.int32)), **emission}
    pixel_mapped = arrays.obj_positions is not None
    return dict(
        mat_maps=named("material_maps"),
        tangents=named("tangents_f32x4") if key.normal_maps else None, **emission,
        texels=named(key.texels_array), tex_levels=named("levels"), textures=named("textures"),
        mat_texture=named("material_texture"), mat_sampling=named("material_sampling"),
        uvs=named("uv"), obj_positions=named("obj_positions") if pixel_mapped else None,
        obj_normals=named("obj_normals") if pixel_mapped else None,
        clip=vertex.clip_buffer(ctx), mappings=ctx.upload(vertex.mappings),
        mapping_kinds=named("mapping_kinds"))


def shade_inputs(ctx: Context, scene_background: tuple[float, ...], buffers: SceneBuffers,
                 key: VariantKey, vertex: VertexOutput, clock: StageClock) -> dict:
    """What every shading launch of a frame reads besides its visibility buffer: the
    scene's tables, the lights and their per-face or per-vertex records (kernels of
    their own, charged to "shade"), the texturing tables; made once a frame, however
    many planes (multisampling's samples, transparency's layers) it shades."""
    named = buffers.named
    lights = ctx.upload(vertex.lights)
    smooth = key.shading != "flat"
    inputs = dict(
        faces=named("faces"),
        positions=named("positions_f32x4") if smooth else None,
        normals=named("normals_f32x4") if smooth else None,
        lit=_light_records(ctx, buffers, key, vertex, lights, clock),
        face_material=named("face_mesh"),
        colors=_colors(buffers, key, "colors") if key.shading == "phong" else None,
        materials=named("materials"), lights=lights, eye=vertex.eye,
        background=np.array(scene_background, np.float32),
        features=key.runtime_features)
    inputs.update(_texturing(ctx, buffers, key, vertex))
    if key.polygon_weights:
        inputs.update(face_polygon=named("face_polygon"),
                      polygon_offsets=named("polygon_offsets"),
                      polygon_corners=named("polygon_corners"))
    if key.polygon_weights or key.msaa > 1:  # SamplePlaneIds' moves need derivatives
        inputs.update(clip=vertex.clip_buffer(ctx))
    return inputs


def run_shade(ctx: Context, inputs: dict, frags: DeviceFragments, key: VariantKey,
              clock: StageClock, out: cl.Buffer | None = None, *,
              shaded_only: bool = False,
              pixels: tuple[cl.Buffer, int] | None = None,
              centroid: SamplePlaneIds | None = None) -> cl.Buffer:
    """Shade the visibility buffer into `out` (None: a new buffer) with the frame's
    `inputs` (shade_inputs); returns the colour buffer (float4 per sample), its kernels
    still running (their times charged to "shade" on `clock`). `shaded_only`: write the
    covered samples alone, the rest of `out` left as it was (transparency's layers);
    `pixels`: (list, count) shade only those pixels, all covered, and write them alone,
    key.vector_width of them a work-item (multisampling's later planes); `centroid`:
    the multisampled frame's planes, `frags` one of them, shaded at each pixel's
    centroid of its triangle's samples."""
    n_pixels = frags.height * frags.width
    out = out if out is not None else ctx.frame_buffer(16 * n_pixels)
    if centroid is not None:
        inputs = dict(inputs, **centroid.args())
    extra = centroid.options(frags) if centroid is not None else ()
    if pixels is not None:
        return _shade_listed(ctx, inputs, frags, key, clock, out, *pixels, extra)
    options = key.shade_options + (("-DSHADED_ONLY",) if shaded_only else ()) + extra
    # Only the rows that tiles with triangles span are shaded (from a multiple of the
    # vector width); the rest is the background, filled.
    step = key.vector_width
    start = frags.rows[0] * frags.width // step * step
    end = frags.rows[1] * frags.width
    for first, last in ((0, start), (max(start, end), n_pixels)):
        if last > first and not shaded_only:
            cl.enqueue_fill_buffer(ctx.queue, out, inputs["background"], 16 * first,
                                   16 * (last - first))
    if end <= start:
        return out
    _launch_shade(ctx, _shade_args(inputs, frags, end, out), key, options, start, end,
                  clock)
    return out


def _shade_args(inputs: dict, frags: DeviceFragments, n_pixels: int, out: cl.Buffer
                ) -> dict:
    return dict(inputs, tri_id=frags.tri_id, bary=frags.bary, width=frags.width,
                n_pixels=n_pixels,
                ndc_per_pixel=np.array([2.0 / frags.width, -2.0 / frags.height], np.float32),
                out=out)


def _shade_listed(ctx: Context, inputs: dict, frags: DeviceFragments, key: VariantKey,
                  clock: StageClock, out: cl.Buffer, pixel_list: cl.Buffer, count: int,
                  extra: tuple[str, ...]) -> cl.Buffer:
    """run_shade of the `count` pixels of `pixel_list` alone (`extra` build options)."""
    if count:
        args = dict(_shade_args(inputs, frags, frags.height * frags.width, out),
                    pixel_list=pixel_list, n_listed=count)
        _launch_shade(ctx, args, key, key.shade_options + ("-DPIXEL_LIST",) + extra, 0,
                      -(-count // key.vector_width) * key.vector_width, clock)
    return out


def _launch_shade(ctx: Context, args: dict, key: VariantKey, options: tuple[str, ...],
                  start: int, end: int, clock: StageClock) -> None:
    """The shading kernel over pixels [start, end) (start a multiple of the vector
    width): vector_width pixels a work-item where it is above 1."""
    step = key.vector_width
    args = dict(args, first_pixel=start)
    if key.vector_width > 1:
        # Work-groups of SHADE_GROUP_PIXELS pixels: left to itself PoCL makes groups so
        # small that their scheduling costs as much as the shading of a small frame
        # (textured spot at 480x270: 3.3 -> 1.8 ms; at 1920x1080: 23 -> 19 ms).
        event = ctx.launch(ShadePixelsVecArgs(**args), options, *ctx.work_range(
            (-(-(end - start) // step),), (SHADE_GROUP_PIXELS // step,)))
    elif ctx.device.type & cl.device_type.CPU:  # the same for the scalar kernel: 5-15 %
        event = ctx.launch(ShadePixelsArgs(**args), options,
                           *ctx.work_range((end - start,), (SCALAR_SHADE_GROUP,)))
    else:  # a GPU driver sizes its own groups
        event = ctx.launch(ShadePixelsArgs(**args), options, (end - start,))
    clock.kernel("shade", event)
