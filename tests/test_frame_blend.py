"""Transparency (alpha_mode "blend"): transparent surfaces laid over the opaque ones in
depth order per pixel whatever the submission order, against the float64 reference,
on every raster form and tile size."""

from __future__ import annotations

import dataclasses
import io
import itertools
from pathlib import Path

import numpy as np
import pytest
from gltf_builder import QUAD_FACES, QUAD_UV, QUAD_VERTICES, GltfBuilder
from PIL import Image

import clraster as cr
from clraster import reference
from clraster.conformance.harness import SNAP_MARGIN_PX
from clraster.frame.render import check_memory
from clraster.scene.flatten import flatten

ROOT = Path(__file__).resolve().parents[1]


def quad(z_left: float, z_right: float, color, opacity: float, *, x=(-0.8, 0.8),
         y=(-0.8, 0.8), mode: str = "blend", **material) -> cr.Mesh:
    """A quad from x[0] to x[1], its depth from z_left to z_right (quads of opposite
    slopes intersect)."""
    v = np.array([[x[0], y[0], z_left], [x[1], y[0], z_right], [x[1], y[1], z_right],
                  [x[0], y[1], z_left]], float)
    return cr.Mesh(cr.MeshData(v, np.array([[0, 1, 2], [0, 2, 3]])),
                   cr.Material(base_color=color, alpha_mode=mode, opacity=opacity, **material))


def glass_scene(order=(0, 1, 2, 3)) -> cr.Scene:
    """An opaque wall, two transparent planes crossing each other in front of it and a
    transparent sphere in front of them all (its far side a layer too), lit."""
    sphere = cr.Mesh(cr.meshes.icosphere(2).transformed(np.diag([0.3, 0.3, 0.3, 1.0])
                                                        @ _translate(0.2, 0.1, 0.9)),
                     cr.Material(base_color=(0.9, 0.9, 0.2), alpha_mode="blend", opacity=0.4))
    meshes = [quad(-1.0, -1.0, (0.2, 0.3, 0.9), 1.0, x=(-1.5, 1.5), y=(-1.5, 1.5), mode="opaque"),
              quad(-0.5, 0.5, (1.0, 0.1, 0.1), 0.5), quad(0.5, -0.5, (0.1, 1.0, 0.1), 0.6),
              sphere]
    return cr.Scene(tuple(meshes[i] for i in order), camera=cr.Camera(eye=(0.3, 0.4, 4), fov_y=40),
                    lights=(cr.Light(direction=(-0.3, -0.5, -1)),))


def decided(scene: cr.Scene, res: tuple[int, int]) -> np.ndarray:
    """The pixel centres farther than snapping's margin from every face's edges (each
    face alone, as the layers see them): elsewhere a centre on or near an edge may be
    a face's in one renderer and not in the other, as in every raster test."""
    flat = flatten(scene, normals=False, uv=False)
    clip = np.column_stack([flat.positions, np.ones(len(flat.positions))]) \
        @ scene.camera.view_proj(res).T
    sure = np.ones(res, bool)
    for t in range(len(flat.faces)):
        sure &= reference.rasterize(clip, flat.faces[[t]], res, snap_px=SNAP_MARGIN_PX).decided
    return sure


def _translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def _contexts(ctx):
    """A context for each raster kernel: the stamps of each width, and a pixel a
    work-item."""
    out = []
    for lanes in (0, 4, 8, 16):
        c = cr.Context(ctx.device)
        c.policy = dataclasses.replace(c.policy, stamp_lanes=lanes)
        out.append(c)
    return out


def test_layers_match_reference_on_every_raster_form_and_tile(ctx):
    scene = glass_scene()
    res = (40, 56)
    ref = reference.render(scene, resolution=res)
    sure = decided(scene, res)
    assert sure.mean() > 0.9
    for context, tile in itertools.product(_contexts(ctx), (4, 16, 64)):
        got = cr.render(context, scene, resolution=res, tile_size=tile)
        assert got.dropped_layers == 0
        # the float32 lighting of up to 5 surfaces laid over each other: 5e-3 as one's
        err = np.abs(got.color - ref.color).max(axis=-1)
        assert err[sure].max() < 5e-3, (context.policy, tile)


