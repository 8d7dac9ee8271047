"""Textured rendering: mesh UVs and mappings against the reference, the filters on the
grazing plane, scene files with textures."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import away_from_edges

import clraster as cr
from clraster import reference
from clraster.cli import main
from clraster.options import RenderOptions
from clraster.scene.mapping import Mapping


@pytest.fixture(scope="module")
def spot_scene():
    return cr.load_scene("configs/scenes/spot_textured.toml")


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_mesh_uv_texture_matches_reference(ctx, spot_scene, shading):
    res = (72, 96)
    got = cr.render(ctx, spot_scene, resolution=res, shading=shading, filter="bilinear")
    ref = reference.render(spot_scene, resolution=res, shading=shading)
    same = (got.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    assert same.sum() > 1200
    err = np.abs(got.color - ref.color)[same]
    # Both sample level 0 bilinearly. Snapping moves weights by ~1e-3, i.e. texture
    # coordinates by ~1e-5 (0.01 texel); where the texture jumps from black to white
    # in one texel that moves the colour by up to ~0.02.
    assert err.max() < 0.03
    assert np.quantile(err, 0.99) < 3e-3


def test_texture_variant_only_with_a_texture(ctx, spot_scene):
    plain = cr.load_scene("configs/scenes/spot.toml")
    frame = cr.render(ctx, plain, resolution=(8, 8))
    assert not any("TEX" in o for o in frame.variant.shade_options)
    textured = cr.render(ctx, spot_scene, resolution=(8, 8))
    assert "-DTEXTURED" in textured.variant.shade_options
    assert "-DTEX_FILTER=4" in textured.variant.shade_options  # trilinear alone


def test_filter_errors_fall_on_the_grazing_plane(ctx):
    """Against the 64-spp reference (the pixels' true average): nearest, bilinear,
    trilinear, anisotropic, in falling order of error."""
    scene = cr.load_scene("configs/scenes/grazing_plane.toml")
    res = (36, 64)
    truth = reference.render(scene, resolution=res, spp=64).color
    err = {}
    for f in ("nearest", "bilinear", "trilinear", "aniso"):
        color = cr.render(ctx, scene, resolution=res, filter=f).color
        # alpha differs on the horizon row only through coverage: compare rgb
        err[f] = np.sqrt(((color[..., :3] - truth[..., :3]) ** 2).mean())
    assert err["nearest"] > err["bilinear"] > err["trilinear"] > err["aniso"], err


@pytest.mark.parametrize("name", ["spot_textured", "grazing_plane", "mapped_shapes",
                                  "teapot_two_part"])
def test_textured_scenes_render_finite(ctx, name):
    frame = cr.render(ctx, cr.load_scene(f"configs/scenes/{name}.toml"), resolution=(36, 64))
    assert np.isfinite(frame.color).all()
    assert (frame.tri_id >= 0).mean() > 0.1


def test_every_filter_through_the_cli(tmp_path):
    for f in ("nearest", "bilinear", "nearest_mip", "bilinear_mip", "trilinear", "aniso"):
        out = tmp_path / f"{f}.png"
        assert main(["render", "configs/scenes/grazing_plane.toml", "-o", str(out),
                     "--resolution", "48x27", "--filter", f]) == 0
        assert out.stat().st_size > 0


def test_texture_without_uvs_or_mapping_is_an_error():
    tex = cr.Texture(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="has no texture coordinates; give the material a"):
        cr.Mesh(cr.meshes.icosphere(1), cr.Material(texture=tex))


def write(tmp_path, material: str):
    path = tmp_path / "s.toml"
    path.write_text('[[meshes]]\nprimitive = "uv_sphere"\n[meshes.material]\n' + material)
    return path


@pytest.mark.parametrize(("material", "message"), [
    ('texture = { file = "nope.png" }', r"texture.file: texture file not found"),
    ('texture = { pattern = "stripes" }', r"pattern: 'stripes' is not one of"),
    ('texture = { pattern = "checker", file = "a.png" }', "exactly one of 'file' or 'pattern'"),
    ('texture = { pattern = "checker", wrap = "tile" }', r"wrap: 'tile' is not one of"),
    ('texture = { pattern = "checker", params = { cells = 0 } }', "cells: expected a positive"),
    ('texture = { pattern = "checker", scale = 2 }', r"texture: unknown key 'scale'"),
    ('filter = "cubic"', r"material.filter: 'cubic' is not one of"),
    ('mapping = { projection = "conical" }', r"mapping.projection: 'conical' is not one of"),
    ('mapping = { projection = "planar", ray = "normal" }', "'projection' replaces"),
    ('mapping = { surface = "sphere", radius = -1 }', "mapping.radius"),
    ('mapping = { surface = "sphere", spin = 1 }', r"mapping: unknown key 'spin'"),
    ("max_aniso = 100", "max_aniso"),
])
def test_texture_and_mapping_errors_in_scene_files(tmp_path, material, message):
    with pytest.raises((ValueError, FileNotFoundError), match=message):
        cr.load_scene(write(tmp_path, material))


def test_scene_file_texture_and_mapping(ctx, tmp_path):
    scene = cr.load_scene(write(tmp_path, 'texture = { pattern = "zone_plate", params = '
                                '{ size = 64 }, wrap = ["clamp", "mirror"], mip_filter = '
                                '"lanczos" }\nmapping = { surface = "box", ray = "normal", '
                                'size = [2, 2, 2], per_pixel = false }\nfilter = "aniso"\n'))
    material = scene.meshes[0].material
    assert material.texture.wrap == ("clamp", "mirror")
    assert material.texture.mip_filter == "lanczos"
    assert material.mapping.surface == "box" and not material.mapping.per_pixel
    assert material.filter == "aniso"
    frame = cr.render(ctx, dataclasses.replace(scene, camera=cr.Camera(eye=(0, 0, 4))),
                      resolution=(16, 16))
    assert np.isfinite(frame.color).all()


def textured_cylinder(per_pixel: bool, filter: str = "bilinear", segments: int = 32
                      ) -> cr.Scene:
    tex = cr.Texture(cr.textures.checkerboard(128, 8))
    mat = cr.Material(base_color=(1, 1, 1), texture=tex, filter=filter,
                      mapping=Mapping.projection("cylindrical", radius=1.0, height=2.0,
                                                 per_pixel=per_pixel))
    return cr.Scene((cr.Mesh(cr.meshes.cylinder(segments=segments, caps=False), mat),),
                    camera=cr.Camera(eye=(0.0, 0.5, 3.5)),
                    lights=(cr.Light(direction=(0, 0, -1)),))


@pytest.mark.parametrize("per_pixel", [True, False])
@pytest.mark.parametrize("transformed", [False, True])
def test_mapped_render_matches_reference(ctx, per_pixel, transformed):
    scene = textured_cylinder(per_pixel)
    if transformed:  # the checker repeated twice around, shifted and turned, on part of
        mesh = scene.meshes[0]  # the cylinder (the seam still handled per vertex)
        mapping = dataclasses.replace(mesh.material.mapping, angle_range=(20.0, 300.0),
                                      height_range=(-0.8, 0.9))
        material = dataclasses.replace(mesh.material, uv_scale=(2.0, 1.0),
                                       uv_offset=(0.1, 0.0), uv_rotation=10.0,
                                       mapping=mapping)
        scene = dataclasses.replace(scene, meshes=(dataclasses.replace(
            mesh, material=material),))
    res = (64, 64)
    got = cr.render(ctx, scene, resolution=res)
    ref = reference.render(scene, resolution=res)
    same = (got.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    assert same.sum() > 1000
    err = np.abs(got.color - ref.color)[same]
    # Weights move ~1e-3 under snapping; across a checker edge the colour jumps by
    # 0.85 over one texel (~0.5 px here): a few pixels on edges, nothing more.
    assert (err > 0.02).mean() < 0.02
    assert np.median(err) < 1e-3


def test_per_vertex_and_per_pixel_mapping_differ_on_coarse_meshes(ctx):
    """Per-vertex mapping interpolates s linearly across each facet of the cylinder;
    per pixel it follows the true angle."""
    res = (64, 64)
    pixel = cr.render(ctx, textured_cylinder(True, segments=6), resolution=res)
    vertex = cr.render(ctx, textured_cylinder(False, segments=6), resolution=res)
    covered = pixel.tri_id >= 0
    assert np.abs(pixel.color - vertex.color)[covered].max() > 0.2


def test_level_of_detail_has_no_spike_at_the_seam_in_a_render(ctx):
    """A texture whose levels have distinct constant values shows the level chosen per
    pixel; along the cylinder's seam the level stays that of its neighbours."""
    size = 64
    levels = tuple(np.full((size >> k, size >> k, 1), float(k), np.float32)
                   for k in range(7))
    tex = cr.Texture(levels[0], levels=levels)
    scene = textured_cylinder(True, "trilinear")
    mesh = scene.meshes[0]
    # Look at the seam (s = 0 lies along the reference direction, +z).
    scene = dataclasses.replace(
        scene, meshes=(dataclasses.replace(mesh, material=dataclasses.replace(
            mesh.material, texture=tex, ambient=1.0, diffuse=0.0, specular=0.0)),))
    frame = cr.render(ctx, scene, resolution=(48, 48))
    lod = frame.color[..., 0]
    covered = frame.tri_id >= 0
    rows = covered.any(axis=1)
    middle = lod[rows][:, 18:30]
    row_spread = middle.max(axis=1) - middle.min(axis=1)
    assert row_spread.max() < 0.5  # a spike would reach the last level (6)


def level_probe(size: int = 256) -> cr.Texture:
    """A texture whose level k is the constant (k / (n - 1), 0, 0): under trilinear
    filtering a pixel's red value is the level of detail the shader chose, / (n - 1)."""
    n = int(np.log2(size)) + 1
    levels = [np.tile(np.array([k / (n - 1), 0.0, 0.0], np.float32),
                      (size >> k, size >> k, 1)) for k in range(n)]
    return cr.Texture(levels[0], levels=tuple(levels), wrap="repeat")


@pytest.mark.parametrize("interpolation", ["perspective", "screen"])
@pytest.mark.parametrize("coordinates", ["mesh uv", "per-pixel mapping"])
def test_level_of_detail_follows_the_coordinates_actually_sampled(ctx, scalar_ctx,
                                                                  interpolation, coordinates):
    size = 256
    # not affine, so the kernel maps it per pixel; centred off the plane, its seam
    # (behind the centre's reference) and poles lie away from the plane
    mapping = None if coordinates == "mesh uv" else Mapping.projection(
        "spherical", radius=4.0, center=(0.0, -3.0, 10.0), reference=(0.0, 0.0, -1.0))
    # the sphere's coordinates change slowly over the plane: scaled up, mid-pyramid levels
    scale = (1.0, 1.0) if mapping is None else (24.0, 24.0)
    material = cr.Material(base_color=(1, 1, 1), ambient=1.0, diffuse=0.0, specular=0.0,
                           texture=level_probe(size), mapping=mapping, filter="trilinear",
                           uv_scale=scale)
    plane = cr.Mesh(cr.meshes.plane((4.0, 8.0)), material)
    scene = cr.Scene((plane,), camera=cr.Camera(eye=(0.0, 1.0, 5.0), target=(0.0, 0.0, -3.0),
                                                fov_y=60))
    n_levels = int(np.log2(size)) + 1
    for context in (ctx, scalar_ctx):
        frame = cr.render(context, scene, resolution=(60, 80), interpolation=interpolation,
                          outputs=("color", "tri_id", "uv"))
        lod = frame.color[..., 0] * (n_levels - 1)
        # finite differences of the coordinates the shader sampled (central, one pixel)
        uv = frame.uv.astype(np.float64) * size
        dx = (uv[1:-1, 2:] - uv[1:-1, :-2]) / 2
        dy = (uv[2:, 1:-1] - uv[:-2, 1:-1]) / 2
        rho = np.sqrt(0.5 * ((dx ** 2).sum(-1) + (dy ** 2).sum(-1)))
        with np.errstate(divide="ignore"):
            expected = np.log2(rho)
        t = frame.tri_id
        inner = (t[1:-1, 1:-1] >= 0) & (t[1:-1, 2:] == t[1:-1, :-2]) & (
            t[2:, 1:-1] == t[:-2, 1:-1]) & (t[1:-1, 2:] == t[1:-1, 1:-1]) & (
            t[2:, 1:-1] == t[1:-1, 1:-1])
        inner &= (expected > 0.2) & (expected < n_levels - 1.2)  # not clamped
        assert inner.sum() > 500
        error = np.abs(lod[1:-1, 1:-1] - expected)[inner]
        # Central differences over a pixel differ from the derivative by the coordinates'
        # curvature (perspective) and texels' float32 rounding: well within 0.1 level.
        assert np.percentile(error, 99) < 0.1, (interpolation, coordinates, error.max())
    uber = cr.render(ctx, scene, resolution=(60, 80), interpolation=interpolation,
                     ubershader=True)
    assert np.abs(uber.color - frame.color).max() < 1e-5  # the same levels at run time


FACING = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]])  # y-up -> z


