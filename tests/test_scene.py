"""Scenes: TOML loading and its errors, mesh files through trimesh, primitives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

import clraster as cr
from clraster.assemble import assemble, variant_for

SCENES = sorted(Path("configs/scenes").glob("*.toml"))


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_example_scenes_load(path):
    scene = cr.load_scene(path)
    assert scene.meshes and all(len(m.data.faces) for m in scene.meshes)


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


@pytest.mark.parametrize("name", sorted(cr.meshes.PRIMITIVES))
def test_primitives_are_outward_and_finite(name):
    mesh = cr.meshes.PRIMITIVES[name]()
    assert np.isfinite(mesh.vertices).all() and len(mesh.faces) > 0
    fn = cr.geometry.face_normals(mesh.vertices, mesh.faces)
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


def write(tmp_path, text: str) -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


MESH = '[[meshes]]\nprimitive = "box"\n'


@pytest.mark.parametrize(("text", "message"), [
    ("[camera]\nfov = 40\n" + MESH, r"camera: unknown key 'fov' \(allowed: .*fov_y"),
    ("[[lights]]\ntype = \"spot\"\n" + MESH, r"lights\[0\]: light.kind: 'spot' is not one of"),
    ("[[lights]]\ncolor = [1, 1]\n" + MESH, r"lights\[0\]: light.color: expected shape \(3\)"),
    ('[[meshes]]\nfile = "nope.obj"\n', r"meshes\[0\].file: mesh file not found: .*nope.obj"),
    ('[[meshes]]\nprimitive = "cone"\n', r"meshes\[0\].primitive: 'cone' is not one of"),
    ('[[meshes]]\nprimitive = "box"\nfile = "a.obj"\n', "exactly one of 'file' or 'primitive'"),
    (MESH + "material = { colour = [1, 0, 0] }\n", r"material: unknown key 'colour'"),
    (MESH + "material = { specular = -1 }\n", r"material.specular: expected a finite number"),
    (MESH + "params = { radius = 2 }\n", r"meshes\[0\].params: .*radius"),
    (MESH + "transform = { shear = 1 }\n", r"transform: unknown key 'shear'"),
    (MESH + "normal_weighting = \"max\"\n", r"normal_weighting: 'max' is not one of"),
    ("resolution = [1, 2]\n" + MESH, r"unknown key 'resolution'"),
    ("[camera\n", "not valid TOML"),
])
def test_scene_errors_name_the_key(tmp_path, text, message):
    with pytest.raises((ValueError, FileNotFoundError), match=message):
        cr.load_scene(write(tmp_path, text))


def test_missing_scene_file():
    with pytest.raises(FileNotFoundError, match=r"scene file not found: .*absent.toml"):
        cr.load_scene("absent.toml")


@pytest.mark.parametrize("content", [b"v 1 2\nf 1 2 9\n", b"\x00\x01garbage", b""])
def test_malformed_mesh_files_fail_clearly(tmp_path, content):
    path = tmp_path / "bad.obj"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=r"bad.obj"):
        cr.load_mesh(path)


def test_transform_places_and_mirrors(tmp_path):
    scene = cr.load_scene(write(tmp_path, MESH + 'transform = { scale = [-2, 1, 1], '
                                'rotate = [0, 1, 0, 90], translate = [0, 5, 0] }\n'))
    arrays = assemble(scene, variant_for(scene, shading="flat", interpolation="perspective",
                                         specular_model="phong", cull="none", tile_size=16,
                                         spp=1))
    verts, faces = arrays.positions, arrays.faces
    assert np.allclose(verts.mean(axis=0), [0, 5, 0])
    assert np.allclose(np.ptp(verts, axis=0), [2, 2, 4])
    fn = cr.geometry.face_normals(verts, faces)
    centroid = verts[faces].mean(axis=1) - [0, 5, 0]
    assert ((fn * centroid).sum(axis=1) > 0).all()  # the mirror kept faces outward
