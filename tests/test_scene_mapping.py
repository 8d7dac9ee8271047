"""Texture-coordinate mappings: closed forms, host against kernel, derivatives, seams."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster.frame.sample import map_on_device
from clraster.modes import RAYS, SURFACES
from clraster.scene.mapping import Mapping, map_points, vertex_uv


def wrapped(d: np.ndarray) -> np.ndarray:
    """s differences folded to [-1/2, 1/2): s = 0 and s = 1 are the same seam."""
    d = np.array(d, dtype=np.float64)
    d[:, 0] = (d[:, 0] + 0.5) % 1.0 - 0.5
    return d


def test_points_on_a_cylinder_map_to_their_known_coordinates():
    mesh = cr.meshes.cylinder(radius=2.0, height=3.0, segments=24, caps=False)
    st = map_points(Mapping.projection("cylindrical", radius=2.0, height=3.0),
                    mesh.vertices, mesh.normals)
    assert np.abs(wrapped(st - mesh.uv)).max() < 1e-12
    # A hand-made point: angle 90 degrees from the reference (towards third = +x),
    # a quarter of the height above the centre.
    st = map_points(Mapping.projection("cylindrical", radius=2.0, height=3.0),
                    np.array([[2.0, 0.75, 0.0]]), np.array([[1.0, 0, 0]]))
    assert np.allclose(st, [[0.25, 0.25]])


def test_points_on_a_sphere_map_to_their_known_coordinates():
    mesh = cr.meshes.uv_sphere(radius=1.5, segments=16, rings=8)
    st = map_points(Mapping.projection("spherical", center=(0, 0, 0)), mesh.vertices,
                    mesh.normals)
    inner = (mesh.uv[:, 1] > 0) & (mesh.uv[:, 1] < 1)  # longitude is undefined at poles
    assert np.abs(wrapped(st - mesh.uv)[inner]).max() < 1e-12
    assert np.allclose(st[:, 1], mesh.uv[:, 1])


def test_two_part_sphere_with_centroid_ray_is_the_spherical_projection():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(200, 3)) + np.array([0.5, -0.2, 0.1])
    normals = rng.normal(size=(200, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    centre = (0.5, -0.2, 0.1)
    two_part = Mapping(surface="sphere", ray="centroid", center=centre, radius=3.0)
    projection = Mapping.projection("spherical", center=centre)
    got = map_points(two_part, points, normals, centroid=np.array(centre))
    assert np.abs(wrapped(got - map_points(projection, points, normals))).max() < 1e-12


def test_planar_projection_is_orthographic():
    m = Mapping.projection("planar", center=(1, 0, 0), size=(4, 2, 1))
    st = map_points(m, np.array([[1, 5, 0], [3, -2, 1], [-1, 0, -1]]), np.zeros((3, 3)))
    # s runs along third = axis x reference = y x z = +x over 4 units, t along +z over 2.
    assert np.allclose(st, [[0.5, 0.5], [1.0, 1.0], [0.0, 0.0]])


def test_box_faces_cover_the_texture_once_each():
    m = Mapping.projection("box", size=(2, 2, 2))
    centres = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                       float)
    assert np.allclose(map_points(m, centres, centres), 0.5)
    corner_ish = np.array([[1.0, 0.9, 0.9], [0.9, 1.0, -0.9]])
    st = map_points(m, corner_ish, corner_ish)
    assert ((st > 0) & (st < 1)).all()


@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("ray", RAYS)
def test_every_combination_agrees_between_host_and_kernel(ctx, surface, ray):
    """All 16 two-part mappings: the kernel's float32 per-pixel version agrees with the
    float64 host version, and its analytic derivatives with finite differences."""
    rng = np.random.default_rng(SURFACES.index(surface) * 4 + RAYS.index(ray))
    k = 400
    p = rng.normal(size=(k, 3)) * 0.8
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    dp = rng.normal(size=(k, 3)) * 1e-3
    dn = rng.normal(size=(k, 3)) * 1e-3
    dn -= n * (dn * n).sum(axis=1, keepdims=True)
    eye, centroid = np.array([0.3, 0.5, 4.0]), np.array([0.1, 0.0, 0.0])
    m = Mapping(surface=surface, ray=ray, radius=1.5, size=(3, 3, 3), height=3.0)
    st, dst_dx, dst_dy = map_on_device(ctx, m, p, n, dp, np.zeros_like(dp), dn,
                                       np.zeros_like(dn), eye=eye, centroid=centroid)
    host = map_points(m, p, n, eye=eye, centroid=centroid)
    assert np.isfinite(st).all() and np.isfinite(dst_dx).all() and np.isfinite(dst_dy).all()
    err = np.abs(wrapped(st - host)).max(axis=1)
    # float32 against float64: ~1e-6 in general; near-parallel rays (the plane's
    # reflected ray) magnify it, so judge the 98th percentile.
    assert np.quantile(err, 0.98) < 1e-4

    def unit(v):
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    ahead = map_points(m, p + dp, unit(n + dn), eye=eye, centroid=centroid)
    behind = map_points(m, p - dp, unit(n - dn), eye=eye, centroid=centroid)
    fd = wrapped(ahead - behind) / 2
    rel = np.abs(dst_dx - fd).max(axis=1) / (np.abs(fd).max(axis=1) + 1e-4)
    # Central differences have O(step^2) error; a ray that changes face or grazing
    # hits are discontinuous, which a few points may straddle.
    assert np.quantile(rel, 0.95) < 1e-2
    assert np.allclose(dst_dy, 0, atol=1e-6)  # nothing moves along y


def test_per_pixel_derivatives_have_no_spike_at_the_seam(ctx):
    """Points either side of s = 0 / 1 on a cylinder: the same |ds/dx| on both sides
    (a finite difference of s would jump by 1 there)."""
    angles = np.linspace(-0.05, 0.05, 21)
    p = np.column_stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)])
    dp = np.column_stack([np.cos(angles), np.zeros_like(angles), -np.sin(angles)]) * 1e-3
    m = Mapping.projection("cylindrical", radius=1.0, height=2.0)
    st, dx, _ = map_on_device(ctx, m, p, p, dp, np.zeros_like(dp), np.zeros_like(dp),
                              np.zeros_like(dp))
    assert st[:, 0].min() < 0.01 and st[:, 0].max() > 0.99   # it does cross the seam
    assert np.allclose(dx[:, 0], 1e-3 / (2 * np.pi), rtol=1e-4)


def test_poles_give_finite_coordinates_and_derivatives(ctx):
    p = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.0]])
    d = np.full((3, 3), 1e-3)
    st, dx, dy = map_on_device(ctx, Mapping.projection("spherical"), p, p, d, d, d, d)
    assert np.isfinite(st).all() and np.isfinite(dx).all() and np.isfinite(dy).all()
    assert np.allclose(st[:2, 1], [0.0, 1.0])
    host = map_points(Mapping.projection("spherical"), p, p)
    assert np.isfinite(host).all()


def test_vertex_uv_splits_the_seam_and_fixes_the_poles():
    ico = cr.meshes.icosphere(2)
    split = vertex_uv(Mapping.projection("spherical"), ico.vertices, ico.vertices, ico.faces)
    assert len(split.uv) > len(ico.vertices)          # seam (and pole) vertices copied
    corner_s = split.uv[split.faces][..., 0]
    assert (corner_s.max(axis=1) - corner_s.min(axis=1)).max() < 0.3  # no face spans the wrap
    assert np.array_equal(ico.vertices[split.source][split.faces].shape, (len(ico.faces), 3, 3))
    pole = np.isclose(np.abs(ico.vertices[split.source][:, 1]), 1.0)
    assert pole.sum() > 2                               # a copy of each pole per face


def test_mapping_rejects_bad_parameters():
    with pytest.raises(ValueError, match="mapping.surface: 'torus' is not one of"):
        Mapping(surface="torus")
    with pytest.raises(ValueError, match="mapping.ray"):
        Mapping(ray="diagonal")
    with pytest.raises(ValueError, match="mapping.radius: expected a finite number > 0"):
        Mapping(radius=0)
    with pytest.raises(ValueError, match="must not be parallel"):
        Mapping(axis=(0, 0, 1), reference=(0, 0, 2))
    with pytest.raises(ValueError, match="projection"):
        Mapping.projection("conical")
    with pytest.raises(ValueError, match="reflected ray needs the eye"):
        map_points(Mapping(ray="reflected"), np.zeros((1, 3)), np.ones((1, 3)))









