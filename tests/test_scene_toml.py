"""Scenes: TOML loading and its errors, mesh files through trimesh, primitives."""

from __future__ import annotations

import copy
import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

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
    ('[camera]\nfov_y = "wide"\n' + MESH,
     r'camera.fov_y: expected a number, got "wide" \(a string\)'),
    ("[camera]\nnear = 5\nfar = 1\n" + MESH, r"camera: need 0 < near < far"),
    ('[[lights]]\ntype = "spot"\n' + MESH,
     r"lights\[0\].type: 'spot' is not one of 'point', 'directional'"),
    ("[[lights]]\ncolor = [1, 1]\n" + MESH,
     r"lights\[0\].color: expected an array of 3 numbers, got \[1, 1\]"),
    ("[[lights]]\nintensity = -2\n" + MESH, r"lights\[0\].intensity: expected .* >= 0, got -2"),
    ("lights = 3\n" + MESH, r": lights: expected an array of tables, got 3 \(an integer\)"),
    ('[[meshes]]\nfile = "nope.obj"\n', r"meshes\[0\].file: mesh file not found: .*nope.obj"),
    ('[[meshes]]\nprimitive = "cone"\n', r"meshes\[0\].primitive: 'cone' is not one of"),
    ('[[meshes]]\nprimitive = "box"\nfile = "a.obj"\n', "exactly one of 'file' or 'primitive'"),
    (MESH + "material = { colour = [1, 0, 0] }\n", r"material: unknown key 'colour'"),
    (MESH + 'material = { base_color = "red" }\n',
     r'meshes\[0\].material.base_color: expected an array of 3 numbers, got "red" \(a string\)'),
    (MESH + "material = { specular = -1 }\n",
     r"meshes\[0\].material.specular: expected a finite number >= 0, got -1"),
    (MESH + "material = { mapping = { projection = \"conic\" } }\n",
     r"material.mapping.projection: 'conic' is not one of 'planar'"),
    (MESH + "material = { mapping = { projection = \"planar\", size = [1, 0, 1] } }\n",
     r"material.mapping.size\[1\]: expected a finite number > 0, got 0"),
    (MESH + 'material = { texture = { pattern = "checker", params = { cells = "many" } } }\n',
     r'material.texture.params.cells: expected an integer, got "many"'),
    (MESH + 'material = { texture = { pattern = "checker", wrap = "tile" } }\n',
     r"material.texture.wrap: 'tile' is not one of 'repeat'"),
    (MESH + "params = { radius = 2 }\n",
     r"meshes\[0\].params: unknown key 'radius' \(allowed: size\)"),
    ('[[meshes]]\nprimitive = "torus"\nparams = { major_radius = "big" }\n',
     r'meshes\[0\].params.major_radius: expected a number, got "big" \(a string\)'),
    ('[[meshes]]\nprimitive = "torus"\nparams = { major_radius = -1.0 }\n',
     r"meshes\[0\].params.major_radius: expected a finite number > 0, got -1.0"),
    ('[[meshes]]\nprimitive = "torus"\nparams = { radius = 1.0 }\n',
     r"params: unknown key 'radius' \(allowed: major_radius, minor_radius, rings, segments\)"),
    ('[[meshes]]\nprimitive = "uv_sphere"\nparams = { segments = 2 }\n',
     r"params.segments: expected an integer >= 3, got 2"),
    (MESH + "transform = { shear = 1 }\n", r"transform: unknown key 'shear'"),
    (MESH + "transform = { scale = 0.0 }\n",
     r"meshes\[0\].transform.scale: every factor must be finite and non-zero"),
    (MESH + "transform = { rotate = [0, 0, 0, 90] }\n", r"transform.rotate: the axis must not"),
    (MESH + "normal_weighting = \"max\"\n", r"meshes\[0\].normal_weighting: 'max' is not one of"),
    (MESH + "crease_angle = 270\n", r"meshes\[0\].crease_angle: 270 must be from 0 to 180"),
    (MESH + "name = 7\n", r"meshes\[0\].name: expected a string, got 7 \(an integer\)"),
    ("background = [0, 0, 0]\n" + MESH, r": background: expected an array of 4 numbers"),
    ("resolution = [1, 2]\n" + MESH, r"unknown key 'resolution'"),
    ("[camera\n", "not valid TOML"),
])
def test_scene_errors_name_file_key_value_and_allowed(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises((ValueError, FileNotFoundError), match=message) as error:
        cr.load_scene(path)
    assert str(error.value).startswith(str(path))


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


# ---------------------------------------------------------------------------
# Fuzz: a valid scene with one value replaced, one key added or one key removed.

BASE_SCENE = {
    "background": [0.1, 0.1, 0.1, 1.0],
    "camera": {"eye": [0.0, 1.0, 4.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0],
               "fov_y": 40.0, "near": 0.1, "far": 50.0},
    "lights": [{"type": "directional", "direction": [-1.0, -1.0, -1.0], "intensity": 0.8},
               {"type": "point", "position": [2.0, 3.0, 2.0], "color": [1.0, 0.9, 0.8]}],
    "meshes": [
        {"primitive": "uv_sphere", "params": {"radius": 1.0, "segments": 8, "rings": 4},
         "name": "ball", "normal_weighting": "angle", "crease_angle": 40.0,
         "transform": {"scale": [1.0, 2.0, 1.0], "rotate": [[0, 1, 0, 30]],
                       "translate": [0.0, 1.0, 0.0]},
         "material": {"base_color": [0.8, 0.2, 0.2], "shininess": 16.0, "filter": "aniso",
                      "max_aniso": 4.0, "lod_bias": 0.5,
                      "texture": {"pattern": "checker", "params": {"size": 16, "cells": 4},
                                  "wrap": ["repeat", "clamp"], "mip_filter": "lanczos"},
                      "mapping": {"surface": "cylinder", "ray": "normal", "radius": 1.0,
                                  "height": 2.0, "axis": [0.0, 1.0, 0.0], "per_pixel": False}}},
        {"file": "tri.obj", "material": {"mapping": {"projection": "planar",
                                                      "size": [2.0, 2.0, 1.0]},
                                         "texture": {"pattern": "zone_plate",
                                                     "params": {"size": 8, "frequency": 0.3}}}},
    ],
}
OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def toml_text(doc: dict) -> str:
    """A minimal TOML writer for the fuzz: tables, arrays of tables and inline values."""
    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else "inf" if v > 0 else "-inf"
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + "}"
        return str(v)

    lines = [f"{json.dumps(k)} = {value(v)}" for k, v in doc.items()
             if not isinstance(v, dict) and not (isinstance(v, list) and v
                                                 and all(isinstance(t, dict) for t in v))]
    for key, v in doc.items():
        if isinstance(v, dict):
            lines += [f"[{json.dumps(key)}]"] + [f"{json.dumps(k)} = {value(x)}"
                                                 for k, x in v.items()]
        elif isinstance(v, list) and v and all(isinstance(t, dict) for t in v):
            for table in v:
                lines += [f"[[{json.dumps(key)}]]"] + [f"{json.dumps(k)} = {value(x)}"
                                                       for k, x in table.items()]
    return "\n".join(lines) + "\n"


def key_paths(node, prefix=()) -> list[tuple]:
    paths = [prefix] if prefix else []
    children = node.items() if isinstance(node, dict) else \
        enumerate(node) if isinstance(node, list) else ()
    for k, child in children:
        paths += key_paths(child, (*prefix, k))
    return paths


PATHS = key_paths(BASE_SCENE)
WRONG_VALUES = st.one_of(
    st.text(max_size=6), st.booleans(), st.integers(-3, 20), st.just(2**62),
    st.floats(width=64), st.lists(st.one_of(st.integers(-2, 2), st.floats(-2, 2),
                                            st.text(max_size=2)), max_size=5),
    st.dictionaries(st.sampled_from(["x", "radius", "file", "size"]), st.integers(0, 2),
                    max_size=2))
# Phrases of numpy, Python and trimesh internals that a scene file's author cannot act on.
INTERNALS = ("ufunc", "dtype", "could not convert", "unexpected keyword", "NoneType",
             "object is not", "has no attribute", "subscriptable", "unsupported operand",
             "invalid literal", "argument", "Traceback", "numpy")


@pytest.mark.filterwarnings("error")  # a numpy overflow warning is an unchecked value
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(path=st.sampled_from(PATHS), action=st.sampled_from(["replace", "add", "remove"]),
       new=WRONG_VALUES)
def test_fuzzed_scene_files_give_only_clraster_errors(tmp_path, path, action, new):
    doc = copy.deepcopy(BASE_SCENE)
    parent = functools.reduce(lambda node, k: node[k], path[:-1], doc)
    if action == "replace":
        parent[path[-1]] = new
    elif action == "remove":
        del parent[path[-1]]
    else:
        node = parent[path[-1]]
        if not isinstance(node, dict):
            return
        node["extra_key"] = new
    (tmp_path / "tri.obj").write_text(OBJ)
    scene_path = tmp_path / "fuzz.toml"
    scene_path.write_text(toml_text(doc))
    try:
        cr.load_scene(scene_path)
    except (ValueError, FileNotFoundError) as exc:
        message = str(exc)
        assert message.startswith(str(scene_path)), message
        # the message names the mutated top-level entry: `camera`, `lights[1]`, ...
        top = f"{path[0]}[{path[1]}]" if path[0] in ("lights", "meshes") and len(path) > 1 \
            else path[0]
        assert top in message, message
        assert not any(phrase in message for phrase in INTERNALS), message
        assert "\n" not in message, message
