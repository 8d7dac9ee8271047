"""Stiff and extreme cases: each gives finite output, the same result for every tile
size, and an error against the float64 reference within a stated bound."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import clip_from_ndc, pixels_to_ndc, sphere_scene
from test_raster import away_from_edges

import clraster as cr
from clraster import reference

TILES = (8, 16, 32, 64)


def raster_all_tiles(ctx, pos, tris, res, **kw):
    frags = [cr.rasterize(ctx, pos, tris, res, tile_size=t, **kw) for t in TILES]
    for f in frags[1:]:
        assert np.array_equal(f.tri_id, frags[0].tri_id)
        assert np.array_equal(f.bary, frags[0].bary)
        assert np.array_equal(f.depth, frags[0].depth)
    f = frags[0]
    assert np.isfinite(f.bary).all()
    assert np.isfinite(f.depth[f.tri_id >= 0]).all()
    return f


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
    pos = cr.geometry.to_clip(verts, cam.view_proj(1.0)).astype(np.float32)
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
    pos = cr.geometry.to_clip(verts, cam.view_proj(1.0)).astype(np.float32)
    f = raster_all_tiles(ctx, pos, tris, (32, 32))
    assert (f.tri_id >= 2).all()


# --- 7. stiff lighting -----------------------------------------------------------------

@pytest.mark.parametrize("shininess", [1e4, 1e6])
def test_very_high_specular_exponents(ctx, shininess):
    scene = sphere_scene()
    mesh = scene.meshes[0]
    material = dataclasses.replace(mesh.material, shininess=shininess, specular=1.0)
    scene = dataclasses.replace(scene, meshes=(dataclasses.replace(mesh, material=material),))
    frame = cr.render(ctx, scene, resolution=(48, 48))
    ref = reference.render(scene, resolution=(48, 48))
    assert np.isfinite(frame.color).all()
    same = (frame.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    # A highlight thinner than a pixel: where its peak sits the colour jumps; away
    # from it both are the same diffuse shading.
    err = np.abs(frame.color - ref.color)[same]
    assert np.quantile(err, 0.99) < 5e-3


def test_many_lights_and_a_light_on_the_surface(ctx):
    scene = sphere_scene()
    lights = tuple(cr.Light("point", position=tuple(p), intensity=0.05)
                   for p in np.random.default_rng(0).normal(size=(40, 3)) * 3) + (
        cr.Light("point", position=(0.0, 1.0, 0.0), intensity=0.5),)   # on the sphere
    scene = dataclasses.replace(scene, lights=lights)
    frame = cr.render(ctx, scene, resolution=(40, 40))
    ref = reference.render(scene, resolution=(40, 40))
    assert frame.variant.point_lights == 41
    same = (frame.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    assert np.isfinite(frame.color).all()
    assert np.abs(frame.color - ref.color)[same].max() < 1e-2


# --- 8. textures at the extremes --------------------------------------------------------

def test_one_pixel_over_a_whole_4096_texture(ctx):
    img = cr.textures.checkerboard(4096, 64)
    tex = cr.Texture(img)
    st = np.array([[0.5, 0.5]], np.float32)
    d = np.array([[1.0, 0.0]], np.float32), np.array([[0.0, 1.0]], np.float32)
    for f in ("trilinear", "aniso", "bilinear_mip"):
        out = cr.sample(ctx, tex, st, *d, filter=f)
        assert np.allclose(out, img.mean(axis=(0, 1), dtype=np.float64), atol=1e-4), f


def test_coordinates_far_from_the_unit_square(ctx):
    img = np.random.default_rng(2).random((8, 8, 3)).astype(np.float32)
    tex = cr.Texture(img, wrap="repeat")
    zero = np.zeros((4, 2), np.float32)
    near = np.array([[0.3, 0.7]] * 4, np.float32)
    # Near 2**20, float32 coordinates are 0.125 apart: 2**20 + 0.3 is stored as
    # 2**20 + 0.25. The sampler must find the texel of the coordinate as stored.
    far = near + np.float32(2.0**20)
    stored = (far.astype(np.float64) - 2.0**20).astype(np.float32)
    got = cr.sample(ctx, tex, far, zero, zero, filter="nearest")
    assert np.allclose(got, cr.sample(ctx, tex, stored, zero, zero, filter="nearest"))
    assert np.isfinite(cr.sample(ctx, tex, near + 1e30, zero, zero, filter="bilinear")).all()


def test_magnification_by_1000_is_smooth(ctx):
    img = np.array([[0.0, 1.0]], np.float32)
    tex = cr.Texture(img, wrap="clamp")
    s = np.linspace(0.25, 0.75, 1001, dtype=np.float32)
    st = np.column_stack([s, np.full_like(s, 0.5)])
    d = np.full_like(st, 1e-3 / 2)
    out = cr.sample(ctx, tex, st, d, d, filter="trilinear")[:, 0]
    assert np.all(np.diff(out) >= -1e-6) and abs(out[0]) < 1e-6 and abs(out[-1] - 1) < 1e-6


@pytest.mark.parametrize("shape", [(1, 1), (1, 37), (64, 1)])
def test_tiny_and_line_textures(ctx, shape):
    img = np.random.default_rng(3).random(shape).astype(np.float32)
    tex = cr.Texture(img)
    assert tex.levels[-1].shape[:2] == (1, 1)
    st = np.random.default_rng(4).uniform(-2, 2, (50, 2)).astype(np.float32)
    d = np.full_like(st, 0.3)
    for f in cr.textures.FILTERS:
        out = cr.sample(ctx, tex, st, d, d, filter=f)
        assert np.isfinite(out).all() and (out >= img.min() - 1e-6).all() \
            and (out <= img.max() + 1e-6).all(), f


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


# --- 6. normals in files ----------------------------------------------------------------

def test_zero_and_nan_normals_in_files_are_recomputed(tmp_path):
    path = tmp_path / "n.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nvn nan 0 1\nvn 0 0 1\n"
                    "f 1//1 2//2 3//3\n")
    mesh = cr.Mesh(cr.load_mesh(path))
    normals = mesh.normals().normals
    assert np.isfinite(normals).all() and np.allclose(normals, [0, 0, 1])


# --- 5. T-junctions (the lecture's Fig. 6) ---------------------------------------------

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
    found = cr.geometry.find_t_junctions(v, f)
    assert found.tolist() == [[6, 1, 2]]
    fixed = cr.geometry.split_t_junctions(v, f)
    assert len(cr.geometry.find_t_junctions(v, fixed)) == 0
    assert len(fixed) == len(f) + 1
    area = np.linalg.norm(cr.geometry.face_normals(v, fixed), axis=1).sum() / 2
    assert np.isclose(area, 2.0)


def test_t_junction_cracks_show_and_the_split_closes_them(ctx):
    """The T vertex drifted off the long edge (as float noise in a file can make it):
    the two sides no longer share an edge, pixel counting shows the crack between them,
    and splitting the T-junction closes it."""
    v, f = t_junction_mesh()
    v = v.copy()
    v[6, 0] += 0.02  # the T vertex drifts off the long edge: a crack opens
    cam = cr.Camera(eye=(1.0, 0.5, 2.0), target=(1.0, 0.5, 0.0), fov_y=40)
    res = (96, 96)
    pos = cr.geometry.to_clip(v, cam.view_proj(1.0)).astype(np.float32)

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
    assert len(cr.geometry.find_t_junctions(v, f, tolerance=0.05)) == 1
    fixed = cr.geometry.split_t_junctions(v, f, tolerance=0.05)
    assert (hits(fixed)[2:-2, 2:-2][inside] == 1).all()


@pytest.mark.parametrize("case", cr.stability.CASES, ids=lambda c: c.__name__)
def test_benchmark_stability_cases_hold_their_bounds(ctx, case):
    """The stability section of the benchmark report: each case finite, the same for
    every tile size, and within its stated bound."""
    result = case(ctx)
    assert result.finite and result.tile_invariant, result
    assert result.worst <= result.bound, result


def test_twelve_layers_of_overdraw_front_wins(ctx):
    scene = cr.load_scene("configs/scenes/overdraw.toml")
    frame = cr.render(ctx, scene, resolution=(36, 64))
    faces_per_layer = 2 * 48 * 48
    covered = frame.tri_id >= 0
    assert covered.mean() > 0.5
    assert (frame.tri_id[covered] // faces_per_layer == 11).all()  # the nearest, last layer


def test_texture_larger_than_memory_is_refused_before_allocating():
    huge = np.broadcast_to(np.float32(0.5), (2**20, 2**20, 4))  # a view: no memory yet
    with pytest.raises(MemoryError, match=r"needs about .* GiB for its pyramid"):
        cr.Texture(huge)