def test_submission_order_does_not_matter(ctx):
    """Every order of the four meshes gives the same picture: depth decides."""
    res = (32, 40)
    first = cr.render(ctx, glass_scene(), resolution=res).color
    for order in itertools.permutations(range(4)):
        got = cr.render(ctx, glass_scene(order), resolution=res).color
        assert np.abs(got - first).max() < 1e-5, order


def test_intersecting_planes_swap_where_they_cross(ctx):
    """Left of the crossing the green plane is in front, right of it the red: what a
    renderer sorting whole objects back to front cannot draw."""
    meshes = (quad(-1.0, -1.0, (0.0, 0.0, 1.0), 1.0, x=(-2, 2), y=(-2, 2), mode="opaque"),
              quad(-0.5, 0.5, (1.0, 0.0, 0.0), 0.5), quad(0.5, -0.5, (0.0, 1.0, 0.0), 0.5))
    unlit = [dataclasses.replace(m, material=dataclasses.replace(
        m.material, ambient=1.0, diffuse=0.0, specular=0.0)) for m in meshes]
    scene = cr.Scene(tuple(unlit), camera=cr.Camera(eye=(0, 0, 4), fov_y=40), lights=())
    got = cr.render(ctx, scene, resolution=(30, 60))
    left, right = got.color[15, 25], got.color[15, 34]  # mirror images of each other
    # blue, then red at 0.5, then green at 0.5 on the left; the other way on the right
    assert np.allclose(left[:3], [0.25, 0.5, 0.25], atol=1e-5)
    assert np.allclose(right[:3], [0.5, 0.25, 0.25], atol=1e-5)


@pytest.mark.parametrize("layers", [1, 2, 3])
def test_past_the_layers_the_farthest_are_dropped_and_counted(ctx, layers):
    """Three transparent planes over the wall: with fewer layers, the nearest are kept
    (as the reference keeps them) and the pixels that lost some are counted."""
    meshes = (quad(-1.0, -1.0, (0.2, 0.2, 0.9), 1.0, x=(-2, 2), y=(-2, 2), mode="opaque"),
              quad(-0.3, -0.3, (1.0, 0.0, 0.0), 0.5), quad(0.0, 0.0, (0.0, 1.0, 0.0), 0.5),
              quad(0.3, 0.3, (1.0, 1.0, 1.0), 0.5))
    scene = cr.Scene(meshes, camera=cr.Camera(eye=(0, 0, 4), fov_y=40), lights=())
    res = (24, 32)
    got = cr.render(ctx, scene, resolution=res, layers=layers)
    ref = reference.render(scene, resolution=res, layers=layers)
    all_three = reference.render(scene, resolution=res, layers=3)
    sure = decided(scene, res)
    assert sure.mean() > 0.8
    assert np.abs(got.color - ref.color)[sure].max() < 1e-5  # unlit: float32 blending
    if layers < 3:
        assert got.dropped_layers > 100
        assert np.abs(got.color - all_three.color).max() > 0.05
    else:
        assert got.dropped_layers == 0


def test_other_channels_are_the_opaque_surfaces(ctx):
    scene = glass_scene()
    res = (24, 32)
    outputs = ("color", "depth", "tri_id", "normal")
    got = cr.render(ctx, scene, resolution=res, outputs=outputs)
    opaque = cr.Scene(scene.meshes[:1], camera=scene.camera, lights=scene.lights)
    alone = cr.render(ctx, opaque, resolution=res, outputs=outputs[1:])
    assert np.array_equal(got.tri_id, alone.tri_id) and np.array_equal(got.depth, alone.depth)


def test_supersampled_transparency_matches_reference(ctx):
    scene = glass_scene()
    res = (16, 20)
    got = cr.render(ctx, scene, resolution=res, spp=4)
    ref = reference.render(scene, resolution=res, spp=4)
    # one of 4 samples may see another surface at an edge (1/4 of a step of at most 1)
    assert np.abs(got.color - ref.color).max() < 0.25 + 5e-3
    assert np.median(np.abs(got.color - ref.color)) < 1e-5


