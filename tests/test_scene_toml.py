"""Scenes: TOML loading and its errors, mesh files through trimesh, primitives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import clraster as cr
from clraster.scene.flatten import flatten
from clraster.scene.normals import face_normals

SCENES = sorted(Path("configs/scenes").glob("*.toml"))


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_example_scenes_load(path):
    scene = cr.load_scene(path)
    assert scene.meshes and all(len(m.data.faces) for m in scene.meshes)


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


def test_transform_places_and_mirrors(tmp_path):
    scene = cr.load_scene(write(tmp_path, MESH + 'transform = { scale = [-2, 1, 1], '
                                'rotate = [0, 1, 0, 90], translate = [0, 5, 0] }\n'))
    flat = flatten(scene, normals=False, uv=False)
    verts, faces = flat.positions, flat.faces
    assert np.allclose(verts.mean(axis=0), [0, 5, 0])
    assert np.allclose(np.ptp(verts, axis=0), [2, 2, 4])
    fn = face_normals(verts, faces)
    centroid = verts[faces].mean(axis=1) - [0, 5, 0]
    assert ((fn * centroid).sum(axis=1) > 0).all()  # the mirror kept faces outward