def fence_scene(alpha_mode: str = "mask", eight_bit: bool = False) -> cr.Scene:
    """A fence (a texture whose alpha is 1 on every other band of 4 texels, 0 between)
    in front of a red wall; `eight_bit`: the texture as uint8 (16-bit unorm texels)."""
    fence = np.ones((16, 16, 4), np.float32)
    fence[:, :, 3] = (np.arange(16)[None, :] // 4) % 2
    if eight_bit:
        fence = (fence * 255).astype(np.uint8)
    front = cr.Mesh(cr.meshes.plane((2.0, 2.0)), cr.Material(
        base_color=(1, 1, 1), texture=cr.Texture(fence, wrap="clamp"), filter="bilinear",
        alpha_mode=alpha_mode, alpha_cutoff=0.5), transform=FACING, name="fence")
    wall = FACING.copy()
    wall[2, 3] = -1.0
    back = cr.Mesh(cr.meshes.plane((6.0, 6.0)), cr.Material(base_color=(0.9, 0.1, 0.1)),
                   transform=wall, name="wall")
    return cr.Scene((front, back), camera=cr.Camera(eye=(0.3, 0.2, 3.0), fov_y=50),
                    lights=(cr.Light(direction=(0, 0, -1)),))


@pytest.mark.parametrize("eight_bit", [False, True])
def test_cut_outs_show_what_lies_behind_as_the_reference_does(ctx, eight_bit):
    res = (48, 64)
    got = cr.render(ctx, fence_scene(eight_bit=eight_bit), resolution=res,
                    outputs=("color", "tri_id", "mesh_id"))
    ref = reference.render(fence_scene(eight_bit=eight_bit), resolution=res)
    assert got.variant.cutouts and got.variant.unorm_texels == eight_bit
    assert ("-DTEXELS_UNORM16" in got.variant.raster.build_options) == eight_bit
    fence = got.mesh_id == 0
    wall = got.mesh_id == 1
    # inside the fence's square both show: bands of fence, the wall between them
    assert fence.sum() > 200 and wall.sum() > 200
    inner = away_from_edges(ref.tri_id)
    # the alpha test agrees with the reference's except where a band edge passes within
    # snapping distance of a pixel centre (away_from_edges excludes those)
    assert (got.tri_id[inner] == ref.tri_id[inner]).all()
    assert np.abs(got.color[inner] - ref.color[inner]).max() < 5e-3
    opaque = cr.render(ctx, fence_scene("opaque"), resolution=res, outputs=("mesh_id",))
    assert (opaque.mesh_id == 0).sum() > fence.sum() + 100  # the whole square


def test_cut_outs_in_both_raster_kernels_and_the_ubershader(ctx):
    from clraster.frame.assemble import scene_buffers
    from clraster.frame.clock import StageClock
    from clraster.frame.raster import raster_surface, rasterize_to_device
    from clraster.frame.variant import variant_for
    from clraster.frame.vertex import run_vertex

    scene = fence_scene()
    key = variant_for(scene, RenderOptions())
    buffers, _ = scene_buffers(ctx, scene, key)
    vertex = run_vertex(scene, buffers.arrays, (40, 40))
    ids = [rasterize_to_device(ctx, vertex.clip, buffers.arrays.flat.faces, 40, 40,
                               dataclasses.replace(key.raster, stamp_lanes=lanes), StageClock(),
                               surface=raster_surface(buffers, key)).read(ctx).tri_id
           for lanes in (4, 0)]
    assert np.array_equal(ids[0], ids[1])
    uber = cr.render(ctx, scene, resolution=(40, 40), ubershader=True)
    assert np.array_equal(uber.tri_id, ids[0])


def _alpha_ramp_scene(alpha: np.ndarray | None, opacity: float,
                      texture: cr.Texture | None = None) -> cr.Scene:
    """A masked quad (vertex alpha `alpha` per corner, or None) facing the camera over
    a red wall; the quad spans x in [-1, 1], left corners first."""
    quad = cr.MeshData(vertices=np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0.0]]),
                       faces=np.array([[0, 1, 2], [0, 2, 3]]),
                       uv=np.array([[0, 1], [1, 1], [1, 0], [0, 0.0]]),
                       colors=None if alpha is None else np.column_stack(
                           [np.ones((4, 3)), alpha]))
    front = cr.Mesh(quad, cr.Material(base_color=(1, 1, 1), texture=texture,
                                      filter="bilinear", alpha_mode="mask", alpha_cutoff=0.5,
                                      opacity=opacity), name="quad")
    wall = cr.Mesh(cr.meshes.plane((8.0, 8.0)), cr.Material(base_color=(0.9, 0.1, 0.1)),
                   transform=np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, -1.0],
                                       [0, 0, 0, 1]]), name="wall")
    return cr.Scene((front, wall), camera=cr.Camera(eye=(0.0, 0.0, 2.5), fov_y=60),
                    lights=(cr.Light(direction=(0, 0, -1)),))


