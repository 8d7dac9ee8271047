"""render(): a Scene through every stage, in run order; this module only composes them.

  assemble (scene -> FrameArrays, cached on the device)  ->  vertex (clip space, camera)
  ->  clip, setup, bin, raster (visibility buffer)  ->  shade (colour per sample)
  ->  resolve (supersampling, read-back)  ->  Frame
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import validate
from ..context import Context
from ..io import write_image
from ..modes import CULL_MODES, FILTERS, INTERPOLATIONS, SHADINGS, SPECULAR_MODELS
from ..scene.model import Scene
from .assemble import scene_buffers
from .clock import StageClock
from .raster import RASTER_BYTES_PER_PIXEL, rasterize_to_device
from .resolve import run_resolve
from .shade import run_shade
from .variant import VariantKey, variant_for
from .vertex import run_vertex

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
    if math.isqrt(spp) ** 2 != spp:
        raise ValueError(f"spp: {spp} is not a square number (allowed: 1, 4, 9, 16, ..., 256)")
    tile_size = validate.tile_size(tile_size)
    check_memory(ctx, height, width, spp)

    key = variant_for(scene, shading=shading, interpolation=interpolation,
                      specular_model=specular_model, cull=cull, tile_size=tile_size, spp=spp,
                      filter=filter, ubershader=ubershader, vector_width=ctx.vector_width)
    builds_before = len(ctx.builds)
    clock = StageClock()
    buffers, cached = scene_buffers(ctx, scene, key)
    vertex = run_vertex(scene, buffers.arrays, width / height)
    clock.lap("vertex")
    factor = math.isqrt(spp)
    frags = rasterize_to_device(
        ctx, vertex.clip, buffers.arrays.flat.faces, height * factor, width * factor, key.raster,
        clock, features=key.runtime_features(),
        faces_buffer=buffers.device("faces", lambda: buffers.arrays.flat.faces))
    color = run_shade(ctx, scene.background, buffers, frags, key, vertex, clock)
    clock.lap("shade")
    image = run_resolve(ctx, color, frags, key, height, width)
    clock.lap("resolve+readback")
    return Frame(color=image.color, depth=image.depth, tri_id=image.tri_id, variant=key,
                 timings=clock.settle("resolve+readback"),
                 builds=tuple(ctx.builds[builds_before:]), scene_cached=cached)
