"""Stiff and extreme cases: each gives finite output, the same result for every tile
size, and an error against the float64 reference within a stated bound."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import away_from_edges, clip_from_ndc, pixels_to_ndc, raster_all_tiles, sphere_scene

import clraster as cr
from clraster import reference
from clraster.frame.vertex import to_clip

# --- 1. slivers, needles, degenerate and sub-pixel triangles ------------------------

def test_needles_up_to_aspect_1e6(ctx):
    res = (64, 64)
    pts = []
    for k, aspect in enumerate((1e2, 1e4, 1e6)):
        y = 8 + 16 * k
        length = 60.0
        width = length / aspect
        pts += [[2, y], [62, y + width], [2, y + 2 * width]]
    pos = clip_from_ndc(pixels_to_ndc(np.array(pts), *res))
    tris = np.arange(9).reshape(3, 3)
    f = raster_all_tiles(ctx, pos, tris, res)
    ref = reference.rasterize(pos, tris, res)
    inner = away_from_edges(ref.tri_id)
    assert (f.tri_id[inner] == ref.tri_id[inner]).all()


def test_sub_pixel_triangle_between_centres_covers_nothing(ctx):
    res = (16, 16)
    pts = np.array([[4.6, 4.6], [5.4, 4.6], [5.0, 5.4]])  # inside one pixel, misses its centre
    f = raster_all_tiles(ctx, clip_from_ndc(pixels_to_ndc(pts, *res)), [[0, 1, 2]], res)
    assert (f.tri_id < 0).all()
    pts = np.array([[4.2, 4.3], [4.9, 4.3], [4.5, 4.9]])  # around the centre (4.5, 4.5)
    f = raster_all_tiles(ctx, clip_from_ndc(pixels_to_ndc(pts, *res)), [[0, 2, 1]], res)
    assert (f.tri_id >= 0).sum() == 1 and f.tri_id[4, 4] == 0


# --- 2. huge coordinates --------------------------------------------------------------

def test_long_thin_triangle_across_the_screen(ctx):
    """A wedge 1e4 screens long and a few pixels wide crosses the whole frame."""
    res = (48, 64)
    pos = clip_from_ndc([[-1e4, -0.05], [1e4, 0.02], [-1e4, 0.05]])
    tris = [[0, 1, 2]]
    f = raster_all_tiles(ctx, pos, tris, res)
    ref = reference.rasterize(pos, tris, res)
    inner = away_from_edges(ref.tri_id)
    assert (f.tri_id[inner] == ref.tri_id[inner]).all()
    assert ((f.tri_id >= 0).sum(axis=0) > 0).all()  # every column crossed


@pytest.mark.parametrize("w", [1e-6, 1e-12])
def test_vertex_with_w_close_to_zero(ctx, w):
    """One vertex barely in front of the eye: near-plane clipping cuts it."""
    res = (32, 32)
    pos = np.array([[-0.5, -0.5, 0.0, 1.0], [0.5, -0.5, 0.0, 1.0], [0.0, 1e-3, -w, w]],
                   np.float32)
    f = raster_all_tiles(ctx, pos, [[0, 1, 2]], res)
    ref = reference.rasterize(pos, [[0, 1, 2]], res)
    inner = away_from_edges(ref.tri_id)
    assert (f.tri_id[inner] == ref.tri_id[inner]).all()


# --- 3. near and far planes, the camera inside the mesh -------------------------------

def test_camera_inside_a_sphere_sees_its_inside(ctx):
    scene = sphere_scene()
    scene = dataclasses.replace(scene, camera=cr.Camera(eye=(0.1, 0.0, 0.2), target=(0, 0, -1),
                                                        near=0.01, fov_y=90))
    frame = cr.render(ctx, scene, resolution=(48, 48))
    ref = reference.render(scene, resolution=(48, 48))
    assert (frame.tri_id >= 0).all()            # surrounded: every pixel covered
    same = frame.tri_id == ref.tri_id
    assert same.mean() > 0.9
    assert np.abs(frame.color - ref.color)[same].max() < 5e-3
    assert np.isfinite(frame.color).all()


def test_far_plane_is_clipped_per_pixel(ctx):
    """A triangle reaching past the far plane stops exactly where depth passes 1."""
    cam = cr.Camera(eye=(0, 1, 0), target=(0, 1, -1), near=0.5, far=10.0, fov_y=60)
    verts = np.array([[-20, 0, -1], [20, 0, -1], [0, 0, -40.0]])
    pos = to_clip(verts, cam.view_proj((1, 1))).astype(np.float32)
    f = raster_all_tiles(ctx, pos, [[0, 1, 2]], (48, 48))
    ref = reference.rasterize(pos, [[0, 1, 2]], (48, 48))
    assert f.depth[f.tri_id >= 0].max() <= 1.0
    inner = away_from_edges(ref.tri_id)
    assert (f.tri_id[inner] == ref.tri_id[inner]).all()
    assert (f.tri_id < 0).any() and (f.tri_id >= 0).any()


# --- 4. depth precision ----------------------------------------------------------------

def test_depth_order_with_near_1e_3_and_far_1e6(ctx):
    """Two floors 1 unit apart, 50 units away, with a depth range of 1e9: the nearer
    one wins everywhere it covers."""
    cam = cr.Camera(eye=(0, 0, 0), target=(0, 0, -1), near=1e-3, far=1e6, fov_y=60)
    quad = np.array([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0.0]])
    near_q, far_q = quad + [0, 0, -50], quad + [0, 0, -51]
    verts = np.vstack([far_q, near_q])
    tris = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    pos = to_clip(verts, cam.view_proj((1, 1))).astype(np.float32)
    f = raster_all_tiles(ctx, pos, tris, (32, 32))
    assert (f.tri_id >= 2).all()


# --- 9. resolutions ----------------------------------------------------------------

@pytest.mark.parametrize("res", [(1, 1), (1, 4096), (4096, 1), (37, 101)])
def test_odd_resolutions(ctx, res):
    frame = cr.render(ctx, sphere_scene(), resolution=res, tile_size=64)
    assert frame.color.shape == (*res, 4) and np.isfinite(frame.color).all()


def test_determinism_across_runs(ctx):
    scene = cr.load_scene("configs/scenes/spot_textured.toml")
    a = cr.render(ctx, scene, resolution=(40, 60))
    b = cr.render(cr.Context(ctx.device), scene, resolution=(40, 60))
    assert np.array_equal(a.color, b.color) and np.array_equal(a.depth, b.depth)


def test_twelve_layers_of_overdraw_front_wins(ctx):
    scene = cr.load_scene("configs/scenes/overdraw.toml")
    frame = cr.render(ctx, scene, resolution=(36, 64))
    faces_per_layer = 2 * 48 * 48
    covered = frame.tri_id >= 0
    assert covered.mean() > 0.5
    assert (frame.tri_id[covered] // faces_per_layer == 11).all()  # the nearest, last layer