@pytest.mark.parametrize("opacity", [0.4, 0.6])
def test_a_masked_material_without_a_texture_is_cut_by_its_opacity(ctx, opacity):
    """opacity 0.4 < cutoff 0.5: the quad is not there (glTF's MASK with a factor alpha
    below the cutoff); 0.6: it is, and no alpha test is compiled for it."""
    scene = _alpha_ramp_scene(None, opacity)
    got = cr.render(ctx, scene, resolution=(32, 32), outputs=("mesh_id",))
    ref = reference.render(scene, resolution=(32, 32))
    quad = np.isin(ref.tri_id, [0, 1])
    if opacity < 0.5:
        assert got.variant.cutouts and not (got.mesh_id == 0).any() and not quad.any()
    else:
        inner = away_from_edges(ref.tri_id)
        assert not got.variant.cutouts and (got.mesh_id == 0).sum() > 200
        assert np.array_equal((got.mesh_id == 0)[inner], quad[inner])


@pytest.mark.parametrize("textured", [False, True])
def test_vertex_alpha_cuts_a_masked_surface_as_the_reference_does(ctx, textured):
    """alpha = opacity x texture alpha x vertex alpha: corner alphas 0 on the left, 1 on
    the right at opacity 1 cut the quad's left half (the ramp crosses 0.5 half-way,
    between pixel centres); a texture of alpha 0.8 moves the edge to alpha 0.625.
    Both raster kernels agree with each other exactly and with the reference away from
    the triangles' edges (where snapping may move a pixel centre across)."""
    from clraster.frame.assemble import scene_buffers
    from clraster.frame.clock import StageClock
    from clraster.frame.raster import raster_surface, rasterize_to_device
    from clraster.frame.variant import variant_for
    from clraster.frame.vertex import run_vertex

    texture = cr.Texture(np.full((4, 4, 4), 0.8, np.float32)) if textured else None
    scene = _alpha_ramp_scene(np.array([0.0, 1.0, 1.0, 0.0]), 1.0, texture)
    res = (40, 40)
    ref = reference.render(scene, resolution=res)
    ref_quad = np.isin(ref.tri_id, [0, 1])
    inner = away_from_edges(ref.tri_id)
    key = variant_for(scene, RenderOptions())
    assert key.cutouts and key.cutout_vertex_alpha and key.cutout_textures == textured
    buffers, _ = scene_buffers(ctx, scene, key)
    vertex = run_vertex(scene, buffers.arrays, res)
    ids = [rasterize_to_device(ctx, vertex.clip, buffers.arrays.flat.faces, *res,
                               dataclasses.replace(key.raster, stamp_lanes=lanes), StageClock(),
                               surface=raster_surface(buffers, key)).read(ctx).tri_id
           for lanes in (ctx.policy.stamp_lanes or 4, 0)]
    assert np.array_equal(ids[0], ids[1])
    assert np.array_equal(np.isin(ids[0], [0, 1])[inner], ref_quad[inner])
    # the quad fills columns of the frame; what is kept lies right of where alpha reaches
    # the cutoff: half-way untextured, 0.625 of the way with the texture's 0.8
    cols = np.flatnonzero(ref_quad.any(axis=0))
    kept = np.flatnonzero(ref_quad[res[0] // 2])
    full = cr.render(ctx, _alpha_ramp_scene(None, 1.0), resolution=res, outputs=("mesh_id",))
    span = np.flatnonzero(full.mesh_id[res[0] // 2] == 0)
    share = 0.625 if textured else 0.5
    assert cols.size and abs(kept[0] - (span[0] + share * span.size)) <= 1.5
    got = cr.render(ctx, scene, resolution=res, outputs=("tri_id",))
    assert np.array_equal(got.tri_id, ids[0])


def test_a_mesh_culls_its_own_back_faces(ctx):
    scene = fence_scene("opaque")
    seen_from_behind = dataclasses.replace(scene, camera=cr.Camera(eye=(0.0, 0.0, -3.0)))
    both = cr.render(ctx, seen_from_behind, resolution=(32, 32), outputs=("mesh_id",))
    single = dataclasses.replace(seen_from_behind, meshes=tuple(
        dataclasses.replace(m, cull="back") for m in seen_from_behind.meshes))
    culled = cr.render(ctx, single, resolution=(32, 32), outputs=("mesh_id",))
    assert (both.mesh_id >= 0).sum() > 500 and (culled.mesh_id == -1).all()
    ref = reference.render(single, resolution=(32, 32))
    assert (ref.tri_id == -1).all()


def test_alpha_is_averaged_premultiplied_down_the_pyramid():
    image = np.zeros((2, 2, 4), np.float32)
    image[0, 0] = [1.0, 0.0, 0.0, 1.0]   # one opaque red texel, three transparent green
    image[1:, :, 1] = 1.0
    image[0, 1, 1] = 1.0
    top = cr.Texture(image).levels[1][0, 0]
    assert np.allclose(top, [1.0, 0.0, 0.0, 0.25])  # red stays red, a quarter covered


def test_cut_outs_need_per_vertex_coordinates():
    with pytest.raises(ValueError, match="'mask' needs per-vertex texture coordinates"):
        cr.Material(texture=cr.Texture(np.ones((2, 2, 4))), alpha_mode="mask",
                    mapping=Mapping.projection("spherical"))


def tilted_plane(*textures: cr.Texture, filter: str = "trilinear") -> cr.Scene:
    """Planes side by side under ambient light alone, one a texture, seen at a slant so
    that a frame reads every level of their pyramids."""
    meshes = []
    for k, texture in enumerate(textures):
        place = np.eye(4)
        place[0, 3] = 2.2 * k - 1.1 * (len(textures) - 1)
        meshes.append(cr.Mesh(cr.meshes.plane((2.0, 8.0)), cr.Material(
            base_color=(1, 1, 1), ambient=1.0, diffuse=0.0, specular=0.0, texture=texture,
            filter=filter, uv_scale=(4.0, 16.0)), transform=place))
    return cr.Scene(tuple(meshes), camera=cr.Camera(eye=(0.0, 0.8, 4.5), target=(0.0, 0.0, -2.0),
                                                    fov_y=55))


@pytest.mark.parametrize("filter", ["nearest", "bilinear", "trilinear", "aniso"])
def test_8bit_textures_are_read_as_16bit_unorm_as_exactly_as_their_source(ctx, filter):
    image = np.random.default_rng(5).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    eight = cr.Texture(image)
    floats = cr.Texture(image.astype(np.float32) / 255)
    assert eight.source_bits == 8 and eight.unorm16_exact
    assert floats.source_bits is None and not floats.unorm16_exact
    fast = cr.render(ctx, tilted_plane(eight, filter=filter), resolution=(60, 80))
    kept = cr.render(ctx, tilted_plane(floats, filter=filter), resolution=(60, 80))
    assert fast.variant.unorm_texels and not kept.variant.unorm_texels
    covered = fast.tri_id >= 0
    assert covered.mean() > 0.3 and np.array_equal(fast.tri_id, kept.tri_id)
    error = np.abs(fast.color - kept.color)[covered].max()
    if filter in ("nearest", "bilinear"):
        # level 0 alone: an 8-bit linear value k / 255 is 257 k / 65535, the same number;
        # the two float32 roundings of it and the filter's sums differ by a few ulps
        assert error < 5e-7
    else:
        # the levels above are averages, rounded to the nearest 1 / 65535: at most half
        # of that (7.6e-6) in any filter's weighted mean of them
        assert 1e-7 < error < 8e-6


def test_float_textures_and_pyramids_past_0_to_1_keep_float_texels(ctx):
    checker = (cr.textures.checkerboard(64, 8, ((1, 1, 1), (0, 0, 0))) * 255).astype(np.uint8)
    eight = cr.Texture(checker)
    # an 8-bit level 0 with levels above given as floats, one of them past 1
    levels = [lv.copy() for lv in eight.levels]
    levels[2][0, 0] = 1.5
    authored = cr.Texture(checker, levels=tuple(levels))
    assert authored.source_bits == 8 and not authored.unorm16_exact
    hdr = cr.Texture(np.full((8, 8, 3), 4.0, np.float32))
    for scene in (tilted_plane(authored), tilted_plane(eight, hdr)):
        frame = cr.render(ctx, scene, resolution=(30, 40), outputs=("color", "mesh_id"))
        assert not frame.variant.unorm_texels  # one texture past [0, 1]: every one float
    # the float atlas keeps the HDR texels' 4.0 (unorm would have clamped them to 1)
    assert np.allclose(frame.color[frame.mesh_id == 1][:, :3], 4.0, rtol=1e-6)
    assert cr.render(ctx, tilted_plane(eight), resolution=(30, 40)).variant.unorm_texels
