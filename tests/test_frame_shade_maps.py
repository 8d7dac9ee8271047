"""Normal maps and emission: the tangent frames, both shading kernels against the
reference, the map's orientation, emission in every shading mode, and a variant
without them compiling none of their code."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import clraster as cr
from clraster import reference
from clraster.scene.normals import vertex_tangents

RES = (48, 64)


@pytest.fixture(scope="module")
def mapped_scene() -> cr.Scene:
    return cr.load_scene("configs/scenes/normal_mapped.toml")


def test_tangents_follow_the_texture_and_flip_where_it_is_mirrored():
    plane = cr.meshes.plane((2.0, 2.0))  # in xz, s along +x, t along +z, normal +y
    normals = np.tile([0.0, 1.0, 0.0], (len(plane.vertices), 1))
    frames = vertex_tangents(plane.vertices, plane.faces, normals, plane.uv)
    # up the texture (decreasing t) is -z = normal x tangent: right-handed, w = +1
    assert np.allclose(frames, [1.0, 0.0, 0.0, 1.0])
    mirrored_uv = plane.uv * [-1.0, 1.0]
    assert np.allclose(vertex_tangents(plane.vertices, plane.faces, normals, mirrored_uv),
                       [-1.0, 0.0, 0.0, -1.0])
    sphere = cr.meshes.uv_sphere(1.0, 32, 16)
    n = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    t = vertex_tangents(sphere.vertices, sphere.faces, n, sphere.uv)
    assert np.allclose(np.linalg.norm(t[:, :3], axis=1), 1.0)
    assert np.abs((t[:, :3] * n).sum(axis=1)).max() < 1e-9
    # a mirroring transform turns the handedness with the winding
    data = dataclasses.replace(plane, tangents=frames)
    moved = data.transformed(np.diag([-1.0, 1.0, 1.0, 1.0]))
    assert np.allclose(moved.tangents, [-1.0, 0.0, 0.0, -1.0])


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_maps_match_the_reference_in_both_kernels(ctx, scalar_ctx, shading):
    """A normal map, an emissive texture and a highlight, magnified (a texel about a
    pixel, where level 0 bilinear is the right lookup), against the float64 oracle."""
    scene = lit_quad(cr.Texture(cr.textures.bumps(64, 2, 0.8)), (-0.3, -0.5, -1.0),
                     emissive=(0.2, 0.1, 0.0),
                     emissive_texture=cr.Texture(cr.textures.zone_plate(32)))
    scene = dataclasses.replace(scene, meshes=(dataclasses.replace(
        scene.meshes[0], material=dataclasses.replace(scene.meshes[0].material,
                                                      specular=0.5)),))
    res = (96, 128)
    ref = reference.render(scene, resolution=res, shading=shading)
    for context in (ctx, scalar_ctx):
        with pytest.warns(UserWarning, match="normal maps") if shading != "phong" \
                else warnings.catch_warnings():
            got = cr.render(context, scene, resolution=res, shading=shading)
        same = (got.tri_id == ref.tri_id) & (ref.tri_id >= 0)
        assert same.sum() > 5000
        err = np.abs(got.color - ref.color)[same]
        # As for base colour textures (test_frame_shade_texturing): snapping moves the
        # weights by ~1e-3, so the lookups by ~1e-3 of the coordinates; the domes'
        # rims turn the normal fast, and the highlight (shininess 32) multiplies that.
        assert err.max() < 0.02
        assert np.quantile(err, 0.99) < 3e-3


def lit_quad(normal_texture: cr.Texture | None, light: tuple[float, float, float],
             **material) -> cr.Scene:
    """A quad facing +z, its texture upright, lit by one directional light."""
    quad = cr.meshes.plane((2.0, 2.0)).transformed(
        np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]]))
    mat = cr.Material(base_color=(1, 1, 1), ambient=0.0, diffuse=1.0, specular=0.0,
                      normal_texture=normal_texture, filter="bilinear", **material)
    return cr.Scene((cr.Mesh(quad, mat),), camera=cr.Camera(eye=(0, 0, 3)),
                    lights=(cr.Light(direction=light),))


@pytest.mark.parametrize("light, brighter", [((-1.0, 0.0, -0.4), "right"),
                                             ((0.0, -1.0, -0.4), "top")])
def test_a_dome_is_lit_on_the_side_facing_the_light(ctx, light, brighter):
    """glTF's convention: the map's +x along s, +y towards the image's top row. A dome
    lit from the right is brighter on its right half; from above, on its top half."""
    dome = cr.Texture(cr.textures.bumps(64, 1, 0.8))
    for render in (lambda s: cr.render(ctx, s, resolution=(64, 64)),
                   lambda s: reference.render(s, resolution=(64, 64))):
        c = render(lit_quad(dome, light)).color[..., 0]
        halves = {"right": (c[20:44, 32:46].mean(), c[20:44, 18:32].mean()),
                  "top": (c[18:32, 20:44].mean(), c[32:46, 20:44].mean())}
        lit, shaded = halves[brighter]
        assert lit > shaded + 0.2


def test_a_flat_map_changes_nothing_and_scale_zero_flattens(ctx):
    flat = cr.Texture(np.full((8, 8, 3), [0.5, 0.5, 1.0], np.float32))
    light = (-0.3, -0.5, -1.0)
    plain = cr.render(ctx, lit_quad(None, light), resolution=RES).color
    # a map of (0.5, 0.5, 1): the normal itself, to float32 rounding of the frame
    assert np.abs(cr.render(ctx, lit_quad(flat, light), resolution=RES).color
                  - plain).max() < 1e-6
    bumpy = cr.Texture(cr.textures.bumps(64, 2, 0.8))
    assert np.abs(cr.render(ctx, lit_quad(bumpy, light, normal_scale=0.0),
                            resolution=RES).color - plain).max() < 1e-6
    assert np.abs(cr.render(ctx, lit_quad(bumpy, light), resolution=RES).color
                  - plain).max() > 0.2


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_emission_adds_in_every_shading_mode(ctx, shading):
    checker = cr.Texture(cr.textures.checkerboard(32, 4, ((1, 1, 1), (0, 0, 0))))
    scene = lit_quad(None, (-0.3, -0.5, -1.0))
    glowing = dataclasses.replace(scene, meshes=(dataclasses.replace(
        scene.meshes[0], material=dataclasses.replace(
            scene.meshes[0].material, emissive=(0.5, 0.25, 0.0),
            emissive_texture=checker)),))
    base = cr.render(ctx, scene, resolution=RES, shading=shading)
    lit = cr.render(ctx, glowing, resolution=RES, shading=shading)
    inside = base.tri_id >= 0
    added = (lit.color - base.color)[..., :3][inside]
    # the emission, times the checker's 1 or 0 (texels straddled by a pixel blend)
    white = added[:, 0] > 0.49
    assert 0.3 < white.mean() < 0.7
    assert np.allclose(added[white], [0.5, 0.25, 0.0], atol=2e-3)
    ref = reference.render(glowing, resolution=RES, shading=shading)
    same = inside & (ref.tri_id == lit.tri_id)
    assert np.quantile(np.abs(lit.color - ref.color)[same], 0.95) < 1e-3


def test_a_scene_without_maps_compiles_none_of_them(ctx, mapped_scene):
    plain = cr.render(ctx, cr.load_scene("configs/scenes/spot_textured.toml"),
                      resolution=(8, 8)).variant.shade_options
    assert not {"-DNORMAL_MAP", "-DEMISSION", "-DEMISSIVE_MAP"} & set(plain)
    mapped = cr.render(ctx, mapped_scene, resolution=(8, 8)).variant.shade_options
    assert {"-DNORMAL_MAP", "-DEMISSION", "-DEMISSIVE_MAP"} <= set(mapped)
    with pytest.warns(UserWarning, match="need per-pixel lighting"):
        gouraud = cr.render(ctx, mapped_scene, resolution=(8, 8), shading="gouraud")
    assert "-DNORMAL_MAP" not in gouraud.variant.shade_options


def test_maps_need_per_vertex_coordinates():
    mapping = cr.Mapping.projection("spherical", per_pixel=True)
    bumps = cr.Texture(cr.textures.bumps(16, 1))
    with pytest.raises(ValueError, match="normal_texture: a normal map needs per-vertex"):
        cr.Material(texture=bumps, normal_texture=bumps, mapping=mapping)
    with pytest.raises(ValueError, match="material.emissive: .* must not be negative"):
        cr.Material(emissive=(-1.0, 0.0, 0.0))
