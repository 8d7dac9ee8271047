"""Vertex normals against closed forms; T-junctions found, shown and mended."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster.frame.vertex import to_clip
from clraster.scene.normals import face_normals, find_t_junctions, split_t_junctions

# Box corners: 8 shared vertices, 12 counter-clockwise faces (seen from outside).
CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
CUBE_F = np.array([
    [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],   # x = -1, x = +1
    [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],   # y = -1, y = +1
    [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],   # z = -1, z = +1
])


def test_cube_faces_point_outwards():
    fn = face_normals(CUBE_V, CUBE_F)
    centroids = CUBE_V[CUBE_F].mean(axis=1)
    assert ((fn * centroids).sum(axis=1) > 0).all()


@pytest.mark.parametrize("weighting", ["mean", "area", "angle"])
def test_cube_corner_normals(weighting):
    """At a cube corner three faces meet: every weighting ends on the diagonal except
    that "mean" and "area" count the face split into two triangles twice there."""
    vn = cr.vertex_normals(CUBE_V, CUBE_F, weighting)
    assert vn.normals.shape == (8, 3) and np.array_equal(vn.source, np.arange(8))
    assert np.allclose(np.linalg.norm(vn.normals, axis=1), 1)
    assert ((vn.normals * CUBE_V).sum(axis=1) > 0).all()
    if weighting == "angle":  # each face contributes 90 degrees: exactly the diagonal
        assert np.allclose(vn.normals, CUBE_V / np.sqrt(3))


def test_mean_is_the_lecture_average():
    """N_A = (N1 + N2 + N3 + N4) / 4, normalized, for four faces around a vertex."""
    # A pyramid apex with four triangles of different sizes around it.
    verts = np.array([[0, 0, 1], [2, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -3, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    unit = face_normals(verts, faces)
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    expected = unit.sum(axis=0) / 4
    expected /= np.linalg.norm(expected)
    assert np.allclose(cr.vertex_normals(verts, faces, "mean").normals[0], expected)
    area = face_normals(verts, faces).sum(axis=0)
    assert np.allclose(cr.vertex_normals(verts, faces, "area").normals[0],
                       area / np.linalg.norm(area))


def test_crease_angle_splits_a_cube_into_flat_faces():
    vn = cr.vertex_normals(CUBE_V, CUBE_F, "area", crease_angle=30)
    assert len(vn.normals) == 24  # each corner belongs to three flat faces
    fn = face_normals(CUBE_V, CUBE_F)
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    assert np.allclose(vn.normals[vn.faces], fn[:, None, :])
    assert np.array_equal(vn.source[vn.faces], CUBE_F)  # same positions


def test_crease_angle_keeps_a_smooth_sphere_whole():
    sphere = cr.meshes.icosphere(2)
    vn = cr.vertex_normals(sphere.vertices, sphere.faces, "angle", crease_angle=30)
    assert len(vn.normals) == len(sphere.vertices)
    assert np.allclose(vn.normals, sphere.vertices[vn.source], atol=0.02)


def test_cancelling_normals_fall_back_to_the_face_normal():
    """The lecture's Fig. 7: on a corrugated strip two faces meeting at a ridge can
    have opposite normals; their average is zero, so each corner takes its face's."""
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0]], float)
    faces = np.array([[0, 1, 2], [0, 1, 3]])  # +z and -z around the shared edge 0-1
    vn = cr.vertex_normals(verts, faces, "mean")
    fn = face_normals(verts, faces)
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    assert np.isfinite(vn.normals).all()
    assert np.allclose(vn.normals[vn.faces], fn[:, None, :])
    assert len(vn.normals) == 6  # vertices 0 and 1 split in two


def test_degenerate_face_adds_nothing_and_stays_finite():
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], float)
    faces = np.array([[0, 1, 2], [0, 1, 3]])  # the second is collinear: zero area
    vn = cr.vertex_normals(verts, faces, "area")
    assert np.isfinite(vn.normals).all()
    assert np.allclose(vn.normals[vn.faces[0]], [0, 0, 1])


def test_vertex_normals_rejects_bad_input():
    with pytest.raises(ValueError, match="faces: indices must lie"):
        cr.vertex_normals(CUBE_V, CUBE_F + 8)
    with pytest.raises(ValueError, match="weighting"):
        cr.vertex_normals(CUBE_V, CUBE_F, "median")
    with pytest.raises(ValueError, match="crease_angle"):
        cr.vertex_normals(CUBE_V, CUBE_F, crease_angle=200)
    with pytest.raises(ValueError, match="vertices: all values must be finite"):
        cr.vertex_normals(np.full((8, 3), np.nan), CUBE_F)








def test_zero_and_nan_normals_in_files_are_recomputed(tmp_path):
    path = tmp_path / "n.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nvn nan 0 1\nvn 0 0 1\n"
                    "f 1//1 2//2 3//3\n")
    mesh = cr.Mesh(cr.load_mesh(path))
    normals = mesh.normals().normals
    assert np.isfinite(normals).all() and np.allclose(normals, [0, 0, 1])