def test_a_gltf_blend_material_blends_its_texture_alpha(ctx, tmp_path):
    """glTF's BLEND: alpha = the base colour factor's alpha times the texture's; a half
    transparent texture over an opaque background quad, against the reference."""
    gltf = GltfBuilder()
    texels = np.zeros((8, 8, 4), np.uint8)
    texels[..., 0] = 255
    texels[..., 3] = np.where(np.arange(8)[None, :] < 4, 255, 64)  # left opaque, right thin
    buffer = io.BytesIO()
    Image.fromarray(texels, "RGBA").save(buffer, "PNG")
    mat = gltf.material(alphaMode="BLEND", doubleSided=True, pbrMetallicRoughness={
        "baseColorFactor": [1.0, 1.0, 1.0, 0.8],
        "baseColorTexture": {"index": gltf.texture(gltf.image(buffer.getvalue()))}})
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, uv=QUAD_UV, material=mat))
    (glass,) = cr.load_gltf(gltf.write(tmp_path / "glass.glb"))
    assert glass.material.alpha_mode == "blend" and glass.material.opacity == pytest.approx(0.8)
    wall = quad(-0.5, -0.5, (0.1, 0.9, 0.1), 1.0, x=(-3, 3), y=(-3, 3), mode="opaque")
    scene = cr.Scene((glass, wall), camera=cr.Camera(eye=(0, 0, 3), fov_y=45), lights=())
    res = (32, 32)
    got = cr.render(ctx, scene, resolution=res)
    ref = reference.render(scene, resolution=res)
    # texture alpha: bilinear at level 0 in both; float32 texels and weights
    sure = decided(scene, res)
    assert sure.mean() > 0.9
    assert np.abs(got.color - ref.color)[sure].max() < 1e-3
    row = got.color[16]
    opaque_side, thin_side = row[12], row[20]
    assert opaque_side[0] > thin_side[0] and opaque_side[1] < thin_side[1]


KHRONOS_ALPHA_TEST = ROOT / "data" / "alpha_blend_mode_test" / "AlphaBlendModeTest.glb"


