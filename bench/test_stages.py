"""Per-stage micro-benchmarks (pytest-benchmark)."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster.frame.assemble import scene_buffers
from clraster.frame.clip import screen_geometry
from clraster.frame.clock import StageClock
from clraster.frame.raster import rasterize_to_device
from clraster.frame.variant import variant_for
from clraster.frame.vertex import run_vertex

RES = (1080, 1920)
SCENES = ["spot_textured", "bunny", "grazing_plane"]


def prepared(ctx, name):
    scene = cr.load_scene(f"configs/scenes/{name}.toml")
    frame = cr.render(ctx, scene, resolution=RES)   # builds, caches
    buffers, _ = scene_buffers(ctx, scene, frame.variant)
    clip = run_vertex(scene, buffers.arrays, RES[1] / RES[0]).clip
    return scene, frame.variant, buffers.arrays.flat, clip


@pytest.mark.parametrize("name", SCENES)
def test_project_cull_clip(benchmark, ctx, name):
    _, _, flat, clip = prepared(ctx, name)
    benchmark(screen_geometry, clip, flat.faces, *RES)


@pytest.mark.parametrize("name", SCENES)
def test_setup_bin_raster(benchmark, ctx, name):
    """Host projection, device setup, host binning and the raster kernel together."""
    _, key, flat, clip = prepared(ctx, name)
    benchmark(rasterize_to_device, ctx, clip, flat.faces, *RES, key.raster, StageClock())


@pytest.mark.parametrize("name", SCENES)
def test_whole_frame(benchmark, ctx, name):
    scene = cr.load_scene(f"configs/scenes/{name}.toml")
    cr.render(ctx, scene, resolution=RES)
    benchmark(cr.render, ctx, scene, resolution=RES)


def test_vertex_normals(benchmark):
    mesh = cr.load_mesh("data/bunny/stanford-bunny.obj")
    benchmark(cr.vertex_normals, mesh.vertices, mesh.faces, "angle")


def test_pyramid(benchmark):
    image = np.random.default_rng(0).random((1024, 1024, 3)).astype(np.float32)
    benchmark(cr.Texture, image, mip_filter="lanczos")


def test_variant_for(benchmark):
    scene = cr.load_scene("configs/scenes/mapped_shapes.toml")
    benchmark(variant_for, scene, cr.RenderOptions())
