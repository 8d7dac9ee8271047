"""glTF files as their authors make them, built in the tests (tests/gltf_builder.py):
every image kind decoded as OpenImageIO decodes it through both loaders, each
primitive with its own material, OPAQUE ignoring alpha, missing files named, normal
maps, TANGENT and emission read."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from gltf_builder import QUAD_FACES, QUAD_UV, QUAD_VERTICES, GltfBuilder
from PIL import Image

import clraster as cr
from clraster import reference
from clraster.scene.textures import srgb_to_linear

RGB = (np.random.default_rng(5).random((16, 16, 3)) * 255).astype(np.uint8)
IMAGE_KINDS = ("palette", "palette_alpha", "grey", "grey_alpha", "rgb16", "jpeg",
               "jpeg_cmyk")


def encoded(kind: str, folder: Path) -> tuple[bytes, str]:
    """An image of one kind as a file's bytes, and its MIME type."""
    buffer = io.BytesIO()
    if kind == "rgb16":  # PIL cannot write 16-bit RGB PNGs; OpenImageIO can
        file = folder / "rgb16.png"
        out = oiio.ImageOutput.create(str(file))
        out.open(str(file), oiio.ImageSpec(16, 16, 3, oiio.UINT16))
        out.write_image(RGB.astype(np.uint16) * 257 + 100)
        out.close()
        return file.read_bytes(), "image/png"
    image = Image.fromarray(RGB)
    if kind.startswith("palette"):
        image = image.convert("P", palette=Image.Palette.ADAPTIVE, colors=16)
        options = {"transparency": 0} if kind == "palette_alpha" else {}
        image.save(buffer, "PNG", **options)
    elif kind.startswith("grey"):
        image.convert("LA" if kind == "grey_alpha" else "L").save(buffer, "PNG")
    else:
        (image.convert("CMYK") if kind == "jpeg_cmyk" else image).save(buffer, "JPEG",
                                                                        quality=95)
    return buffer.getvalue(), "image/jpeg" if kind.startswith("jpeg") else "image/png"


def textured_quad(folder: Path, data: bytes, mime: str, container: str,
                  **material: object) -> Path:
    """A quad whose base colour texture is the image: inside a GLB, or a file beside a
    .gltf."""
    gltf = GltfBuilder()
    suffix = ".jpg" if mime == "image/jpeg" else ".png"
    if container == "glb":
        image = gltf.image(data, mime)
    else:
        (folder / f"base{suffix}").write_bytes(data)
        image = gltf.image(uri=f"base{suffix}")
    mat = gltf.material(pbrMetallicRoughness={"baseColorTexture": {
        "index": gltf.texture(image)}}, **material)
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, uv=QUAD_UV, material=mat))
    return gltf.write(folder / f"quad.{container}")


@pytest.mark.parametrize("container", ["glb", "gltf"])
@pytest.mark.parametrize("kind", IMAGE_KINDS)
def test_every_image_kind_decodes_as_openimageio_does(tmp_path, kind, container):
    data, mime = encoded(kind, tmp_path)
    image_file = tmp_path / f"image{'.jpg' if mime == 'image/jpeg' else '.png'}"
    image_file.write_bytes(data)
    (mesh,) = cr.load_gltf(textured_quad(tmp_path, data, mime, container))
    from_gltf = mesh.material.texture.levels[0]
    # the scene-file loader's path: Texture.from_file, sRGB for 8- and 16-bit images
    from_file = cr.Texture.from_file(image_file).levels[0]
    assert from_gltf.shape == from_file.shape and np.array_equal(from_gltf, from_file)
    if kind.startswith("palette"):
        # the colours, not the palette indices (the Duck rendered black)
        expected = srgb_to_linear(np.asarray(Image.open(image_file).convert("RGB")) / 255)
        assert np.allclose(from_gltf[..., :3], expected, atol=1e-6)
        assert from_gltf.shape[2] == (4 if kind == "palette_alpha" else 3)
    if kind == "grey_alpha":
        assert from_gltf.shape[2] == 2
    if kind == "rgb16":  # all 16 bits kept
        expected = srgb_to_linear((RGB.astype(np.float64) * 257 + 100) / 65535)
        assert np.allclose(from_gltf, expected, atol=1e-6)