def t_junction_mesh():
    """A square: left half one big triangle pair, right half split finer, so vertex 6
    (the middle of the shared edge) is a vertex on the right only."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0],
                  [1, 0.5, 0], [2, 0.5, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3],            # left: edge 1-2 whole
                  [1, 4, 7], [1, 7, 6], [6, 7, 5], [6, 5, 2]])  # right: 1-6-2
    return v, f


def test_t_junctions_are_found_and_split():
    v, f = t_junction_mesh()
    found = find_t_junctions(v, f)
    assert found.tolist() == [[6, 1, 2]]
    fixed = split_t_junctions(v, f)
    assert len(find_t_junctions(v, fixed)) == 0
    assert len(fixed) == len(f) + 1
    area = np.linalg.norm(face_normals(v, fixed), axis=1).sum() / 2
    assert np.isclose(area, 2.0)


def strip_mesh(n: int) -> tuple[np.ndarray, np.ndarray, list[list[int]]]:
    """A strip of n quads under a strip of 2n: the upper strip's own vertices along the
    shared line (not welded to the lower's), every other one a T-junction on an edge of
    the lower strip. Also the expected rows (vertex, edge start, edge end)."""
    lower = [[(x / n, y * 0.5, 0.0) for x in range(n + 1)] for y in range(2)]
    upper = [[(x / (2 * n), 0.5 + y * 0.5, 0.0) for x in range(2 * n + 1)] for y in range(2)]
    v = np.array([p for row in lower + upper for p in row])
    low = lambda x, y: y * (n + 1) + x  # noqa: E731
    up = lambda x, y: 2 * (n + 1) + y * (2 * n + 1) + x  # noqa: E731
    f = [[low(x, 0), low(x + 1, 0), low(x + 1, 1)] for x in range(n)] + \
        [[low(x, 0), low(x + 1, 1), low(x, 1)] for x in range(n)] + \
        [[up(x, 0), up(x + 1, 0), up(x + 1, 1)] for x in range(2 * n)] + \
        [[up(x, 0), up(x + 1, 1), up(x, 1)] for x in range(2 * n)]
    expected = [[up(2 * x + 1, 0), low(x, 1), low(x + 1, 1)] for x in range(n)]
    return v, np.array(f), expected


def test_t_junctions_are_found_through_seams_soups_and_any_placement():
    v, f, expected = strip_mesh(7)
    assert find_t_junctions(v, f).tolist() == sorted(expected)
    # placed anywhere, at any scale: the grid follows the mesh
    rotation = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    moved = (v * 1e4) @ rotation.T + [1e6, -3e5, 42.0]
    assert find_t_junctions(moved, f).tolist() == sorted(expected)
    # a triangle soup (every face its own vertices) of the same: the same positions
    # found, as every vertex there, on the soup's own edges
    soup_v, soup_f = v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)
    found = find_t_junctions(soup_v, soup_f)
    assert {tuple(soup_v[r[0]]) for r in found} == {tuple(v[e[0]]) for e in expected}
    for vertex, a, b in found:
        assert np.allclose(soup_v[vertex], (soup_v[a] + soup_v[b]) / 2)
    # a closed surface, also as a soup, has none: copies at a position are one point
    sphere = cr.meshes.uv_sphere(1.0, 24, 12)
    assert len(find_t_junctions(sphere.vertices, sphere.faces)) == 0
    ball_v = sphere.vertices[sphere.faces].reshape(-1, 3)
    assert len(find_t_junctions(ball_v, np.arange(len(ball_v)).reshape(-1, 3))) == 0
    # the tolerance is relative to the edge: a vertex 1e-6 of it off the edge counts
    # only past that tolerance
    off = v.copy()
    off[expected[0][0], 1] += 1e-6 / 7
    assert len(find_t_junctions(off, f)) == len(expected) - 1
    assert len(find_t_junctions(off, f, tolerance=1e-5)) == len(expected)


def test_t_junction_cracks_show_and_the_split_closes_them(ctx):
    """The T vertex drifted off the long edge (as float noise in a file can make it):
    the two sides no longer share an edge, pixel counting shows the crack between them,
    and splitting the T-junction closes it."""
    v, f = t_junction_mesh()
    v = v.copy()
    v[6, 0] += 0.02  # the T vertex drifts off the long edge: a crack opens
    cam = cr.Camera(eye=(1.0, 0.5, 2.0), target=(1.0, 0.5, 0.0), fov_y=40)
    res = (96, 96)
    pos = to_clip(v, cam.view_proj((1, 1))).astype(np.float32)

    def hits(faces):
        counts = np.zeros(res, int)
        for tri in faces:
            counts += cr.rasterize(ctx, pos, tri[None], res).tri_id >= 0
        return counts

    cracked = hits(f)
    covered = cracked > 0
    rows = covered.any(axis=1)
    cols = covered.any(axis=0)
    inside = np.outer(rows, cols)[2:-2, 2:-2]
    assert (cracked[2:-2, 2:-2][inside] == 0).any()   # a hole inside the square
    assert len(find_t_junctions(v, f, tolerance=0.05)) == 1
    fixed = split_t_junctions(v, f, tolerance=0.05)
    assert (hits(fixed)[2:-2, 2:-2][inside] == 1).all()
