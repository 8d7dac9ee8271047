"""render(): a Scene through the vertex stage, the rasterizer and the shade kernels."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyopencl as cl

from . import geometry, validate
from .assemble import FrameArrays, assemble, light_rows, variant_for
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
    """

    color: np.ndarray
    depth: np.ndarray
    tri_id: np.ndarray
    variant: VariantKey
    timings: dict[str, float] = field(default_factory=dict)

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


def render(ctx: Context, scene: Scene, *, resolution: tuple[int, int] = (512, 512),
           shading: str = "phong", interpolation: str = "perspective", spp: int = 1,
           tile_size: int = 16, cull: str = "none", specular_model: str = "phong",
           filter: str | None = None) -> Frame:
    """Render `scene` at resolution (H, W).

    shading: "flat" (lit once per face), "gouraud" (lit per vertex, colours
        interpolated) or "phong" (normals interpolated, lit per pixel).
    interpolation: "perspective" (correct) or "screen" (affine in screen space).
    spp: samples per pixel, a square number (1, 4, 9, 16, ...): a regular grid.
    cull: "none", "back" or "front". specular_model: "phong" (R.V) or "blinn" (N.H).
    filter: a texture filter for every textured material (None: each its own).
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
    timings: dict[str, float] = {}
    t = time.perf_counter()
    arrays = assemble(scene, key, filter)
    view_proj = scene.camera.view_proj(width / height)
    clip = geometry.to_clip(arrays.positions, view_proj)
    timings["vertex"] = time.perf_counter() - t

    sh, sw = height * factor, width * factor
    frags = rasterize_to_device(ctx, clip, arrays.faces, sh, sw, tile_size=tile_size,
                                cull=cull, options=key.raster_options())
    timings.update(frags.timings)

    t = time.perf_counter()
    color = _shade(ctx, scene, arrays, frags, key, clip)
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
    rgba = np.empty((height, width, 4), np.float32)
    depth = np.empty((height, width), np.float32)
    tri_id = np.empty((height, width), np.int32)
    cl.enqueue_copy(q, rgba, color)
    cl.enqueue_copy(q, depth, depth_buf)
    cl.enqueue_copy(q, tri_id, tri_id_buf)
    q.finish()
    timings["resolve+readback"] = time.perf_counter() - t
    return Frame(color=rgba, depth=depth, tri_id=tri_id, variant=key, timings=timings)


def _shade(ctx: Context, scene: Scene, arrays: FrameArrays, frags: DeviceFragments,
           key: VariantKey, clip: np.ndarray) -> cl.Buffer:
    """Shade the visibility buffer; returns the colour buffer (float4 per sample)."""
    options = key.shade_options()
    q = ctx.queue
    eye = np.array([*scene.camera.eye, 0.0], np.float32)
    lights = ctx.upload(light_rows(scene))
    materials = ctx.upload(arrays.materials)
    f32 = np.float32
    lit_floats = 6 if key.textured else 3

    def light_points(points: np.ndarray, normals: np.ndarray, material: np.ndarray) -> np.ndarray:
        out = ctx.buffer(4 * lit_floats * len(points))
        if len(points):
            kernel = ctx.kernel("shade.cl", options, "light_points")
            kernel(q, (len(points),), None, ctx.upload(points.astype(f32)),
                   ctx.upload(normals.astype(f32)), ctx.upload(material),
                   materials, lights, eye, np.int32(len(points)), out)
        result = np.empty((len(points), lit_floats), f32)
        cl.enqueue_copy(q, result, out)
        return result

    placeholder = np.zeros(1, f32)
    positions = normals = lit = placeholder
    if key.shading == "flat":
        p = arrays.positions[arrays.faces]
        centroid = p.mean(axis=1)
        n, _ = geometry.unit_vectors(geometry.face_normals(arrays.positions, arrays.faces))
        # Light the side the eye sees (only that side of a face can be visible).
        toward_eye = ((np.asarray(scene.camera.eye) - centroid) * n).sum(axis=1) >= 0
        n = np.where(toward_eye[:, None], n, -n)
        lit = light_points(centroid, n, arrays.face_material)
    elif key.shading == "gouraud":
        sides = []
        if key.lit_sides & 1:
            sides.append(light_points(arrays.positions, arrays.normals, arrays.vertex_material))
        if key.lit_sides & 2:
            sides.append(light_points(arrays.positions, -arrays.normals, arrays.vertex_material))
        lit = np.concatenate(sides, axis=1)  # per vertex: front record, then back record
        positions = arrays.positions
    else:
        positions, normals = arrays.positions, arrays.normals

    if key.textured:
        atlas = arrays.atlas
        texturing = [atlas.texels, atlas.levels, atlas.textures, arrays.material_texture,
                     arrays.material_sampling, arrays.uv,
                     arrays.obj_positions if arrays.obj_positions is not None else placeholder,
                     arrays.obj_normals if arrays.obj_normals is not None else placeholder,
                     clip.astype(f32), arrays.mappings, arrays.mapping_kinds]
    else:
        texturing = [placeholder] * 11
    n_pixels = frags.height * frags.width
    out = ctx.buffer(16 * n_pixels)
    shade_pixels = ctx.kernel("shade.cl", options, "shade_pixels")
    shade_pixels(q, (n_pixels,), None, frags.tri_id, frags.bary,
                 ctx.upload(arrays.faces), ctx.upload(positions.astype(f32)),
                 ctx.upload(normals.astype(f32)), ctx.upload(lit.astype(f32)),
                 ctx.upload(arrays.face_material), materials, lights, eye,
                 np.array(scene.background, f32), np.int32(frags.width), np.int32(n_pixels),
                 *(ctx.upload(np.ascontiguousarray(a)) for a in texturing),
                 np.array([2.0 / frags.width, -2.0 / frags.height], f32), out)
    return out