def test_a_scene_file_and_a_gltf_give_the_same_image(ctx, tmp_path):
    data, mime = encoded("palette", tmp_path)
    gltf_path = textured_quad(tmp_path, data, mime, "gltf", doubleSided=True)
    camera = '[camera]\neye = [0.0, 0.0, 3.0]\ntarget = [0.0, 0.0, 0.0]\n'
    (tmp_path / "a.toml").write_text(f'{camera}[[meshes]]\nfile = "quad.gltf"\n')
    from_gltf = cr.render(ctx, cr.load_scene(tmp_path / "a.toml"), resolution=(32, 32))
    (mesh,) = cr.load_gltf(gltf_path)
    scene = cr.Scene((mesh,), camera=cr.Camera(eye=(0, 0, 3)))
    assert np.array_equal(cr.render(ctx, scene, resolution=(32, 32)).color, from_gltf.color)
    assert from_gltf.color[..., :3].max() > 0.3  # textured, not black


def test_each_primitive_has_its_own_material_named_or_not(tmp_path):
    gltf = GltfBuilder()
    red = gltf.material(pbrMetallicRoughness={"baseColorFactor": [1, 0, 0, 1]})
    green = gltf.material(pbrMetallicRoughness={"baseColorFactor": [0, 1, 0, 1]})
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, material=red),
              gltf.primitive(QUAD_VERTICES + [0, 0, 1], QUAD_FACES, material=green),
              name="two")
    gltf.mesh(gltf.primitive(QUAD_VERTICES - [0, 0, 1], QUAD_FACES))  # no material
    meshes = cr.load_gltf(gltf.write(tmp_path / "three.glb"))
    by_depth = sorted(meshes, key=lambda m: m.data.vertices[0, 2])
    assert [m.material.base_color for m in by_depth] == [(1, 1, 1), (1, 0, 0), (0, 1, 0)]


