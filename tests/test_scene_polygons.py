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


# ---------------------------------------------------------------------------
# Interpolation over whole polygons: Gouraud's scanline method and mean value weights.

def colored_polygon(points_2d, colors, polygons=None) -> cr.Mesh:
    """A flat polygon mesh in z = 0 whose colour is its vertex colours exactly (ambient
    light only, white base): the interpolation shows unlit."""
    vertices = np.column_stack([points_2d, np.zeros(len(points_2d))])
    polygons = polygons or [list(range(len(points_2d)))]
    faces, record = triangulate(vertices, polygons)
    data = cr.MeshData(vertices, faces, colors=np.asarray(colors, float), polygons=record)
    return cr.Mesh(data, cr.Material(base_color=(1, 1, 1), ambient=1.0, diffuse=0.0,
                                     specular=0.0))


def top_view(roll_degrees: float = 0.0) -> cr.Camera:
    """Orthographic, looking down -z at the origin, the image rolled about its axis."""
    r = np.radians(roll_degrees)
    return cr.Camera(eye=(0, 0, 5), target=(0, 0, 0), up=(-np.sin(r), np.cos(r), 0),
                     projection="orthographic", ortho_height=3.0)


def colour_at(ctx, mesh, camera, point, interpolation, resolution=(241, 241)):
    """The rendered red value at the pixel whose centre is nearest a surface point."""
    frame = cr.render(ctx, cr.Scene((mesh,), camera=camera, lights=()), resolution=resolution,
                      shading="gouraud", interpolation=interpolation)
    clip = np.array([*point, 0.0, 1.0]) @ camera.view_proj(resolution).T
    h, w = resolution
    col = int((clip[0] / clip[3] + 1) / 2 * w)
    row = int((1 - clip[1] / clip[3]) / 2 * h)
    return frame.color[row, col, 0], frame


SQUARE = [[-1, -1], [1, -1], [1, 1], [-1, 1]]
CORNER_REDS = [[1, 0, 0], [0, 0, 0], [0.3, 0, 0], [0, 0, 0]]  # not symmetric under roll


def test_scanline_interpolation_of_an_upright_square_is_bilinear(ctx):
    mesh = colored_polygon(SQUARE, CORNER_REDS)
    for point in ([0.0, 0.0], [0.5, -0.3], [-0.7, 0.6]):
        value, _ = colour_at(ctx, mesh, top_view(0.0), point, "scanline")
        u, v = (point[0] + 1) / 2, (point[1] + 1) / 2
        bilinear = (1 - u) * (1 - v) * 1.0 + u * v * 0.3
        # the pixel centre is within half a pixel (1/80 of the square) of the point
        assert abs(value - bilinear) < 0.02, (point, value, bilinear)


def test_scanline_depends_on_the_roll_and_mean_value_does_not(ctx):
    mesh = colored_polygon(SQUARE, CORNER_REDS)
    point = [0.25, -0.15]
    values = {mode: [colour_at(ctx, mesh, top_view(a), point, mode)[0]
                     for a in (0, 15, 30, 45, 60, 75, 90)]
              for mode in ("perspective", "scanline", "mean_value")}
    # Half a pixel of sampling offset moves a value by at most 0.01 here.
    assert np.ptp(values["perspective"]) < 0.015   # triangles: barycentric, invariant
    assert np.ptp(values["mean_value"]) < 0.015    # rotation invariant by construction
    assert np.ptp(values["scanline"]) > 0.04       # Gouraud's method: not invariant


def test_mean_value_weights_reproduce_linear_colours_on_any_convex_polygon(ctx):
    pentagon = np.array([[-1.2, -0.9], [0.9, -1.1], [1.3, 0.4], [0.1, 1.2], [-1.1, 0.6]])
    red = 0.5 + 0.3 * pentagon[:, 0] - 0.2 * pentagon[:, 1]  # linear in position
    mesh = colored_polygon(pentagon, np.column_stack([red, 0 * red, 0 * red]))
    camera = top_view(20.0)
    for point in ([0.0, 0.0], [0.6, -0.5], [-0.5, 0.4]):
        value, _ = colour_at(ctx, mesh, camera, point, "mean_value")
        # linear precision: exact up to where in its pixel the point lies (<1/80 of
        # the view, times a slope of 0.36)
        assert abs(value - (0.5 + 0.3 * point[0] - 0.2 * point[1])) < 0.01


def test_phong_interpolates_normals_over_the_polygon(ctx):
    vertices, quads = corrugated_strip(2)
    faces, record = triangulate(vertices, quads)
    mesh = cr.Mesh(cr.MeshData(vertices, faces, polygons=record), normal_weighting="mean")
    scene = cr.Scene((mesh,), camera=cr.Camera(eye=(1, 0.5, 4), target=(1, 0.5, 0.5)))
    frames = {mode: cr.render(ctx, scene, resolution=(48, 48), interpolation=mode)
              for mode in ("perspective", "scanline", "mean_value")}
    covered = frames["perspective"].tri_id >= 0
    assert covered.sum() > 300
    for mode in ("scanline", "mean_value"):
        assert np.isfinite(frames[mode].color).all()
        assert np.abs(frames[mode].color - frames["perspective"].color)[covered].max() > 0.005


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"ubershader": True}, "has no ubershader form"),
])
def test_polygon_interpolation_limits_are_errors(ctx, kwargs, message):
    mesh = colored_polygon(SQUARE, CORNER_REDS)
    with pytest.raises(ValueError, match=message):
        cr.render(ctx, cr.Scene((mesh,)), resolution=(8, 8), interpolation="scanline",
                  **kwargs)
    textured = cr.Mesh(cr.meshes.plane(), cr.Material(texture=cr.Texture(np.ones((2, 2, 3)))))
    with pytest.raises(ValueError, match="not textures"):
        cr.render(ctx, cr.Scene((textured,)), resolution=(8, 8), interpolation="mean_value")


def test_crease_splitting_works_on_polygon_corners():
    vertices = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0)
                         for z in (-1.0, 1.0)])
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4],
             [1, 5, 7, 3]]
    vn, _ = normals_of(vertices, quads, "mean", crease_angle=60.0)
    # every corner keeps its own quad's normal: 8 vertices x 3 quads = 24 output vertices
    assert len(vn.normals) == 24
    p = vertices[vn.source[vn.faces]]
    own = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    own /= np.linalg.norm(own, axis=1, keepdims=True)
    assert np.allclose(vn.normals[vn.faces], own[:, None, :])
