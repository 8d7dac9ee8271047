"""Polygons kept from files: triangulation of convex, concave and non-planar faces,
errors for those that cannot be, and normals averaged per polygon."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster.scene.polygons import Polygons, newell_normals, triangulate


def normals_of(vertices, polygons, weighting="mean", crease_angle=None):
    faces, record = triangulate(np.asarray(vertices, float), polygons)
    return cr.vertex_normals(vertices, faces, weighting, crease_angle, record), faces


def corrugated_strip(n: int = 6):
    """Quads between columns x = 0..n, ridges alternating z = 0, 1 along x."""
    vertices = [[x, y, float(x % 2)] for x in range(n + 1) for y in (0.0, 1.0)]
    quads = [[2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1] for i in range(n)]
    return np.array(vertices), quads


def test_a_corrugated_strip_of_quads_averages_to_parallel_normals():
    vertices, quads = corrugated_strip()
    vn, _ = normals_of(vertices, quads)
    inner = [v for v in range(len(vertices)) if 0 < vertices[v, 0] < 6]
    # each inner vertex sits between a rising and a falling quad: (0, 0, 1), as the
    # method predicts (and why a crease angle is its remedy)
    assert np.allclose(vn.normals[inner], [0, 0, 1])
    # split into triangles, the same strip's "mean" depends on the diagonals
    faces, _ = triangulate(vertices, quads)
    by_triangles = cr.vertex_normals(vertices, faces, "mean")
    assert np.abs(by_triangles.normals[inner][:, 0]).max() > 0.3


def test_planar_quads_around_a_vertex_count_once_each():
    # a saddle of four planar quads of different shapes around the origin
    rim = np.array([[1, 0, 0.4], [1, 1, 0.4], [0, 1.5, -0.2], [-1, 1.5, -0.2], [-2, 0, 0.4],
                    [-2, -1, 0.4], [0, -1, -0.2], [1, -1, -0.2]])
    vertices = np.vstack([[0.0, 0.0, 0.0], rim])
    quads = [[0, 1, 2, 3], [0, 3, 4, 5], [0, 5, 6, 7], [0, 7, 8, 1]]
    for q in quads:  # make each quad planar: its fourth vertex on the plane of the others
        p = vertices[q]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        vertices[q[3], 2] -= ((vertices[q[3]] - p[0]) @ n) / n[2]
    vn, _ = normals_of(vertices, quads)
    own = newell_normals(vertices, Polygons(np.concatenate(quads), np.arange(0, 17, 4),
                                            np.zeros((0, 3), np.int32)))
    unit = own / np.linalg.norm(own, axis=1, keepdims=True)
    expected = unit.sum(axis=0) / np.linalg.norm(unit.sum(axis=0))
    assert np.allclose(vn.normals[0], expected, atol=1e-12)
    area, _ = normals_of(vertices, quads, "area")
    assert np.allclose(area.normals[0], own.sum(axis=0) / np.linalg.norm(own.sum(axis=0)))


def test_a_cube_of_quads_has_diagonal_corner_normals_whatever_the_split():
    vertices = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0)
                         for z in (-1.0, 1.0)])
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4],
             [1, 5, 7, 3]]
    for weighting in ("mean", "area", "angle"):
        vn, faces = normals_of(vertices, quads, weighting)
        assert np.allclose(vn.normals, vertices / np.sqrt(3)), weighting
    # outward: each triangle winds as its quad does
    p = vertices[faces]
    centre = p.mean(axis=1)
    assert ((np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) * centre).sum(axis=1) > 0).all()


def test_a_mixed_triangle_and_quad_mesh():
    # a pyramid: a quad base and four triangles
    vertices = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 1.0]])
    polygons = [[0, 3, 2, 1], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
    vn, faces = normals_of(vertices, polygons)
    assert len(faces) == 6
    assert np.allclose(vn.normals[4], [0, 0, 1])
    side = np.array([0, -1, 1.0]) / np.sqrt(2)  # the front face's unit normal
    left = np.array([-1, 0, 1.0]) / np.sqrt(2)
    corner = np.array([0, 0, -1.0]) + side + left  # the base counts once, not twice
    assert np.allclose(vn.normals[0], corner / np.linalg.norm(corner))


def test_a_concave_polygon_is_filled_as_drawn():
    vertices = np.array([[0, 0, 0], [2, 1, 0], [0, 2, 0], [0.5, 1, 0.0]])  # an arrowhead
    faces, record = triangulate(vertices, [[0, 1, 2, 3]])
    p = vertices[faces]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.isclose(0.5 * np.linalg.norm(cross, axis=1).sum(), 1.5)  # not 1.98
    assert (cross[:, 2] > 0).all()  # both wound as the polygon
    assert np.array_equal(record.corners[record.face_corners], faces)


def test_larger_and_slightly_non_planar_polygons_triangulate():
    angles = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    radius = np.where(np.arange(7) % 2, 0.5, 1.0)  # a concave star-ish heptagon
    vertices = np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                                0.01 * np.sin(3 * angles)])  # a little out of plane
    faces, _ = triangulate(vertices, [list(range(7))])
    assert len(faces) == 5
    p = vertices[faces]
    assert (np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] > 0).all()


@pytest.mark.parametrize(("vertices", "polygon", "message"), [
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], [0, 1, 2, 3], "degenerate"),
    ([[0, 0, 0], [2, 0, 0], [0, 2, 0], [2, 2, 0], [1, 3, 0]], [0, 1, 2, 3, 4],
     "self-intersecting"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 1], "at least 3"),
])
def test_polygons_that_cannot_be_triangulated_are_errors(vertices, polygon, message):
    with pytest.raises(ValueError, match=f"polygon 0 .*{message}|{message}"):
        triangulate(np.array(vertices, float), [polygon])


def test_obj_quads_are_kept_and_render(ctx, tmp_path):
    path = tmp_path / "cube.obj"
    lines = [f"v {x} {y} {z}" for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    lines += [f"f {a}/1 {b}/2 {c}/3 {d}/4" for a, b, c, d in
              ((1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5),
               (2, 6, 8, 4))]
    path.write_text("# a cube of quads\n" + "\n".join(lines) + "\n")
    data = cr.load_mesh(path)
    assert data.polygons is not None and len(data.polygons.offsets) == 7
    assert len(data.faces) == 12 and data.uv is not None
    mesh = cr.Mesh(data, normal_weighting="mean")
    vn = mesh.normals()
    corner = vn.normals[np.argmin(np.abs(data.vertices[vn.source] - [1, 1, 1]).sum(axis=1))]
    assert np.allclose(np.abs(corner), 1 / np.sqrt(3))
    mirrored = cr.Mesh(data.transformed(np.diag([-1.0, 1, 1, 1])))  # polygons follow
    frame = cr.render(ctx, cr.Scene((mirrored,), camera=cr.Camera(eye=(3, 2, 4))),
                      resolution=(24, 24), outputs=("tri_id",))
    assert (frame.tri_id >= 0).sum() > 100