def _red_and_green(color: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of the sample's red crosses and of its green checks: both are pure
    hues (red about (0.8, 0.05, 0.05), green (0.05, 0.6, 0.05) lit); the marble, the
    grey labels and the black text have no channel that far above the others."""
    r, g, b = color[..., 0], color[..., 1], color[..., 2]
    return (r > 0.4) & (g < 0.2) & (b < 0.2), (g > 0.3) & (r < 0.2) & (b < 0.2)


def test_khronos_alpha_blend_mode_test_shows_both_checks(ctx):
    """Khronos's AlphaBlendModeTest as its author made it (data/alpha_blend_mode_test):
    beside "Opaque" a green check of alpha 0 covers a red cross (an opaque material
    ignores alpha), beside "Blend" a red cross of alpha 0 covers a green check (a
    blended one lets it through). A camera on the two labels sees two checks and no
    cross, in clraster and in the reference; with either decal's mode swapped the
    cross shows, so the counts see what they claim to."""
    with pytest.warns(UserWarning, match="metallic-roughness"):
        meshes = cr.load_gltf(KHRONOS_ALPHA_TEST)
    modes = {m.name.rsplit("/", 1)[-1]: m.material.alpha_mode for m in meshes}
    assert modes["DecalBlend"] == "blend" and modes["DecalOpaque"] == "opaque"
    res = (96, 384)  # the labels at x -3.3 to -0.9 on the model's front ledge

    def labels(swapped: str = "") -> cr.Scene:
        own = tuple(dataclasses.replace(m, material=dataclasses.replace(
            m.material, alpha_mode={"blend": "opaque", "opaque": "blend"}[m.material.alpha_mode]))
            if swapped and m.name.endswith(swapped) else m for m in meshes)
        camera = cr.Camera(eye=(-2.1, 1.6, 2.2), target=(-2.1, 0.0, 0.42), fov_y=14)
        return cr.Scene(own, camera=camera, lights=(cr.Light(direction=(0.2, -0.3, -1)),))

    for color in (cr.render(ctx, labels(), resolution=res).color,
                  reference.render(labels(), resolution=res).color):
        red, green = _red_and_green(np.asarray(color))
        assert not red.any()
        # each check is some 200 pixels at this size
        assert green[:, :192].sum() > 100 and green[:, 192:].sum() > 100
    for decal, half in (("DecalOpaque", slice(0, 192)), ("DecalBlend", slice(192, 384))):
        red, green = _red_and_green(cr.render(ctx, labels(decal), resolution=res).color)
        assert red[:, half].sum() > 100 and green[:, half].sum() < 20


@pytest.mark.parametrize(("factor_alpha", "corner_alpha", "seen"), [
    (0.3, None, False), (0.8, None, True), (0.8, (1.0, 0.4, 0.4, 1.0), "left")])
def test_a_gltf_mask_multiplies_the_factor_and_color_0(ctx, tmp_path, factor_alpha,
                                                       corner_alpha, seen):
    """glTF's MASK without a texture: alpha = the factor's times COLOR_0's, against
    alphaCutoff 0.5: a factor of 0.3 cuts the whole quad (it was drawn opaque), 0.8 keeps
    it, and COLOR_0's alpha 1 on the left, 0.4 on the right keeps the part where 0.8
    times it reaches 0.5 (the left 62.5% of the quad, which fills x 3 to 29 of the
    frame: to x 19), as the reference does."""
    gltf = GltfBuilder()
    mat = gltf.material(alphaMode="MASK", alphaCutoff=0.5, doubleSided=True,
                        pbrMetallicRoughness={"baseColorFactor": [1.0, 1.0, 1.0, factor_alpha]})
    colors = None if corner_alpha is None else np.column_stack(
        [np.ones((4, 3)), corner_alpha]).astype(np.float32)
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, colors=colors, material=mat))
    (cut,) = cr.load_gltf(gltf.write(tmp_path / "cut.glb"))
    assert cut.material.alpha_mode == "mask" and cut.material.opacity == pytest.approx(
        factor_alpha)
    wall = quad(-0.5, -0.5, (0.1, 0.9, 0.1), 1.0, x=(-3, 3), y=(-3, 3), mode="opaque")
    scene = cr.Scene((cut, wall), camera=cr.Camera(eye=(0, 0, 3), fov_y=45), lights=())
    res = (32, 32)
    got = cr.render(ctx, scene, resolution=res, outputs=("mesh_id", "tri_id"))
    ref = reference.render(scene, resolution=res)
    shown = got.mesh_id == 0
    sure = decided(scene, res)
    assert np.array_equal(shown[sure], np.isin(ref.tri_id, [0, 1])[sure])
    if seen is False:
        assert not shown.any()
    elif seen is True:
        assert shown.sum() > 100
    else:  # the left part only
        cols = np.flatnonzero(shown.any(axis=0))
        assert shown.sum() > 50 and 17 <= cols.max() <= 20 and cols.min() <= 4


def test_bad_transparency_is_refused(ctx):
    with pytest.raises(ValueError, match="opacity: 0.5 needs alpha_mode 'mask' or 'blend'"):
        cr.Material(opacity=0.5)
    with pytest.raises(ValueError, match="opacity"):
        cr.Material(alpha_mode="blend", opacity=1.5)
    with pytest.raises(ValueError, match="msaa/aa: transparency"):
        cr.render(ctx, glass_scene(), resolution=(8, 8), msaa=4)
    with pytest.raises(ValueError, match="layers"):
        cr.render(ctx, glass_scene(), resolution=(8, 8), layers=0)


def test_a_scene_without_blending_builds_none_of_it(ctx):
    fresh = cr.Context(ctx.device)
    opaque = cr.Scene(glass_scene().meshes[:1], camera=cr.Camera(eye=(0, 0, 4)))
    frame = cr.render(fresh, opaque, resolution=(8, 8))
    assert frame.variant.layers == 0
    assert not any(b.kernel_file == "blend.cl" or "-DPEEL" in b.options for b in fresh.builds)


def test_layers_count_in_the_memory_a_frame_needs(ctx):
    """Each layer holds a visibility and a colour plane: a frame the device holds
    without transparency is refused, with the estimate, with 32 layers of it."""
    limit = ctx.device.global_mem_size
    side = int((0.8 * limit / 200) ** 0.5)  # the plain frame's 32 bytes a pixel fit
    check_memory(ctx, side, side, 1)
    with pytest.raises(MemoryError, match="32 transparent layers needs about"):
        check_memory(ctx, side, side, 1, layers=32)


def _with_vertex_alpha(scene: cr.Scene) -> cr.Scene:
    """The glass scene's ball with alpha falling from 1 at its top to 0.1 at its bottom
    (vertex alpha, as RGBA vertex colours give it)."""
    *rest, ball = scene.meshes
    y = ball.data.vertices[:, 1]
    alpha = np.interp(y, [y.min(), y.max()], [0.1, 1.0])
    rgba = np.column_stack([np.ones((len(y), 3)), alpha])
    return dataclasses.replace(scene, meshes=(*rest, dataclasses.replace(
        ball, data=dataclasses.replace(ball.data, colors=rgba))))


def test_vertex_alpha_multiplies_the_opacity(ctx):
    """A blended mesh's vertex alpha, interpolated with the shading's weights, times
    its material's opacity: against the reference, on both raster forms."""
    scene = _with_vertex_alpha(glass_scene())
    assert scene.meshes[-1].data.alpha is not None
    res = (40, 56)
    ref = reference.render(scene, resolution=res)
    plain = reference.render(glass_scene(), resolution=res)
    sure = decided(scene, res)
    # the alpha shows: the ball's lower half is far more transparent than without it
    assert np.abs(ref.color - plain.color)[sure].max() > 0.1
    for context in _contexts(ctx)[:2]:
        got = cr.render(context, scene, resolution=res)
        assert got.variant.vertex_alpha
        # as test_layers_match_reference_on_every_raster_form_and_tile: float32 lighting
        err = np.abs(got.color - ref.color).max(axis=-1)
        assert err[sure].max() < 5e-3, context.policy


def test_rgba_vertex_colours_give_alpha_from_the_files(tmp_path):
    """MeshData takes RGBA colours (the alpha apart); glTF's COLOR_0 and PLY's alpha
    channel are read; a file with opaque vertices has none."""
    data = cr.MeshData(QUAD_VERTICES, QUAD_FACES,
                       colors=np.column_stack([np.ones((4, 3)), [0.25, 0.5, 0.75, 1.0]]))
    assert data.colors.shape == (4, 3) and np.allclose(data.alpha, [0.25, 0.5, 0.75, 1.0])
    gltf = GltfBuilder()
    rgba = np.array([[1, 0, 0, 0.2], [0, 1, 0, 0.4], [0, 0, 1, 0.6], [1, 1, 1, 1.0]],
                    np.float32)
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, colors=rgba,
                             material=gltf.material(alphaMode="BLEND")))
    (mesh,) = cr.load_gltf(gltf.write(tmp_path / "rgba.glb"))
    order = np.lexsort(mesh.data.vertices.T)  # the loader may reorder the vertices
    expect = rgba[np.lexsort(QUAD_VERTICES.T)]
    assert np.allclose(mesh.data.alpha[order], expect[:, 3], atol=1 / 255)
    # COLOR_0 beside a material (trimesh keeps it apart from the material's visuals)
    assert np.allclose(mesh.data.colors[order], expect[:, :3], atol=1 / 255)
    import trimesh
    ply = tmp_path / "rgba.ply"
    colors = (rgba * 255).round().astype(np.uint8)
    trimesh.Trimesh(QUAD_VERTICES, QUAD_FACES, vertex_colors=colors, process=False).export(ply)
    assert np.allclose(cr.load_mesh(ply).alpha, colors[:, 3] / 255)
    colors[:, 3] = 255
    trimesh.Trimesh(QUAD_VERTICES, QUAD_FACES, vertex_colors=colors, process=False).export(ply)
    assert cr.load_mesh(ply).alpha is None


@pytest.mark.parametrize("alpha, message", [(np.full(4, 1.5), r"\[0, 1\]"),
                                            (np.ones(3), "alpha")])
def test_bad_vertex_alpha_is_refused(alpha, message):
    with pytest.raises(ValueError, match=message):
        cr.MeshData(QUAD_VERTICES, QUAD_FACES, alpha=alpha)