def rgba_texture_with_clear_texels() -> np.ndarray:
    """Light grey everywhere; alpha 0 on a quarter of the texels, in 4x4 blocks."""
    rgba = np.full((64, 64, 4), 0.7, np.float32)
    block = (np.arange(64) // 4) % 2
    rgba[..., 3] = 1.0 - (block[:, None] & block[None, :])
    return rgba


@pytest.mark.parametrize("filter", ["nearest", "bilinear", "nearest_mip", "bilinear_mip",
                                    "trilinear", "aniso"])
def test_opaque_ignores_alpha_in_every_filter_and_both_kernels(ctx, scalar_ctx, filter):
    """An OPAQUE material with RGBA texels of alpha 0 shows their colour at every mip
    level, exactly as the same texture without alpha; a mask cuts them out."""
    rgba = rgba_texture_with_clear_texels()
    plane = cr.meshes.plane((40.0, 40.0))  # far across the view: every level is read
    camera = cr.Camera(eye=(0.0, 0.6, 3.0), target=(0.0, 0.0, -6.0), far=100.0)

    def frame(context, image, **material):
        mesh = cr.Mesh(plane, cr.Material(texture=cr.Texture(image), filter=filter,
                                          **material))
        return cr.render(context, cr.Scene((mesh,), camera=camera), resolution=(48, 64))
    for context in (ctx, scalar_ctx):
        opaque = frame(context, rgba)
        assert np.array_equal(opaque.color, frame(context, rgba[..., :3]).color)
        seen = opaque.tri_id >= 0
        assert seen.sum() > 1000
        assert opaque.color[..., 0][seen].min() > 0.02  # no black squares anywhere
    masked = frame(ctx, rgba, alpha_mode="mask")
    cut = (opaque.tri_id >= 0) & (masked.tri_id < 0)
    assert 0.1 < cut.sum() / seen.sum() < 0.4  # a quarter of the texels, seen aliased


def test_a_missing_buffer_or_image_is_an_error_naming_it(tmp_path):
    data, mime = encoded("palette", tmp_path)
    path = textured_quad(tmp_path, data, mime, "gltf")
    (tmp_path / "base.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"images\[0\] names .*base\.png, which is "
                                                "missing"):
        cr.load_gltf(path)
    (tmp_path / "base.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match=r"base\.png: cannot be read as an image"):
        cr.load_gltf(path)
    (tmp_path / "quad.bin").unlink()
    with pytest.raises(FileNotFoundError, match=r"buffers\[0\] names .*quad\.bin, which is "
                                                "missing"):
        cr.load_gltf(path)


def test_normal_map_emission_and_tangents_are_read(tmp_path):
    gltf = GltfBuilder()
    flat_normal = np.full((4, 4, 3), [128, 128, 255], np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(flat_normal).save(buffer, "PNG")
    normal = gltf.texture(gltf.image(buffer.getvalue()))
    glow = gltf.texture(gltf.image(buffer.getvalue()))
    mat = gltf.material(normalTexture={"index": normal, "scale": 0.5},
                        emissiveFactor=[1.0, 0.5, 0.0], emissiveTexture={"index": glow},
                        extensions={"KHR_materials_emissive_strength":
                                    {"emissiveStrength": 2.0}})
    tangents = np.tile([[0.0, 1.0, 0.0, -1.0]], (4, 1))
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, uv=QUAD_UV,
                             normals=np.tile([[0.0, 0.0, 1.0]], (4, 1)), tangents=tangents,
                             material=mat))
    (mesh,) = cr.load_gltf(gltf.write(tmp_path / "maps.glb"))
    m = mesh.material
    assert m.normal_scale == 0.5 and m.emissive == (2.0, 1.0, 0.0)
    # a normal map is data: linear; an emissive texture colour: sRGB
    assert np.allclose(m.normal_texture.levels[0][0, 0], flat_normal[0, 0] / 255)
    assert np.allclose(m.emissive_texture.levels[0][0, 0],
                       srgb_to_linear(flat_normal[0, 0] / 255))
    assert np.array_equal(mesh.data.tangents, tangents)


def test_gltf_materials_reported_and_untextured_primitives(tmp_path):
    gltf = GltfBuilder()
    buffer = io.BytesIO()
    Image.fromarray(RGB).save(buffer, "PNG")
    mat = gltf.material(name="painted", alphaMode="BLEND", occlusionTexture={"index": 0},
                        pbrMetallicRoughness={"baseColorTexture": {"index": gltf.texture(
                            gltf.image(buffer.getvalue()))}, "metallicFactor": 0.2})
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, material=mat))  # no TEXCOORD_0
    with pytest.warns(UserWarning) as caught:
        (mesh,) = cr.load_gltf(gltf.write(tmp_path / "report.gltf"))
    message = str(caught[0].message)
    for feature in ("metallic-roughness (painted)", "occlusion maps (painted)",
                    "textures on primitives without TEXCOORD_0 (painted)"):
        assert feature in message
    assert "BLEND" not in message  # blended, as transparency (tests/test_frame_blend.py)
    assert mesh.material.texture is None and mesh.material.alpha_mode == "blend"


def test_normal_mapped_gltf_renders_its_bumps(ctx, tmp_path):
    """The bumps pattern as a glTF normal map: Phong shows it (the quad's shading
    varies), and the image matches the reference."""
    gltf = GltfBuilder()
    file = tmp_path / "bumps.png"
    Image.fromarray((cr.textures.bumps(64, 2, 0.6) * 255 + 0.5).astype(np.uint8)).save(file)
    mat = gltf.material(normalTexture={"index": gltf.texture(gltf.image(uri="bumps.png"))},
                        doubleSided=True)
    gltf.mesh(gltf.primitive(QUAD_VERTICES, QUAD_FACES, uv=QUAD_UV, material=mat))
    (mesh,) = cr.load_gltf(gltf.write(tmp_path / "bumps.gltf"))
    scene = cr.Scene((dataclasses.replace(mesh, material=dataclasses.replace(
        mesh.material, filter="bilinear")),), camera=cr.Camera(eye=(0, 0, 3)),
        lights=(cr.Light(direction=(-0.6, -0.3, -1.0)),))
    got = cr.render(ctx, scene, resolution=(48, 48))
    ref = reference.render(scene, resolution=(48, 48))
    inside = (got.tri_id >= 0) & (got.tri_id == ref.tri_id)
    assert inside.sum() > 900
    assert np.ptp(got.color[..., 0][inside]) > 0.3  # bumps, not a flat quad
    # float32 against float64 coordinates move a lookup by ~1e-5 texel; the map's
    # steepest texels change the normal by ~0.02 per texel there
    assert np.abs(got.color - ref.color)[inside].max() < 0.02
