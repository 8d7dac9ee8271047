"""Scenes: TOML loading and its errors, mesh files through trimesh, primitives."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import trimesh

import clraster as cr
from clraster.scene.meshes import PRIMITIVES
from clraster.scene.normals import face_normals


def test_spot_loads_with_uvs_in_t_down_convention():
    mesh = cr.load_mesh("data/spot/spot_triangulated.obj")
    assert mesh.vertices.shape == (3225, 3) and mesh.faces.shape == (5856, 3)
    assert mesh.uv is not None and mesh.normals is None
    raw_v = np.array([[float(x) for x in line.split()[1:3]]
                      for line in Path("data/spot/spot_triangulated.obj").read_text().splitlines()
                      if line.startswith("vt ")])
    # Every loaded t is 1 - v of some vt line of the file.
    assert np.isin(np.round(1 - mesh.uv[:, 1], 6), np.round(raw_v[:, 1], 6)).all()


@pytest.mark.parametrize("ext", ["obj", "ply", "stl", "glb"])
def test_mesh_formats_round_trip(tmp_path, ext):
    source = cr.meshes.uv_sphere(segments=12, rings=6)
    tm = trimesh.Trimesh(source.vertices, source.faces, vertex_normals=source.normals,
                         process=False)
    if ext in ("obj", "glb"):
        tm.visual = trimesh.visual.TextureVisuals(uv=np.column_stack(
            [source.uv[:, 0], 1 - source.uv[:, 1]]))
    path = tmp_path / f"mesh.{ext}"
    tm.export(path)
    loaded = cr.load_mesh(path)
    assert len(loaded.faces) == len(source.faces)
    p = loaded.vertices[loaded.faces]
    q = source.vertices[source.faces]
    assert np.allclose(np.sort(p.reshape(-1, 9), axis=0), np.sort(q.reshape(-1, 9), axis=0),
                       atol=1e-5)
    if ext in ("obj", "glb"):
        assert loaded.uv is not None
        assert np.allclose(np.sort(loaded.uv, axis=0)[[0, -1]], np.sort(source.uv, axis=0)[[0, -1]],
                           atol=1e-5)
    if ext in ("obj", "ply", "glb"):
        assert loaded.normals is not None


@pytest.mark.parametrize("name", sorted(PRIMITIVES))
def test_primitives_are_outward_and_finite(name):
    mesh = PRIMITIVES[name]()
    assert np.isfinite(mesh.vertices).all() and len(mesh.faces) > 0
    fn = face_normals(mesh.vertices, mesh.faces)
    area = np.linalg.norm(fn, axis=1)
    assert (area > 0).all()
    centroid = mesh.vertices[mesh.faces].mean(axis=1)
    if name != "plane":  # closed shapes around the origin: normals point away from it
        outward = (fn * centroid).sum(axis=1) > 0
        if name == "torus":  # points from the tube's centre line instead
            ring = centroid * [1, 0, 1]
            ring /= np.linalg.norm(ring, axis=1, keepdims=True)
            outward = (fn * (centroid - ring)).sum(axis=1) > 0
        assert outward.all()
    else:
        assert (fn[:, 1] > 0).all()
    if mesh.uv is not None:
        assert ((mesh.uv >= 0) & (mesh.uv <= 1)).all()


def test_cylinder_uv_matches_its_parametrization():
    mesh = cr.meshes.cylinder(radius=2.0, height=3.0, segments=8, caps=False)
    angle = np.arctan2(mesh.vertices[:, 0], mesh.vertices[:, 2]) / (2 * np.pi)
    wrapped = (angle - mesh.uv[:, 0] + 0.5) % 1.0 - 0.5  # the seam has s = 0 and s = 1
    assert np.allclose(wrapped, 0, atol=1e-12)
    assert np.allclose(mesh.uv[:, 1], 0.5 - mesh.vertices[:, 1] / 3.0)


@pytest.mark.parametrize("content", [b"v 1 2\nf 1 2 9\n", b"\x00\x01garbage", b""])
def test_malformed_mesh_files_fail_clearly(tmp_path, content):
    path = tmp_path / "bad.obj"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=r"bad.obj"):
        cr.load_mesh(path)


def test_an_obj_in_latin_1_loads(tmp_path):
    """A comment in another encoding than UTF-8 (trimesh decodes it with
    charset-normalizer, a declared dependency)."""
    path = tmp_path / "latin.obj"
    path.write_bytes(b"# cr\xe9\xe9 par Blender\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert cr.load_mesh(path).faces.tolist() == [[0, 1, 2]]


def test_a_nan_vertex_names_the_file(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    with pytest.raises(ValueError, match=r"nan\.obj: vertices: all values must be finite"):
        cr.load_mesh(path)


@pytest.mark.parametrize("ext", ["ply", "obj", "glb"])
def test_vertex_colors_load_in_linear_light(tmp_path, ext):
    from clraster.scene.textures import srgb_to_linear

    box = trimesh.creation.box()
    colors = np.tile(np.array([[200, 50, 10, 255]], np.uint8), (len(box.vertices), 1))
    colors[0] = [10, 128, 255, 255]
    box.visual.vertex_colors = colors
    path = tmp_path / f"colored.{ext}"
    box.export(path)
    data = cr.load_mesh(path)
    rgb = colors[:, :3] / 255.0
    # glTF stores vertex colours linear; PLY and OBJ as sRGB-encoded bytes
    expected = rgb if ext == "glb" else srgb_to_linear(rgb)
    assert data.colors is not None
    assert np.allclose(data.colors, expected[:len(data.colors)], atol=1e-6)


def test_meshes_without_vertex_colors_have_none_and_bad_colors_are_refused():
    assert cr.load_mesh("data/bunny/stanford-bunny.obj").colors is None
    with pytest.raises(ValueError, match="colors: vertex colours must be >= 0"):
        cr.meshes.MeshData(np.eye(3), [[0, 1, 2]], colors=-np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"colors: expected shape \(3, 3\)"):
        cr.meshes.MeshData(np.eye(3), [[0, 1, 2]], colors=np.ones((2, 3)))


def patched_glb(path: Path, change) -> None:
    """Rewrite a GLB's JSON chunk with `change(doc)` (trimesh writes no samplers or
    texture transforms; real files have them)."""
    import json
    import struct

    data = path.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    change(doc)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    body = struct.pack("<I4s", len(text), b"JSON") + text + rest
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)


def test_gltf_materials_are_honoured_and_the_rest_reported(tmp_path):
    from PIL import Image
    from trimesh.visual.material import PBRMaterial

    rgba = np.zeros((8, 8, 4), np.uint8)
    rgba[..., :3] = 200
    rgba[:, ::2, 3] = 255  # a fence: every other column opaque
    material = PBRMaterial(name="fence", baseColorFactor=[255, 128, 64, 204],
                           baseColorTexture=Image.fromarray(rgba, "RGBA"), alphaMode="MASK",
                           alphaCutoff=0.4, doubleSided=False, metallicFactor=0.5,
                           emissiveFactor=[0.2, 0.0, 0.0])
    quad = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
                           process=False)
    quad.visual = trimesh.visual.TextureVisuals(uv=[[0, 0], [1, 0], [1, 1], [0, 1]],
                                                material=material)
    path = tmp_path / "fence.glb"
    quad.export(path)

    def add_sampler_and_transform(doc):
        doc["samplers"] = [{"wrapS": 33071, "wrapT": 33648, "minFilter": 9985}]
        doc["textures"][0]["sampler"] = 0
        doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] = {
            "KHR_texture_transform": {"offset": [0.5, 0.25], "rotation": np.pi / 2,
                                      "scale": [2.0, 3.0]}}
        doc["extensionsUsed"] = ["KHR_texture_transform"]
    patched_glb(path, add_sampler_and_transform)

    with pytest.warns(UserWarning, match=r"ignored .*metallic-roughness \(fence\)"):
        (mesh,) = cr.load_gltf(path)
    m = mesh.material
    assert np.allclose(m.emissive, [0.2, 0.0, 0.0])  # honoured now (issue 24)
    assert np.allclose(m.base_color, [1.0, 128 / 255, 64 / 255])
    assert m.texture.wrap == ("clamp", "mirror") and m.filter == "bilinear_mip"
    assert m.uv_offset == (0.5, 0.25) and m.uv_scale == (2.0, 3.0)
    assert np.isclose(m.uv_rotation, 90.0)
    # MASK: alpha = the factor's (0.8) times the texture's, against the file's cutoff
    assert m.alpha_mode == "mask" and np.isclose(m.alpha_cutoff, 0.4)
    assert np.isclose(m.opacity, 204 / 255)
    assert mesh.cull == "back"
    assert m.texture.levels[0][0, 0, 3] == 1.0 and m.texture.levels[0][0, 1, 3] == 0.0

    # In a scene file without a material table the file's own materials are used.
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(f'[[meshes]]\nfile = "{path.name}"\ntransform = {{ translate = '
                          '[0.0, 0.0, -1.0] }\n[camera]\neye = [0.5, 0.5, 2.0]\n'
                          'target = [0.5, 0.5, -1.0]\n')
    with pytest.warns(UserWarning):
        scene = cr.load_scene(scene_path)
    assert scene.meshes[0].material.alpha_mode == "mask"
    assert np.allclose(scene.meshes[0].transform[:3, 3], [0, 0, -1])
    # Rendered untransformed (the transform above clamps s past the last, transparent
    # column), the fence's gaps show the background: about half of the quad is left.
    untransformed = dataclasses.replace(m, uv_offset=(0.0, 0.0), uv_scale=(1.0, 1.0),
                                        uv_rotation=0.0)

    def covered(material) -> int:
        view = dataclasses.replace(scene, meshes=(dataclasses.replace(
            scene.meshes[0], material=material),))
        frame = cr.render(cr.Context(), view, resolution=(32, 32), outputs=("mesh_id",))
        return int((frame.mesh_id == 0).sum())
    fence = covered(untransformed)
    whole = covered(dataclasses.replace(untransformed, alpha_mode="opaque", opacity=1.0))
    assert whole > 100 and 0.3 < fence / whole < 0.7


def test_gltf_vertex_colors_come_with_the_meshes(tmp_path):
    box = trimesh.creation.box()
    box.visual.vertex_colors = np.tile(np.array([[255, 0, 0, 255]], np.uint8),
                                       (len(box.vertices), 1))
    box.export(tmp_path / "red.glb")
    (mesh,) = cr.load_gltf(tmp_path / "red.glb")
    assert mesh.data.colors is not None and np.allclose(mesh.data.colors, [1, 0, 0])
    assert mesh.material.texture is None


def test_first_use_order_names_vertices_as_the_faces_first_do_then_the_unused():
    from clraster.scene.flatten import first_use_order

    faces = np.array([[3, 1, 4], [1, 5, 9], [2, 6, 5]])
    assert first_use_order(faces, 10).tolist() == [3, 1, 4, 5, 9, 2, 6, 0, 7, 8]
    assert first_use_order(np.zeros((0, 3), np.int32), 3).tolist() == [0, 1, 2]


def test_flatten_renumbers_each_mesh_by_first_use_and_keeps_what_every_face_means():
    """flatten numbers a mesh's vertices in the order its faces first name them (their
    corners' memory then lies together), and every face, vertex colour, UV and polygon
    corner still names what the mesh's did; meshes stay in order, each its own block."""
    from clraster.scene.flatten import first_use_order, flatten
    from clraster.scene.polygons import triangulate

    rng = np.random.default_rng(3)
    sphere = PRIMITIVES["icosphere"](subdivisions=2)
    shuffle = rng.permutation(len(sphere.vertices))
    back = np.argsort(shuffle)
    shuffled = cr.MeshData(sphere.vertices[shuffle], back[sphere.faces],
                           colors=rng.random((len(sphere.vertices), 3)),
                           uv=rng.random((len(sphere.vertices), 2)))
    grid = np.array([[x, y, 0.0] for y in range(3) for x in range(3)], float)
    quads = [[4, 5, 8, 7], [0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6]]
    quad_faces, polygons = triangulate(grid, quads)
    quad_mesh = cr.MeshData(grid, quad_faces, polygons=polygons)
    scene = cr.Scene((cr.Mesh(shuffled), cr.Mesh(quad_mesh)))
    flat = flatten(scene, normals=False, uv=True, polygons=True)
    n0 = len(shuffled.vertices)
    assert flat.vertex_mesh.tolist() == [0] * n0 + [1] * len(grid)
    own = (flat.faces[:len(shuffled.faces)], flat.faces[len(shuffled.faces):] - n0)
    for faces, offset, data in ((own[0], 0, shuffled), (own[1], n0, quad_mesh)):
        assert first_use_order(faces, len(data.vertices)).tolist() == \
            list(range(len(data.vertices)))
        assert np.array_equal(flat.positions[faces + offset], data.vertices[data.faces])
    assert np.array_equal(flat.colors[own[0]], shuffled.colors[shuffled.faces])
    assert np.array_equal(flat.uv[own[0]], shuffled.uv[shuffled.faces])
    first_quad = flat.polygon_corners[len(shuffled.faces) * 3:]
    assert np.array_equal(flat.positions[first_quad], grid[polygons.corners])
