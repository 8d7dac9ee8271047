"""render(): a Scene through the vertex stage, the rasterizer and the shade kernels."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyopencl as cl

from . import geometry, validate
from .assemble import (
    FrameArrays,
    assemble,
    light_rows,
    mapping_rows_for_eye,
    static_key,
    variant_for,
)
from .binning import CULL_MODES
from .context import Context
from .io import write_image
from .raster import RASTER_BYTES_PER_PIXEL, DeviceFragments, rasterize_to_device
from .scene import Scene
from .textures import FILTERS
from .variant import INTERPOLATIONS, SHADINGS, SPECULAR_MODELS, VariantKey

# Device bytes per sample beyond the visibility buffer: the shaded colour.
COLOR_BYTES_PER_PIXEL = 16


@dataclass(frozen=True)
class Frame:
    """A rendered image.

    color: (H, W, 4) float32 linear RGB with alpha (coverage), premultiplied.
    depth: (H, W) float32 NDC depth in [0, 1], +inf where empty.
    tri_id: (H, W) int32 index into the scene's triangles (meshes in order), -1 empty.
    variant: the VariantKey the kernels were built for.
    timings: seconds per stage of this frame.
    builds: the kernel programs this frame had to build (none when the context had
        them already); each says how long it took and where it came from.
    scene_cached: the scene's arrays and device buffers were reused from an earlier
        frame (only camera-dependent data travelled).
    """

    color: np.ndarray
    depth: np.ndarray
    tri_id: np.ndarray
    variant: VariantKey
    timings: dict[str, float] = field(default_factory=dict)
    builds: tuple = ()
    scene_cached: bool = False

    def write(self, path: str | Path) -> None:
        """`.exr`: float R, G, B, A and Z. `.png`: 8-bit sRGB with alpha."""
        write_image(path, self.color, self.depth)


def check_memory(ctx: Context, height: int, width: int, spp: int) -> None:
    """Refuse, with the estimate, a frame whose buffers the device cannot hold."""
    samples = height * width * spp
    need = samples * (RASTER_BYTES_PER_PIXEL + COLOR_BYTES_PER_PIXEL)
    if spp > 1:
        need += height * width * (COLOR_BYTES_PER_PIXEL + 8)
    largest = samples * COLOR_BYTES_PER_PIXEL
    limit = ctx.device.global_mem_size
    if need > 0.8 * limit or largest > ctx.device.max_mem_alloc_size:
        raise MemoryError(
            f"resolution/spp: {height}x{width} at {spp} spp needs about {need / 2**30:.2f} GiB "
            f"of device memory (largest buffer {largest / 2**30:.2f} GiB); the device has "
            f"{limit / 2**30:.2f} GiB, at most {ctx.device.max_mem_alloc_size / 2**30:.2f} "
            f"GiB per buffer")


class SceneBuffers:
    """A scene's assembled arrays and their device copies, kept between frames.

    Rendering the same meshes again (another camera, other lights) reuses both:
    only the clip-space positions, the lights, the eye and the tile lists travel.
    The meshes are taken as immutable: a Mesh whose arrays are changed in place
    after a render must be replaced by a new Mesh to be seen.
    """

    def __init__(self, ctx: Context, meshes: tuple, arrays: FrameArrays) -> None:
        self.ctx = ctx
        self.meshes = meshes      # holds them, so their identities stay valid
        self.arrays = arrays
        self._device: dict[str, cl.Buffer] = {}
        self.uploads: list[str] = []

    def device(self, name: str, make: Callable[[], np.ndarray] | None = None) -> cl.Buffer:
        """The device copy of arrays.<name>, or of what `make()` returns, cached under
        `name` (make runs only the first time: derived arrays cost nothing later)."""
        buf = self._device.get(name)
        if buf is None:
            data = getattr(self.arrays, name) if make is None else make()
            buf = self.ctx.upload(np.ascontiguousarray(data))
            self._device[name] = buf
            self.uploads.append(name)
        return buf


# Scenes whose buffers are kept per context, least recently used dropped first, and
# at most this many bytes of host arrays among them.
_CACHE_SCENES = 32
_CACHE_BYTES = 2 * 2**30


def _nbytes(arrays: FrameArrays) -> int:
    total = 0
    for f in dataclasses.fields(arrays):
        value = getattr(arrays, f.name)
        if isinstance(value, np.ndarray):
            total += value.nbytes
        elif value is not None and hasattr(value, "texels"):
            total += value.texels.nbytes
    return total


def scene_buffers(ctx: Context, scene: Scene, key: VariantKey, filter: str | None
                  ) -> tuple[SceneBuffers, bool]:
    """The cached SceneBuffers of these meshes for this variant, or new ones; and
    whether they came from the cache."""
    cache = ctx.scene_cache
    ident = (tuple(id(m) for m in scene.meshes), static_key(scene, key, filter))
    entry = cache.get(ident)
    if entry is not None and all(a is b for a, b in zip(entry.meshes, scene.meshes)):
        cache[ident] = cache.pop(ident)  # most recently used last
        return entry, True
    arrays = assemble(scene, key, filter)
    entry = SceneBuffers(ctx, scene.meshes, arrays)
    if not arrays.view_dependent:
        cache[ident] = entry
        while len(cache) > _CACHE_SCENES or (
                len(cache) > 1 and sum(_nbytes(e.arrays) for e in cache.values()) > _CACHE_BYTES):
            cache.pop(next(iter(cache)))
    return entry, False


def render(ctx: Context, scene: Scene, *, resolution: tuple[int, int] = (512, 512),
           shading: str = "phong", interpolation: str = "perspective", spp: int = 1,
           tile_size: int = 16, cull: str = "none", specular_model: str = "phong",
           filter: str | None = None, ubershader: bool = False) -> Frame:
    """Render `scene` at resolution (H, W).

    shading: "flat" (lit once per face), "gouraud" (lit per vertex, colours
        interpolated) or "phong" (normals interpolated, lit per pixel).
    interpolation: "perspective" (correct) or "screen" (affine in screen space).
    spp: samples per pixel, a square number (1, 4, 9, 16, ...): a regular grid.
    cull: "none", "back" or "front". specular_model: "phong" (R.V) or "blinn" (N.H).
    filter: a texture filter for every textured material (None: each its own).
    ubershader: run one program with every feature compiled in, chosen at run time
        (the benchmarks' baseline for specialized kernels; same image).
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene: expected a clraster.Scene, got {type(scene).__name__}")
    height, width = validate.resolution(resolution)
    validate.choice("shading", shading, SHADINGS)
    validate.choice("interpolation", interpolation, INTERPOLATIONS)
    validate.choice("cull", cull, CULL_MODES)
    validate.choice("specular_model", specular_model, SPECULAR_MODELS)
    if filter is not None:
        validate.choice("filter", filter, FILTERS)
    spp = validate.positive_int("spp", spp, maximum=256)
    factor = math.isqrt(spp)
    if factor * factor != spp:
        raise ValueError(f"spp: {spp} is not a square number (allowed: 1, 4, 9, 16, ..., 256)")
    tile_size = validate.tile_size(tile_size)
    check_memory(ctx, height, width, spp)

    key = variant_for(scene, shading=shading, interpolation=interpolation,
                      specular_model=specular_model, cull=cull, tile_size=tile_size, spp=spp,
                      filter=filter)
    if ubershader:
        key = dataclasses.replace(key, ubershader=True)
    builds_before = len(ctx.builds)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    buffers, cached = scene_buffers(ctx, scene, key, filter)
    arrays = buffers.arrays
    clip = geometry.to_clip(arrays.positions, scene.camera.view_proj(width / height))
    timings["vertex"] = time.perf_counter() - t

    sh, sw = height * factor, width * factor
    features = key.runtime_features()
    frags = rasterize_to_device(ctx, clip, arrays.faces, sh, sw, tile_size=tile_size,
                                cull=cull, options=key.raster_options(), features=features,
                                faces_buffer=buffers.device("faces"))
    timings.update(frags.timings)

    t = time.perf_counter()
    color = _shade(ctx, scene, buffers, frags, key, clip, features)
    ctx.queue.finish()
    timings["shade"] = time.perf_counter() - t

    t = time.perf_counter()
    q = ctx.queue
    tri_id_buf, depth_buf = frags.tri_id, frags.depth
    if factor > 1:
        out_color = ctx.buffer(16 * height * width)
        tri_id_buf, depth_buf = ctx.buffer(4 * height * width), ctx.buffer(4 * height * width)
        resolve = ctx.kernel("shade.cl", key.shade_options(), "resolve")
        resolve(q, (width, height), None, color, frags.tri_id, frags.depth,
                np.int32(factor), np.int32(width), np.int32(height),
                out_color, tri_id_buf, depth_buf)
        color = out_color
    rgba = ctx.read(color, (height, width, 4), np.float32)
    depth = ctx.read(depth_buf, (height, width), np.float32)
    tri_id = ctx.read(tri_id_buf, (height, width), np.int32)
    timings["resolve+readback"] = time.perf_counter() - t
    return Frame(color=rgba, depth=depth, tri_id=tri_id, variant=key, timings=timings,
                 builds=tuple(ctx.builds[builds_before:]), scene_cached=cached)


def _shade(ctx: Context, scene: Scene, buffers: SceneBuffers, frags: DeviceFragments,
           key: VariantKey, clip: np.ndarray, features: np.ndarray) -> cl.Buffer:
    """Shade the visibility buffer; returns the colour buffer (float4 per sample)."""
    arrays = buffers.arrays
    options = key.shade_options()
    q = ctx.queue
    f32 = np.float32
    eye = np.array([*scene.camera.eye, 0.0], f32)
    lights = ctx.upload(light_rows(scene))
    materials = buffers.device("materials")
    dev = buffers.device
    placeholder = dev("placeholder", lambda: np.zeros(1, f32))
    textured = key.textured or key.ubershader
    lit_floats = 6 if textured else 3
    both_sides = key.lit_sides == 3

    def light_points(points: cl.Buffer, normals: cl.Buffer, material: cl.Buffer, count: int,
                     out: cl.Buffer, stride: int, offset: int, sign: float, orient: bool):
        if count:
            kernel = ctx.kernel("shade.cl", options, "light_points")
            kernel(q, (count,), None, points, normals, material, materials, lights, eye,
                   np.int32(count), np.int32(stride), np.int32(offset), f32(sign),
                   np.int32(orient), features, out)

    positions = normals = lit = placeholder
    n_faces, n_verts = len(arrays.faces), len(arrays.positions)
    if key.shading == "flat":
        lit = ctx.buffer(4 * lit_floats * n_faces)

        def face_normals() -> np.ndarray:
            n, _ = geometry.unit_vectors(geometry.face_normals(arrays.positions, arrays.faces))
            return n.astype(f32)

        # Lit on the side the eye sees (only that side of a face can be visible).
        light_points(dev("centroids", lambda: arrays.positions[arrays.faces].mean(axis=1)
                         .astype(f32)),
                     dev("face_normals", face_normals), dev("face_material"),
                     n_faces, lit, 1, 0, 1.0, True)
    else:
        positions = dev("positions_f32", lambda: arrays.positions.astype(f32))
        normals = dev("normals_f32", lambda: arrays.normals.astype(f32))
        if key.shading == "gouraud":
            stride = 2 if both_sides else 1
            lit = ctx.buffer(4 * lit_floats * stride * n_verts)
            for side, sign in ((1, 1.0), (2, -1.0)):
                if key.lit_sides & side:
                    light_points(positions, normals, dev("vertex_material"), n_verts, lit,
                                 stride, side - 1 if both_sides else 0, sign, False)

    if key.textured:
        atlas = arrays.atlas
        texturing = [dev("texels", lambda: atlas.texels), dev("levels", lambda: atlas.levels),
                     dev("textures", lambda: atlas.textures), dev("material_texture"),
                     dev("material_sampling"), dev("uv"),
                     dev("obj_positions") if arrays.obj_positions is not None else placeholder,
                     dev("obj_normals") if arrays.obj_normals is not None else placeholder,
                     ctx.upload(clip.astype(f32)),
                     ctx.upload(mapping_rows_for_eye(scene, arrays)), dev("mapping_kinds")]
    else:
        texturing = [placeholder] * 11
        if key.ubershader:  # its texture code runs only for materials this table marks
            texturing[3] = dev("no_texture", lambda: np.tile(
                np.array([-1, 0, -1, 0], np.int32), (len(arrays.materials), 1)))
    n_pixels = frags.height * frags.width
    out = ctx.buffer(16 * n_pixels)
    shade_pixels = ctx.kernel("shade.cl", options, "shade_pixels")
    shade_pixels(q, (n_pixels,), None, frags.tri_id, frags.bary, dev("faces"), positions,
                 normals, lit, dev("face_material"), materials, lights, eye,
                 np.array(scene.background, f32), np.int32(frags.width), np.int32(n_pixels),
                 *texturing, np.array([2.0 / frags.width, -2.0 / frags.height], f32),
                 features, out)
    return out
