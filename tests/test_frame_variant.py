"""Kernels built for what each scene needs: keys, build options, the ubershader
baseline, the build cache, and device buffers kept between frames."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import sphere_scene

import clraster as cr
from clraster.frame.assemble import scene_buffers

SCENES = ["spot", "spot_textured", "mapped_shapes", "teapot_two_part", "highlight"]


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize(("shading", "interpolation", "cull"), [
    ("flat", "perspective", "none"), ("gouraud", "screen", "back"),
    ("phong", "perspective", "none"), ("phong", "screen", "front")])
def test_specialized_equals_ubershader(scalar_ctx, name, shading, interpolation, cull):
    """The ubershader and the specialized scalar kernel: the same arithmetic."""
    ctx = scalar_ctx
    scene = cr.load_scene(f"configs/scenes/{name}.toml")
    kwargs = dict(resolution=(36, 48), shading=shading, interpolation=interpolation, cull=cull)
    special = cr.render(ctx, scene, **kwargs)
    uber = cr.render(ctx, scene, ubershader=True, **kwargs)
    assert uber.variant.shade_options == ("-DUBERSHADER=1",)
    assert np.array_equal(special.tri_id, uber.tri_id)
    # The same arithmetic; only where the compiler may contract a*b+c differently
    # can the last bit of float32 differ.
    assert np.abs(special.color - uber.color).max() < 1e-5


@pytest.mark.parametrize("name", ["spot", "spot_textured", "bunny", "overdraw", "mapped_shapes",
                                  "teapot_two_part", "grazing_plane"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_vector_shading_matches_the_scalar_kernel(ctx, scalar_ctx, name, shading):
    """VW pixels per work-item gives one pixel per work-item's image: both kernels are
    one source (kernels/shade_lanes.h) at two widths. Only where the compiler contracts
    a*b+c into a fused multiply-add in one width and not the other can a float32
    result differ, by its last bit: a colour in [0, 1] by 1.2e-7 (2^-23), and through
    a texture's level of detail by that times the contrast between two levels, so
    5e-7 bounds it (the forms written apart differed by up to 1.3e-5)."""
    if ctx.policy.vector_width == 1:
        pytest.skip(f"{ctx.name} shades one pixel per work-item: nothing to compare")
    scene = cr.load_scene(f"configs/scenes/{name}.toml")
    vector = cr.render(ctx, scene, resolution=(90, 160), shading=shading)
    scalar = cr.render(scalar_ctx, scene, resolution=(90, 160), shading=shading)
    assert vector.variant.vector_width == ctx.policy.vector_width
    assert scalar.variant.vector_width == 1
    assert np.array_equal(vector.tri_id, scalar.tri_id)
    assert np.abs(vector.color - scalar.color).max() < 5e-7


def test_texture_free_scene_builds_no_texture_code(ctx):
    frame = cr.render(ctx, cr.load_scene("configs/scenes/teapot.toml"), resolution=(8, 8))
    options = frame.variant.shade_options
    assert not [o for o in options if "TEX" in o or "UV" in o or "MAPPING" in o]
    assert frame.variant.filters == () and not frame.variant.textured


def test_key_follows_the_scene(ctx):
    scene = sphere_scene()
    key = cr.render(ctx, scene, resolution=(8, 8), cull="back").variant
    assert (key.point_lights, key.directional_lights, key.lit_sides) == (1, 1, 1)
    assert "-DSPECULAR=1" in key.shade_options
    dull = dataclasses.replace(scene, meshes=tuple(dataclasses.replace(
        m, material=dataclasses.replace(m.material, specular=0.0)) for m in scene.meshes))
    key = cr.render(ctx, dull, resolution=(8, 8)).variant
    assert key.specular_term == "none" and "-DSPECULAR=0" in key.shade_options
    flat = cr.render(ctx, scene, resolution=(8, 8), shading="flat", interpolation="screen")
    assert "-DSCREEN_WEIGHTS" not in flat.variant.raster.build_options  # no effect on flat


def test_host_work_follows_the_key(ctx):
    scene = cr.load_scene("configs/scenes/spot.toml")
    flat = cr.render(ctx, scene, resolution=(8, 8), shading="flat")
    buffers, _ = scene_buffers(ctx, scene, flat.variant)
    assert buffers.arrays.flat.normals is None and "normals_f32" not in buffers.uploads
    phong = cr.render(ctx, scene, resolution=(8, 8), shading="phong")
    buffers, _ = scene_buffers(ctx, scene, phong.variant)
    assert "vertex_mesh" not in buffers.uploads  # no per-vertex lighting
    assert buffers.arrays.uv is None  # no texture: no texture coordinates


def test_second_frame_with_a_moved_camera_uploads_only_what_changed(ctx):
    scene = cr.load_scene("configs/scenes/spot_textured.toml")
    first = cr.render(ctx, scene, resolution=(24, 32))
    buffers, _ = scene_buffers(ctx, scene, first.variant)
    uploaded = list(buffers.uploads)
    # the 8-bit PNG's texels as 16-bit unorm alone (VariantKey.unorm_texels)
    assert "texels_unorm16" in uploaded and "texels" not in uploaded and "faces" in uploaded
    moved = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera,
                                                                   eye=(2.0, 1.5, 1.0)))
    second = cr.render(ctx, moved, resolution=(24, 32))
    assert second.scene_cached and not second.builds
    assert buffers.uploads == uploaded  # nothing of the scene travelled again
    assert not np.array_equal(first.color, second.color)
    fresh = cr.render(cr.Context(ctx.device), moved, resolution=(24, 32))
    assert np.array_equal(fresh.color, second.color)


def test_frame_reports_builds_once(ctx):
    scene = sphere_scene()
    ctx2 = cr.Context(ctx.device)
    first = cr.render(ctx2, scene, resolution=(8, 8), tile_size=64)
    assert {b.kernel_file for b in first.builds} >= {"raster.cl", "shade.cl"}
    assert all(b.seconds >= 0 and b.source for b in first.builds)
    again = cr.render(ctx2, scene, resolution=(8, 8), tile_size=64)
    assert again.builds == ()


def test_a_second_process_does_not_rebuild(ctx, tmp_path):
    """The on-disk kernel cache (PoCL's own, or pyopencl's for drivers that do not
    cache) serves a second process on the same device. Both caches are pointed at empty
    folders: PoCL's by POCL_CACHE_DIR, pyopencl's through XDG_CACHE_HOME (platformdirs)."""
    index = next(d.index for d in cr.list_devices() if f"{d.platform} / {d.name}" == ctx.name)
    env = {**os.environ, "POCL_CACHE_DIR": str(tmp_path / "pocl"),
           "XDG_CACHE_HOME": str(tmp_path / "xdg"), "CLRASTER_DEVICE": str(index)}
    script = ("import clraster as cr, sys\n"
              "sys.path.insert(0, 'tests')\n"
              "from helpers import sphere_scene\n"
              "f = cr.render(cr.Context(), sphere_scene(), resolution=(8, 8))\n"
              "print(','.join(sorted(b.source for b in f.builds)))\n")
    runs = [subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                           text=True, check=True).stdout.strip() for _ in range(2)]
    # A driver whose own cache clraster cannot see reports "driver" both times.
    assert set(runs[0].split(",")) == {"compiled"} or runs[0] == runs[1] == "driver,driver"
    assert "compiled" not in runs[1], runs


def test_the_key_carries_the_raster_form_and_the_channels_each_stage_writes():
    """Typed facts, printed as build options only at the kernel boundary."""
    from clraster.context import DevicePolicy
    from clraster.frame.variant import variant_for
    from clraster.options import RenderOptions

    scene = cr.load_scene("configs/scenes/spot.toml")
    options = RenderOptions(outputs=("color", "depth", "normal"))
    key = variant_for(scene, options, DevicePolicy(vector_width=8, stamp_lanes=16))
    assert key.raster.stamps and "-DVW=16" in key.raster.build_options
    assert key.raster_outputs == ("depth",) and key.written_outputs == ("normal",)
    assert key.smooth_normals and key.output_options == ("-DOUT_NORMAL", "-DSMOOTH_NORMALS",
                                                           "-DVW=8")
    pixels = variant_for(scene, RenderOptions(spp=4, outputs=options.outputs))
    assert not pixels.raster.stamps and not any("VW" in o for o in pixels.raster.build_options)
    assert pixels.spp_factor == 2 and pixels.raster_outputs == ()
    assert pixels.written_outputs == ("depth", "normal")
    flat = variant_for(scene, RenderOptions(shading="flat", outputs=("normal",)))
    assert not flat.smooth_normals and flat.output_options == ("-DOUT_NORMAL",)
    assert variant_for(scene, RenderOptions(filter="aniso")).filter_override == "aniso"
