"""Scenes: TOML loading and its errors, mesh files through trimesh, primitives."""
from __future__ import annotations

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
