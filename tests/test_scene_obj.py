"""The bulk OBJ reader (scene/obj.py) against a line-by-line reading of the same files
written here, and against trimesh: every face form, negative indices, polygons,
colours, chunk boundaries anywhere, exact decimals, and errors naming the line."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import clraster as cr
from clraster.scene import obj
from clraster.scene.meshes import from_trimesh


def line_by_line(text: str) -> tuple[np.ndarray, list[list[tuple[int, int, int]]]]:
    """The positions and each face's (v, vt, vn) corners (0-based, -1 absent), read
    the plain way: the oracle."""
    v, counts, faces = [], [0, 0, 0], []
    for line in text.splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] in ("v", "vt", "vn"):
            counts[("v", "vt", "vn").index(fields[0])] += 1
            if fields[0] == "v":
                v.append([float(x) for x in fields[1:4]])
        elif fields[0] == "f":
            face = []
            for ref in fields[1:]:
                parts = [*ref.split("/"), "", ""][:3]
                face.append(tuple(
                    -1 if not p else int(p) - 1 if int(p) > 0 else counts[k] + int(p)
                    for k, p in enumerate(parts)))
            faces.append(face)
    return np.array(v), faces


def corners_of(mesh: cr.meshes.MeshData) -> np.ndarray:
    """Each face's corner positions, (M, 3, 3)."""
    return mesh.vertices[mesh.faces]


MIXED = """# every form, comments, groups, materials, CRLF, tabs, indented lines
mtllib nothing.mtl
o first
v 0.000000 0.000000 0.000000
v 1.5 0 0\r
v\t0 1.25e0 0
  v 1 1 -0.5
vt 0 0
vt 1 0
vt 0 1
vt 1 1
vn 0 0 1
vn 0 0 -1
g part
usemtl red
s 1
f 1 2 3
f 1/1 2/2 4/4
f 2//1 4//2 3//1
f 2/2/1 4/4/2 3/3/1
f -4/-4/-2 -3/-3/-1 -1/-1/-2
l 1 2
f 1 2 4 3
"""


def test_every_form_reads_as_the_plain_reading(tmp_path):
    path = tmp_path / "mixed.obj"
    path.write_bytes(MIXED.encode())
    mesh = obj.read_obj(path)
    positions, faces = line_by_line(MIXED)
    # the polygons as written, and their triangles over those corners
    assert mesh.polygons is not None
    polygon_corners = mesh.vertices[mesh.polygons.corners]
    expected = np.concatenate([positions[[c[0] for c in f]] for f in faces])
    assert np.array_equal(polygon_corners, expected)
    assert np.array_equal(np.diff(mesh.polygons.offsets), [len(f) for f in faces])
    # vt and vn are not on every face: no uv, no normals (as trimesh's rule)
    assert mesh.uv is None and mesh.normals is None


@pytest.mark.parametrize("form", ["v", "v/vt", "v//vn", "v/vt/vn"])
def test_each_form_matches_trimesh(tmp_path, form):
    rng = np.random.default_rng(1)
    sphere = cr.meshes.uv_sphere(1.0, 12, 6)
    n = len(sphere.vertices)
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in sphere.vertices]
    lines += [f"vt {s:.6f} {1 - t:.6f}" for s, t in sphere.uv]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in rng.normal(size=(n, 3))]
    ref = {"v": "{0}", "v/vt": "{0}/{0}", "v//vn": "{0}//{0}", "v/vt/vn": "{0}/{0}/{0}"}[form]
    lines += ["f " + " ".join(ref.format(i + 1) for i in face) for face in sphere.faces]
    path = tmp_path / "sphere.obj"
    path.write_text("\n".join(lines) + "\n")
    ours = obj.read_obj(path)
    theirs = from_trimesh(trimesh.load(path, process=False), path)
    assert np.array_equal(ours.faces.shape, theirs.faces.shape)
    assert np.allclose(corners_of(ours), corners_of(theirs), atol=0)
    for name in ("uv", "normals"):
        mine, other = getattr(ours, name), getattr(theirs, name)
        assert (mine is None) == (other is None), name
        if mine is not None:
            assert np.allclose(mine[ours.faces], other[theirs.faces], atol=1e-12), name


def test_chunk_boundaries_anywhere_change_nothing(tmp_path, monkeypatch):
    """Chunks of 50 bytes split lines, faces and negative-index runs everywhere."""
    path = tmp_path / "mixed.obj"
    path.write_bytes(MIXED.encode() * 3)
    whole = obj.read_obj(path)
    monkeypatch.setattr(obj, "CHUNK_BYTES", 50)
    pieces = obj.read_obj(path)
    assert np.array_equal(whole.vertices, pieces.vertices)
    assert np.array_equal(whole.faces, pieces.faces)
    assert np.array_equal(whole.polygons.corners, pieces.polygons.corners)


def test_decimals_are_parsed_exactly():
    """The two-integer path gives float()'s value to the last bit, and other forms
    (exponents, integers, '-.5', '+1.0') go through numpy's float parser."""
    rng = np.random.default_rng(7)
    values = rng.normal(scale=10.0 ** rng.integers(-4, 6, 3000))
    for fmt in ("%.6f", "%.9f", "%.3f", "%.12f"):
        text = " ".join(fmt % x for x in values)
        parsed = _parsed(text)
        assert np.array_equal(parsed, [float(t) for t in text.split()]), fmt
    for text in ("1e-3 -2.5E+2 7", "-.5 +1.0 .25", "nan 1 2"):
        assert np.array_equal(_parsed(text), [float(t) for t in text.split()],
                              equal_nan=True)


def _parsed(numbers: str) -> np.ndarray:
    """A `v` line of these numbers, through the reader's number parsing."""
    raw = np.frombuffer(f"v {numbers}\n".encode(), np.uint8)
    starts, ends, lines = np.array([0]), np.flatnonzero(raw == 10), np.array([0])
    text, begin = obj._line_bytes(raw, np.ones(raw.size, bool), starts, ends, lines,
                                  np.zeros(1, np.int64), 1)
    return obj._numbers(text, begin, None, starts, ends, lines, None, 1)[0]


def test_vertex_colors_and_unused_vertices(tmp_path):
    path = tmp_path / "colors.obj"
    path.write_text("v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nv 5 5 5 1 1 1\nf 1 2 3\n")
    mesh = obj.read_obj(path)
    assert len(mesh.vertices) == 3  # the unused fourth dropped, as trimesh drops it
    assert np.allclose(mesh.colors, np.eye(3))


@pytest.mark.parametrize("content, message", [
    ("v 0 0 0\nv 1 0 0\nv 0 x 0\nf 1 2 3\n", r"line 3: cannot be read"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", r"line 4: .*a face of 2 corners"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", r"line 4: .*face index 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2 3\n", r"line 5: .*different forms"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", r"a face refers to v 9; the file has 3"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", r"a face refers to a v before the file's first"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/-2 3/1\n",
     r"a face refers to a vt before the file's first"),
    ("v 0 0\nf 1 1 1\n", r"a v line with 2 numbers; 3 needed"),
    ("# nothing\n", r"holds no triangle mesh"),
])
def test_malformed_lines_are_named(tmp_path, content, message):
    path = tmp_path / "bad.obj"
    path.write_text(content)
    with pytest.raises(ValueError, match=r"bad\.obj: " + message):
        cr.load_mesh(path)
