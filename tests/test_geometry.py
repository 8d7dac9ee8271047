"""Vertex stage: camera matrices and vertex normals against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster import geometry

# Box corners: 8 shared vertices, 12 counter-clockwise faces (seen from outside).
CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
CUBE_F = np.array([
    [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],   # x = -1, x = +1
    [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],   # y = -1, y = +1
    [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],   # z = -1, z = +1
])


def test_cube_faces_point_outwards():
    fn = geometry.face_normals(CUBE_V, CUBE_F)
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
    unit = geometry.face_normals(verts, faces)
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    expected = unit.sum(axis=0) / 4
    expected /= np.linalg.norm(expected)
    assert np.allclose(cr.vertex_normals(verts, faces, "mean").normals[0], expected)
    area = geometry.face_normals(verts, faces).sum(axis=0)
    assert np.allclose(cr.vertex_normals(verts, faces, "area").normals[0],
                       area / np.linalg.norm(area))


def test_crease_angle_splits_a_cube_into_flat_faces():
    vn = cr.vertex_normals(CUBE_V, CUBE_F, "area", crease_angle=30)
    assert len(vn.normals) == 24  # each corner belongs to three flat faces
    fn = geometry.face_normals(CUBE_V, CUBE_F)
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
    fn = geometry.face_normals(verts, faces)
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


def test_camera_maps_target_to_centre_and_near_far_to_depth_range():
    cam = cr.Camera(eye=(1, 2, 3), target=(0, 0, 0), near=0.5, far=20)
    vp = cam.view_proj(1.5)
    eye = np.array(cam.eye)
    forward = -eye / np.linalg.norm(eye)
    points = np.array([[0, 0, 0], eye + 0.5 * forward, eye + 20 * forward])
    clip = geometry.to_clip(points, vp)
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.allclose(ndc[:, :2], 0, atol=1e-12)
    assert np.allclose(ndc[1:, 2], [-1, 1])


def test_camera_field_of_view_and_aspect():
    cam = cr.Camera(eye=(0, 0, 0), target=(0, 0, -1), fov_y=90)
    clip = geometry.to_clip(np.array([[0, 1, -1], [2, 0, -1]]), cam.view_proj(2.0))
    assert np.allclose(clip[:, :2] / clip[:, 3:], [[0, 1], [1, 0]])


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"eye": (0, 0, 0), "target": (0, 0, 0)}, "eye and target must differ"),
    ({"eye": (0, 0, 1), "target": (0, 0, 0), "up": (0, 0, 1)}, "up must not be parallel"),
    ({"fov_y": 180}, "fov_y"),
    ({"near": 0}, "near < far"),
    ({"near": 2, "far": 1}, "near < far"),
])
def test_camera_rejects_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cr.Camera(**kwargs)
