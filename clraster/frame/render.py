"""render(): a Scene through every stage, in run order; this module only composes them.

  assemble (scene -> FrameArrays, cached on the device)  ->  vertex (clip space, camera)
  ->  clip, setup, bin, raster (visibility buffer; a plane per sample with msaa)
  ->  shade (colour per sample; msaa: once per pixel per triangle, then resolved)
  ->  transparency (materials of alpha_mode "blend": layers peeled, shaded, laid over)
  ->  antialias (aa="analytic" only)  ->  resolve (supersampling, read-back)  ->  Frame
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import validate
from ..context import Context
from ..io import write_frame
from ..modes import DEFAULT_OUTPUTS, MAX_POLYGON_CORNERS, OUTPUTS, POLYGON_INTERPOLATIONS
from ..options import RenderOptions
from ..scene.model import Camera, Scene
from .antialias import run_antialias
from .assemble import scene_buffers
from .bin import ListsTooShort
from .blend import dropped_layers, run_transparency
from .clip import screen_geometry
from .clock import StageClock
from .msaa import rasterize_samples, run_msaa_shade
from .raster import (
    RASTER_BYTES_PER_PIXEL,
    clear_planes,
    new_planes,
    raster_surface,
    rasterize_samples_to_device,
    rasterize_to_device,
)
from .resolve import CHANNELS, channel_bytes, channel_shape, run_resolve
from .shade import run_shade, shade_inputs
from .variant import VariantKey, variant_for, warn_unshown_maps
from .vertex import VertexOutput, project_on_device, run_vertex

# Device bytes per sample beyond the visibility buffer: the shaded colour.
COLOR_BYTES_PER_PIXEL = 16


class _Channels:
    """Each channel of `self.outputs` also as an attribute (`frame.normal`), None when
    it was not asked for."""

    outputs: dict[str, np.ndarray]

    def __getattr__(self, name: str) -> np.ndarray | None:
        if name in OUTPUTS:
            return self.outputs.get(name)
        raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")


@dataclass(frozen=True)
class Frame(_Channels):
    """A rendered frame: its output channels (render's `outputs`).

    outputs: each channel asked for by name (modes.OUTPUTS), (H, W) or (H, W, C):
        "color" (H, W, 4) float32 linear RGB with alpha (coverage), premultiplied;
        "depth" (H, W) float32 NDC depth in [0, 1], +inf where empty;
        "tri_id" (H, W) int32 index into the scene's triangles (meshes in order), -1
        empty; "mesh_id" (H, W) int32 index into scene.meshes, -1 empty;
        "normal" (H, W, 3) float32 world-space unit shading normal, turned to the side
        the camera sees, 0 where empty; "position" (H, W, 3) float32 world space, 0
        where empty; "uv" (H, W, 2) float32 the texture coordinates the shader used
        (after mappings; an untextured mesh's own, or 0); "bary" (H, W, 2) float32 the
        weights of the triangle's vertices 1 and 2 the shading used, 0 where empty;
        "view_depth" (H, W) float32 distance in front of the camera along its view
        axis, +inf where empty. With spp > 1 colour is the pixel's mean; every other
        channel is that of the sample nearest the pixel centre.
    Each channel is also an attribute: frame.color, frame.depth, frame.normal ... (None
    when not asked).
    variant: the VariantKey the kernels were built for.
    timings: seconds per stage of this frame.
    builds: the kernel programs this frame had to build (none when the context had
        them already); each says how long it took and where it came from.
    scene_cached: the scene's arrays and device buffers were reused from an earlier
        frame (only camera-dependent data travelled).
    dropped_layers: the samples (pixels, without spp) with more transparent surfaces
        than render's `layers`: their farthest ones were left out (frame/blend.py).
    """

    outputs: dict[str, np.ndarray]
    variant: VariantKey
    timings: dict[str, float] = field(default_factory=dict)
    builds: tuple = ()
    scene_cached: bool = False
    dropped_layers: int = 0

    def write(self, path: str | Path, picture: str = "color") -> None:
        """`.exr`: every channel, float (see io.write_frame for the channel names).
        `.png`: 8-bit, the channel named by `picture`: "color" (sRGB with alpha),
        "normal" (a normal map: n / 2 + 0.5) or "uv" (u, v as red and green)."""
        write_frame(path, self.outputs, picture)

    def _repr_png_(self) -> bytes:
        """Jupyter shows a frame as its picture: colour, else the first channel that
        has one (view/pictures.py)."""
        from ..view import pictures

        return pictures.encoded(pictures.picture(self.outputs, _shown(self.outputs)))


def check_memory(ctx: Context, height: int, width: int, spp: int,
                 outputs: tuple[str, ...] = DEFAULT_OUTPUTS, msaa: int = 1,
                 layers: int = 0, aa: str = "none") -> None:
    """Refuse, with the estimate, a frame whose buffers the device cannot hold
    (`layers`: transparency's, 0 without it; `aa`: "analytic" lists as many changed
    samples as there are, at most, frame/antialias.py)."""
    samples = height * width * spp * msaa
    # with msaa, the planes' shaded colours and which samples shade (4 bytes each)
    need = samples * (RASTER_BYTES_PER_PIXEL + COLOR_BYTES_PER_PIXEL + 4 * (msaa > 1))
    if spp > 1 or msaa > 1 or set(outputs) - set(DEFAULT_OUTPUTS):
        need += height * width * (channel_bytes(outputs) + COLOR_BYTES_PER_PIXEL)
    # transparency: a visibility plane a layer and one more, a colour plane a layer
    need += height * width * spp * ((layers + 1) * RASTER_BYTES_PER_PIXEL
                                    + layers * COLOR_BYTES_PER_PIXEL)
    if aa == "analytic":  # each changed sample's index and value
        need += samples * (4 + COLOR_BYTES_PER_PIXEL)
    largest = samples * COLOR_BYTES_PER_PIXEL * max(1, layers)
    limit = ctx.device.global_mem_size
    if need > 0.8 * limit or largest > ctx.device.max_mem_alloc_size:
        raise MemoryError(
            f"resolution/spp/msaa/layers: {height}x{width} at {spp} spp, msaa {msaa} and "
            f"{layers} transparent layers needs about {need / 2**30:.2f} GiB "
            f"of device memory (largest buffer {largest / 2**30:.2f} GiB); the device has "
            f"{limit / 2**30:.2f} GiB, at most {ctx.device.max_mem_alloc_size / 2**30:.2f} "
            f"GiB per buffer")


def render(ctx: Context, scene: Scene, options: RenderOptions | None = None, *,
           resolution: tuple[int, int] = (512, 512), **overrides: Any) -> Frame:
    """Render `scene` at resolution (H, W) with `options`, a clraster.RenderOptions
    (default: its defaults; it documents every option), any of whose fields may also
    be given by name: render(ctx, scene, shading="gouraud", spp=4). Only the channels
    of options.outputs are computed: without "color" nothing is lit or shaded.
    """
    job = _job(ctx, scene, resolution, RenderOptions.of(options, "render", **overrides))
    warn_unshown_maps(scene, options=job.options)
    return _render_view(ctx, scene, job)


@dataclass(frozen=True)
class Batch(_Channels):
    """Many views of one scene: `outputs` maps each channel to its views stacked,
    (N, H, W) or (N, H, W, C); `frames` holds a Frame per view whose arrays are views
    into those stacks."""

    outputs: dict[str, np.ndarray]
    frames: tuple[Frame, ...]

    def _repr_png_(self) -> bytes:
        """Jupyter shows a batch as a grid of its views' pictures."""
        from ..view import pictures

        channel = _shown(self.outputs)
        return pictures.encoded(pictures.grid([pictures.picture(f.outputs, channel)
                                               for f in self.frames]))


def _shown(outputs: dict[str, np.ndarray]) -> str:
    """The channel a picture of these outputs shows: colour, else the first with one."""
    from ..view.pictures import CHANNELS

    shown = [c for c in CHANNELS if c in outputs]
    if not shown:
        raise ValueError(f"no channel of {', '.join(outputs)} has a picture (any of "
                         f"{', '.join(CHANNELS)})")
    return shown[0]


def render_batch(ctx: Context, scene: Scene, cameras: object,
                 options: RenderOptions | None = None, *,
                 resolution: tuple[int, int] = (512, 512), **overrides: Any) -> Batch:
    """Render `scene` from each of `cameras` (a sequence of Camera), with render()'s
    options. The scene is checked, specialized and uploaded once; per view only the
    camera's data travels. The images equal those of one render() call per camera."""
    if isinstance(cameras, Camera):
        cameras = (cameras,)
    try:
        cameras = tuple(cameras)  # type: ignore[arg-type]
    except TypeError:
        raise TypeError(f"cameras: expected a sequence of clraster.Camera, got "
                        f"{type(cameras).__name__}") from None
    if not cameras or not all(isinstance(c, Camera) for c in cameras):
        raise TypeError("cameras: expected a non-empty sequence of clraster.Camera")
    job = _job(ctx, scene, resolution, RenderOptions.of(options, "render_batch", **overrides))
    warn_unshown_maps(scene, options=job.options)
    # Each view is copied straight into its slice of the stacks, so its device buffers
    # are free (and reused, already faulted in) for the next view; the stacks are
    # recycled memory too, reused by a later batch once this one is let go.
    stacks = {name: ctx.host_array((len(cameras), *channel_shape(name, job.height, job.width)),
                                   CHANNELS[name][1]) for name in job.key.outputs}
    frames = tuple(_render_view(ctx, dataclasses.replace(scene, camera=camera), job,
                                into={name: stack[i] for name, stack in stacks.items()})
                   for i, camera in enumerate(cameras))
    return Batch(outputs=stacks, frames=frames)


@dataclass(frozen=True)
class _Job:
    """What every view of a render shares: the checked size and the kernel variant."""

    height: int
    width: int
    key: VariantKey
    options: RenderOptions


# Jobs kept per context: the frames of an animation or a loop over cameras repeat one.
_CACHE_JOBS = 64


def _job(ctx: Context, scene: Scene, resolution: object, options: RenderOptions) -> _Job:
    """The checks that need the scene and the device, and the kernel variant; made once
    for these meshes (by identity, as the scene cache takes them), lights, options and
    size, since only the camera may change between frames (about 0.1 ms a frame)."""
    if not isinstance(scene, Scene):
        raise TypeError(f"scene: expected a clraster.Scene, got {type(scene).__name__}")
    height, width = validate.resolution(resolution)
    cache = ctx.caches.setdefault("jobs", {})
    ident = (tuple(id(m) for m in scene.meshes), scene.lights, options, height, width,
             ctx.policy)
    held = cache.get(ident)
    if held is not None and all(a is b for a, b in zip(held[0], scene.meshes)):
        return held[1]
    if options.interpolation in POLYGON_INTERPOLATIONS:
        _check_polygon_interpolation(scene, options.interpolation, options.ubershader)
    key = variant_for(scene, options, ctx.policy)
    check_memory(ctx, height, width, options.spp, options.outputs, key.msaa, key.layers,
                 key.aa)
    job = _Job(height, width, key, options)
    cache[ident] = (scene.meshes, job)  # the meshes held: their ids stay theirs
    if len(cache) > _CACHE_JOBS:
        cache.pop(next(iter(cache)))
    return job


def _check_polygon_interpolation(scene: Scene, interpolation: str, ubershader: bool) -> None:
    """What the polygon interpolations cover: untextured scenes, the specialized
    kernels, polygons of at most MAX_POLYGON_CORNERS corners."""
    if ubershader:
        raise ValueError(f"interpolation: {interpolation!r} has no ubershader form")
    for mesh in scene.meshes:
        if mesh.material.texture is not None:
            raise ValueError(f"interpolation: {interpolation!r} interpolates colours and "
                             f"normals, not textures (mesh '{mesh.name}' is textured)")
        polygons = mesh.data.polygons
        if polygons is not None and np.diff(polygons.offsets).max() > MAX_POLYGON_CORNERS:
            raise ValueError(f"interpolation: {interpolation!r} takes polygons of at most "
                             f"{MAX_POLYGON_CORNERS} corners (mesh '{mesh.name}' has "
                             f"{np.diff(polygons.offsets).max()})")


def _render_view(ctx: Context, scene: Scene, job: _Job,
                 into: dict[str, np.ndarray] | None = None) -> Frame:
    """One frame of a checked job (`into`: arrays to copy the channels into, see
    run_resolve). A frame without multisampling or transparency (whose passes wait for
    the device between them anyway) lays its tile lists out on the device and never
    waits before its read-back; where the lists had too little room it drew nothing, and
    is made again with the lists laid out on the host (bin.py)."""
    builds_before = len(ctx.builds)
    if job.key.msaa == 1 and not job.key.layers:
        try:
            return _draw_view(ctx, scene, job, into, builds_before, lists_on_device=True)
        except ListsTooShort:
            pass
    return _draw_view(ctx, scene, job, into, builds_before)


def _draw_view(ctx: Context, scene: Scene, job: _Job, into: dict[str, np.ndarray] | None,
               builds_before: int, lists_on_device: bool = False) -> Frame:
    """_render_view's frame: the stages in run order (`builds_before`: the context's
    builds before the first try, so the frame names every program it made)."""
    key, height, width = job.key, job.height, job.width
    clock = StageClock()
    buffers, cached = scene_buffers(ctx, scene, key)
    factor = key.spp_factor
    samples_h, samples_w = height * factor, width * factor
    # The first raster pass's buffers are cleared first, so that the device clears them
    # while the host prepares the frame (it had waited behind the clearing).
    first_planes = None if key.msaa > 1 else clear_planes(
        ctx, key.raster, samples_h * samples_w,
        new_planes(ctx, samples_h * samples_w, weights_internal=True))
    projected = project_on_device(ctx, buffers, scene.camera.view_proj((height, width)),
                                  samples_h, samples_w, clock=clock)

    def vertex_stage() -> VertexOutput:
        return run_vertex(scene, buffers.arrays, (height, width),
                          view_depth="view_depth" in key.outputs,
                          device_clip=projected.clip if projected else None)
    # Where the device projected the vertices, the rest of the vertex stage (the eye,
    # lights and mappings the shading takes) waits until the raster is on its queue.
    vertex = None if projected else vertex_stage()
    clock.lap("vertex")
    host_clip = vertex.clip if vertex is not None else None
    faces = buffers.arrays.flat.faces
    screen = projected.screen if projected else None
    if (key.msaa > 1 or key.layers) and screen is None:  # one clip stage for every pass
        screen = screen_geometry(host_clip, faces, samples_h, samples_w)
    # with transparency, the opaque pass drops the blended faces (frame/blend.py)
    opaque = raster_surface(buffers, key, "face_cull_opaque" if key.layers else "face_cull")

    def raster(planes, surface=opaque, raster_key=key.raster, on_device=False, cleared=False):
        return rasterize_to_device(
            ctx, host_clip, faces, samples_h, samples_w, raster_key, clock,
            features=key.runtime_features, faces_buffer=buffers.named("faces"),
            surface=surface, screen=screen, planes=planes, cleared=cleared,
            lists_on_device=on_device)

    def layer_raster(planes, floor, ceiling):
        surface = dataclasses.replace(
            raster_surface(buffers, key, "face_cull_blend"),
            peel={"floor_depth": floor[0], "floor_id": floor[1], "ceil_depth": ceiling})
        return raster(planes=planes, surface=surface,
                      raster_key=dataclasses.replace(key.raster, peel=True))

    def raster_samples(offsets, planes, shared):
        # the later planes' weights are solved by the shading, where perspective-correct
        # (screen-space ones of a clipped piece need the raster's mapping)
        return rasterize_samples_to_device(
            ctx, host_clip, faces, samples_h, samples_w, key.raster, clock, offsets, planes,
            features=key.runtime_features, faces_buffer=buffers.named("faces"),
            surface=opaque, screen=screen, shared=shared,
            first_plane_weights=key.shaded and not (key.screen_weights or key.ubershader))

    samples = rasterize_samples(ctx, key.msaa, samples_h, samples_w, raster_samples,
                                key.shaded) if key.msaa > 1 else None
    frags = samples.planes[0] if samples else raster(first_planes, on_device=lists_on_device,
                                                     cleared=True)
    if vertex is None:
        vertex = vertex_stage()
        clock.lap("vertex")
    color = None
    lent: tuple[str, ...] = ()
    if key.shaded:
        out = None
        if into is not None and factor == 1:  # shade straight into the batch's colour
            out, lent = ctx.lend_writable(into["color"]), ("color",)
        analytic = key.aa == "analytic"

        inputs = shade_inputs(ctx, scene.background, buffers, key, vertex, clock)

        def shade(plane, into_buffer, pixels=None, centroid=None, shaded_only=False):
            return run_shade(ctx, inputs, plane, key, clock, into_buffer,
                             shaded_only=shaded_only, pixels=pixels, centroid=centroid)
        if samples:
            color = run_msaa_shade(ctx, samples, shade, clock, out)
        else:
            color = shade(frags, out)
        if key.layers:
            beyond = run_transparency(ctx, buffers, key, frags, color, layer_raster,
                                      lambda plane, buffer: shade(plane, buffer, shaded_only=True),
                                      clock)
        clock.lap("shade")
        if analytic:  # in place
            color = run_antialias(ctx, color, frags, buffers, vertex, clock)
            clock.lap("antialias")
    channels = run_resolve(ctx, color, frags, key, buffers, vertex, height, width, into,
                           lent)
    clock.lap("resolve+readback")
    dropped = dropped_layers(ctx, beyond, samples_h * samples_w) if key.layers else 0
    return Frame(outputs=channels, variant=key, timings=clock.settle("resolve+readback"),
                 builds=tuple(ctx.builds[builds_before:]), scene_cached=cached,
                 dropped_layers=dropped)
