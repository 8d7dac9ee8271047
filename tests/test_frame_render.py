"""render(): every shading and interpolation mode against the float64 reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyopencl as cl
import pytest
from helpers import away_from_edges, sphere_scene

import clraster as cr
from clraster import io, reference


def same_triangle(got, ref) -> np.ndarray:
    """Covered pixels where kernel and reference agree on the triangle; they disagree
    only within 1/256 px of an edge (test_raster checks that), and there a colour
    comparison would compare two different triangles."""
    covered = ref.tri_id >= 0
    same = covered & (got.tri_id == ref.tri_id)
    assert same.sum() >= 0.9 * covered.sum()
    return same


SCENES = {
    "sphere": lambda: sphere_scene(),
    "teapot": lambda: cr.load_scene("configs/scenes/teapot.toml"),
}


@pytest.mark.parametrize("interpolation", ["perspective", "screen"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("scene_name", list(SCENES))
def test_render_matches_reference(ctx, scene_name, shading, interpolation):
    scene = SCENES[scene_name]()
    res = (64, 80)
    got = cr.render(ctx, scene, resolution=res, shading=shading, interpolation=interpolation)
    ref = reference.render(scene, resolution=res, shading=shading, interpolation=interpolation)
    inner = away_from_edges(ref.tri_id)
    assert (got.tri_id[inner] == ref.tri_id[inner]).all()
    ok = same_triangle(got, ref)
    assert ok.sum() > 1000
    err = np.abs(got.color[ok] - ref.color[ok])
    # Snapping moves a vertex by up to 1/512 px, which moves interpolated weights by
    # ~1e-3 on the smallest triangles here; lighting is smooth in them (slope < 2 per
    # unit weight), and float32 lighting adds ~1e-6: 5e-3 bounds it with room.
    assert err.max() < 5e-3, err.max()
    assert np.abs(got.depth[ok] - ref.depth[ok]).max() < 1e-4
    assert np.isfinite(got.color).all()
    assert (got.color[got.tri_id < 0] == 0).all()


def test_supersampling_matches_reference(ctx):
    scene = sphere_scene()
    res = (24, 32)
    got = cr.render(ctx, scene, resolution=res, spp=16)
    ref = reference.render(scene, resolution=res, spp=16)
    # Edge pixels: one of 16 samples may change owner under snapping (1/16 of a colour
    # step of at most 1 across the silhouette); inside, as the 1-spp bound.
    assert np.abs(got.color - ref.color).max() < 1 / 16 + 5e-3
    assert np.abs(got.color - ref.color).mean() < 1e-3
    alpha = got.color[..., 3]
    assert ((alpha > 0) & (alpha < 1)).any()  # the silhouette is anti-aliased


def test_phong_shows_the_highlight_gouraud_loses(ctx):
    """A highlight inside a face that reaches no vertex vanishes with
    Gouraud shading and shows with Phong."""
    scene = cr.load_scene("configs/scenes/highlight.toml")
    res = (90, 120)
    phong = cr.render(ctx, scene, resolution=res, shading="phong").color[..., :3]
    gouraud = cr.render(ctx, scene, resolution=res, shading="gouraud").color[..., :3]
    covered = cr.render(ctx, scene, resolution=res).tri_id >= 0
    assert phong[covered].max() > 0.95         # the highlight
    assert gouraud[covered].max() < 0.4        # four dim corners, nothing between
    assert gouraud[covered].max() - gouraud[covered].min() < 0.2


def test_screen_interpolation_differs_from_perspective_under_perspective(ctx):
    """The lecture's screen-space interpolation ignores perspective: on a floor seen
    at an angle, the highlight moves (the reference agrees with each mode: above)."""
    scene = cr.load_scene("configs/scenes/highlight.toml")
    res = (60, 80)
    persp = cr.render(ctx, scene, resolution=res)
    screen = cr.render(ctx, scene, resolution=res, interpolation="screen")
    covered = persp.tri_id >= 0
    brightest = [np.unravel_index(np.argmax(f.color[..., 0]), res) for f in (persp, screen)]
    assert brightest[0] != brightest[1]
    assert np.abs(persp.color - screen.color)[covered].max() > 0.1


def test_blinn_phong_differs_and_matches_reference(ctx):
    scene = sphere_scene()
    res = (40, 40)
    got = cr.render(ctx, scene, resolution=res, specular_model="blinn")
    ref = reference.render(scene, resolution=res, specular_model="blinn")
    phong = cr.render(ctx, scene, resolution=res)
    ok = same_triangle(got, ref)
    assert np.abs(got.color - ref.color)[ok].max() < 5e-3
    assert np.abs(got.color - phong.color)[ok].max() > 0.01


@pytest.mark.parametrize("cull", ["back", "front"])
def test_cull_modes_render_like_the_reference(ctx, cull):
    scene = sphere_scene()
    res = (64, 64)
    got = cr.render(ctx, scene, resolution=res, cull=cull)
    ref = reference.render(scene, resolution=res, cull=cull)
    ok = same_triangle(got, ref)
    assert ok.sum() > 500
    assert np.abs(got.color - ref.color)[ok].max() < 5e-3


def test_empty_scene_renders_background(ctx):
    scene = cr.Scene((), background=(0.1, 0.2, 0.3, 1.0))
    frame = cr.render(ctx, scene, resolution=(8, 8))
    assert np.allclose(frame.color, [0.1, 0.2, 0.3, 1.0])
    assert (frame.tri_id == -1).all() and np.isinf(frame.depth).all()


@pytest.mark.parametrize(("tile_size", "spp", "shading"), [
    (16, 1, "phong"), (4, 1, "gouraud"), (8, 4, "flat"), (32, 1, "phong")])
def test_a_band_of_the_frame(ctx, scalar_ctx, tile_size, spp, shading):
    """A small object in a middle band of rows: the visibility buffer is cleared, the
    raster visits the tiles with triangles and the shading only the rows they span;
    every pixel outside is the background exactly, inside the oracle's colour, with
    both shading forms."""
    sphere = sphere_scene()
    small = sphere.meshes[0].data
    small = dataclasses.replace(small, vertices=0.4 * small.vertices)
    mesh = dataclasses.replace(sphere.meshes[0], data=small)
    scene = dataclasses.replace(sphere, meshes=(mesh,), background=(0.1, 0.2, 0.3, 1.0))
    res = (61, 83)  # not a multiple of a tile or a vector
    ref = reference.render(scene, resolution=res, shading=shading, spp=spp)
    rows = np.flatnonzero((ref.tri_id >= 0).any(axis=1))
    assert 5 < rows[0] and rows[-1] < res[0] - 6  # empty rows above and below
    for context in (ctx, scalar_ctx):
        got = cr.render(context, scene, resolution=res, shading=shading, spp=spp,
                        tile_size=tile_size)
        empty = (got.tri_id < 0) & (ref.tri_id < 0)
        assert np.array_equal(got.tri_id < 0, ref.tri_id < 0) or spp > 1
        if spp == 1:
            assert (got.color[empty] == np.float32([0.1, 0.2, 0.3, 1.0])).all()
            assert np.isinf(got.depth[empty]).all()
        ok = same_triangle(got, ref)
        assert ok.sum() > 100
        # float32 against float64 shading of the same point: as the test above
        assert np.abs(got.color - ref.color)[ok].max() < 5e-3


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"shading": "toon"}, "shading: 'toon' is not one of"),
    ({"interpolation": "linear"}, "interpolation"),
    ({"spp": 3}, "spp: 3 is not a square number"),
    ({"spp": 0}, "spp: expected a positive integer"),
    ({"resolution": (-1, 4)}, "resolution"),
    ({"tile_size": 24}, "tile_size"),
    ({"specular_model": "cook"}, "specular_model"),
])
def test_render_rejects_bad_options(ctx, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cr.render(ctx, sphere_scene(), **{"resolution": (8, 8), **kwargs})


def test_render_refuses_frames_beyond_device_memory(ctx):
    with pytest.raises(MemoryError, match=r"needs about .* GiB"):
        cr.render(ctx, sphere_scene(), resolution=(16384, 16384), spp=256)


def test_frame_writes_exr_with_depth_and_png(ctx, tmp_path):
    frame = cr.render(ctx, sphere_scene(), resolution=(20, 30), spp=4)
    frame.write(tmp_path / "f.exr")
    frame.write(tmp_path / "f.png")
    pixels, names = io.read_image(tmp_path / "f.exr")
    assert names == ("R", "G", "B", "A", "Z", "id")
    assert np.array_equal(pixels[..., :4], frame.color)
    assert np.array_equal(pixels[..., 4], frame.depth)
    png, png_names = io.read_image(tmp_path / "f.png")
    assert png_names == ("R", "G", "B", "A") and png.shape == (20, 30, 4)
    solid = frame.color[..., 3] == 1
    srgb = np.where(frame.color[..., :3] <= 0.0031308, 12.92 * frame.color[..., :3],
                    1.055 * np.clip(frame.color[..., :3], 0, 1) ** (1 / 2.4) - 0.055)
    # 8-bit quantization: half a step.
    assert np.abs(png[solid][:, :3] - np.clip(srgb[solid], 0, 1)).max() <= 0.5 / 255 + 1e-6
    assert np.allclose(png[..., 3], np.round(frame.color[..., 3] * 255) / 255, atol=1e-6)


def test_write_rejects_unknown_format_and_leaves_nothing(ctx, tmp_path):
    frame = cr.render(ctx, sphere_scene(), resolution=(4, 4))
    with pytest.raises(ValueError, match="must end in one of"):
        frame.write(tmp_path / "f.jpg")
    with pytest.raises(FileNotFoundError, match="directory does not exist"):
        frame.write(tmp_path / "missing" / "f.png")
    assert list(tmp_path.iterdir()) == []


def colored_sphere() -> cr.Scene:
    scene = sphere_scene()
    data = scene.meshes[0].data
    rng = np.random.default_rng(5)
    colored = dataclasses.replace(data, colors=rng.uniform(0.1, 1.0, (len(data.vertices), 3)))
    return dataclasses.replace(scene, meshes=(dataclasses.replace(scene.meshes[0],
                                                                  data=colored),))


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_vertex_colors_match_the_reference(ctx, scalar_ctx, shading):
    scene = colored_sphere()
    res = (48, 64)
    ref = reference.render(scene, resolution=res, shading=shading)
    plain = cr.render(ctx, sphere_scene(), resolution=res, shading=shading)
    for context in (ctx, scalar_ctx):  # the vector and the scalar shading kernels
        got = cr.render(context, scene, resolution=res, shading=shading)
        assert got.variant.vertex_colors
        ok = same_triangle(got, ref)
        # the bound of test_render_matches_reference: colours are smooth like lighting
        assert np.abs(got.color[ok] - ref.color[ok]).max() < 5e-3
        assert np.abs(got.color[ok] - plain.color[ok]).max() > 0.05  # they show


def test_white_vertex_colors_change_nothing(ctx):
    scene = sphere_scene()
    data = scene.meshes[0].data
    ones = np.ones((len(data.vertices), 3))
    white = dataclasses.replace(scene, meshes=(dataclasses.replace(
        scene.meshes[0], data=dataclasses.replace(data, colors=ones)),))
    for shading in ("flat", "gouraud", "phong"):
        a = cr.render(ctx, scene, resolution=(24, 32), shading=shading)
        b = cr.render(ctx, white, resolution=(24, 32), shading=shading)
        # Phong interpolates the colours: w0 + w1 + w2 is 1 only to float32 rounding
        assert np.abs(a.color - b.color).max() <= 4e-7, shading


def test_ubershader_draws_vertex_colors_as_the_specialized_kernels(ctx):
    scene = colored_sphere()
    special = cr.render(ctx, scene, resolution=(24, 32), shading="gouraud")
    uber = cr.render(ctx, scene, resolution=(24, 32), shading="gouraud", ubershader=True)
    assert np.abs(special.color - uber.color).max() < 1e-5


def test_a_repeated_render_follows_what_changed(ctx):
    """render keeps each job (checks, variant) for the same meshes, lights, options and
    size: a frame with other lights, other meshes or another size must not reuse it."""
    scene = sphere_scene()
    first = cr.render(ctx, scene, resolution=(32, 48))
    assert cr.render(ctx, scene, resolution=(32, 48)).variant == first.variant
    lit = dataclasses.replace(scene, lights=(cr.Light("point", position=(0, 0, 4)),
                                             cr.Light("point", position=(2, 0, 4))))
    assert cr.render(ctx, lit, resolution=(32, 48)).variant.point_lights == 2
    flat = dataclasses.replace(scene, meshes=tuple(
        dataclasses.replace(m, material=dataclasses.replace(m.material, specular=0.0))
        for m in scene.meshes))
    assert cr.render(ctx, flat, resolution=(32, 48)).variant.specular_term == "none"
    assert first.variant.specular_term != "none"
    assert cr.render(ctx, scene, resolution=(16, 24)).color.shape == (16, 24, 4)


def test_options_checked_once_still_refuse_what_they_refused():
    """The options of a render are kept per distinct overrides; True and 1 hash alike,
    but only True is an allowed ubershader."""
    assert cr.RenderOptions.of(None, ubershader=True).ubershader is True
    with pytest.raises(TypeError, match="ubershader"):
        cr.RenderOptions.of(None, ubershader=1)


def test_each_kernel_is_charged_to_its_stage(ctx):
    """A frame that waits only at its read-back still charges its kernels to their
    stages (OpenCL profiling events), setup's to setup, not to the read-back's wait."""
    from pathlib import Path

    scene = cr.load_scene(Path(__file__).resolve().parents[1] / "configs/scenes/bunny.toml")
    cr.render(ctx, scene, resolution=(270, 480))
    t = cr.render(ctx, scene, resolution=(270, 480)).timings
    assert {"vertex", "setup", "bin", "raster", "shade", "resolve+readback"} <= set(t)
    # setup's kernel on 69k faces, against the host's few calls to launch it (which
    # alone would be some hundredths of the raster kernel's time)
    assert t["setup"] > 0.1 * t["raster"]


def test_a_wait_before_the_read_back_is_no_stage_s_time(monkeypatch):
    """Multisampling waits for its list lengths mid-frame, while kernels charged by
    their events run: that wait is not charged to the stage lapped next (it had been,
    the kernels then counted twice), and the read-back's wait loses only the kernel
    time the earlier wait did not hold. A fake clock: no timing here."""
    from types import SimpleNamespace

    from clraster.frame import clock as clock_module

    now = [0.0]
    monkeypatch.setattr(clock_module.time, "perf_counter", lambda: now[0])

    def kernel(ms):
        times = {clock_module.PROFILE_START: 0, clock_module.PROFILE_END: int(ms * 1e6)}
        return SimpleNamespace(get_profiling_info=times.__getitem__)

    clock = clock_module.StageClock(_start=0.0)  # its default took the real clock
    now[0] += 0.002
    clock.lap("raster")                      # 2 ms of host work
    clock.kernel("raster", kernel(30))
    with clock.waiting():
        now[0] += 0.025                      # the device ran the raster meanwhile
    now[0] += 0.001
    clock.lap("shade")                       # 1 ms of host work
    clock.kernel("shade", kernel(10))
    now[0] += 0.016
    clock.lap("resolve+readback")            # the last wait: 5 ms of raster, 10 of shade
    t = clock.settle("resolve+readback")
    assert t["raster"] == pytest.approx(0.032) and t["shade"] == pytest.approx(0.011)
    assert t["resolve+readback"] == pytest.approx(0.001)
    assert sum(t.values()) == pytest.approx(now[0])


def test_frame_sizes_and_meshes_launch_every_kernel_in_the_same_work_groups(ctx, monkeypatch):
    """PoCL builds a kernel's work-group function once per group size (and again for a
    global offset): every kernel of a frame is launched with a work-group of its own,
    never left to the driver (which sizes it from the problem), and without offset, so
    a new frame size or mesh builds nothing again (it had cost 0.15 s a new size)."""
    from clraster.context import Context

    launched: dict[str, set] = {}
    original = Context.launch

    def recording(self, args, options, global_size, local_size=None):
        launched.setdefault(args.kernel_name, set()).add(local_size)
        return original(self, args, options, global_size, local_size)

    monkeypatch.setattr(Context, "launch", recording)
    outputs = ("color", "depth", "tri_id", "normal", "uv", "position", "bary")
    for subdivisions, res in ((1, (17, 23)), (2, (40, 61)), (3, (31, 47))):
        scene = sphere_scene(subdivisions=subdivisions)
        for shading in ("gouraud", "phong"):
            cr.render(ctx, scene, resolution=res, shading=shading, outputs=outputs)
        cr.render(ctx, scene, resolution=res, spp=4)
    assert {"light_points", "resolve_color", "setup_triangles"} <= set(launched)
    assert set(launched) & {"write_outputs", "write_outputs_vec"}
    if ctx.device.type & cl.device_type.CPU:
        assert all(None not in sizes for sizes in launched.values()), launched
    # setup's group follows its face count (its balance between compute units): the
    # only kernel allowed more than one
    assert {name for name, sizes in launched.items() if len(sizes) > 1} <= {"setup_triangles"}
