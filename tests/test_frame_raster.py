"""The rasterizer alone: coverage, the fill rule, depth, clipping, tiles, bad input."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from helpers import away_from_edges, clip_from_ndc, pixels_to_ndc

import clraster as cr
from clraster import reference
from clraster.frame.vertex import to_clip
from clraster.options import RenderOptions

TILE_SIZES = (8, 16, 32, 64)


def hit_counts(ctx, pos, tris, res, cull="none"):
    """How many triangles cover each pixel centre: each triangle rasterized alone."""
    counts = np.zeros(res, np.int64)
    for tri in tris:
        counts += cr.rasterize(ctx, pos, tri[None], res, cull=cull).tri_id >= 0
    return counts




def random_scene_triangles(rng, n=40):
    centres = rng.uniform(-0.8, 0.8, (n, 1, 2))
    xy = centres + rng.normal(0, 0.25, (n, 3, 2))
    z = rng.uniform(-0.9, 0.9, (n, 3, 1))
    w = rng.uniform(0.5, 3.0, (n, 1, 1))
    pos = np.concatenate([xy * w, z * w, np.broadcast_to(w, (n, 3, 1))], axis=2)
    return pos.reshape(-1, 4).astype(np.float32), np.arange(3 * n).reshape(n, 3)


def test_single_triangle_matches_reference(ctx):
    res = (48, 64)
    pos = np.array([[-0.7, -0.6, -0.2, 1.0], [1.2, -0.4, 0.4, 2.0], [0.1, 1.5, 0.9, 1.5]],
                   np.float32)
    tris = [[0, 1, 2]]
    got = cr.rasterize(ctx, pos, tris, res)
    ref = reference.rasterize(pos, tris, res)
    inner = away_from_edges(ref.tri_id)
    assert (got.tri_id[inner] == ref.tri_id[inner]).all()
    covered = inner & (ref.tri_id >= 0)
    assert covered.sum() > 200
    # Snapping moves vertices by at most 1/512 px; weights and depth move by about
    # that over the triangle's ~50 px extent (1e-4); float32 adds ~1e-6.
    assert np.abs(got.bary[covered] - ref.bary[covered]).max() < 2e-4
    assert np.abs(got.depth[covered] - ref.depth[covered]).max() < 2e-4
    empty = got.tri_id < 0
    assert np.isinf(got.depth[empty]).all() and (got.bary[empty] == 0).all()


def test_random_overlapping_triangles_match_reference(ctx):
    rng = np.random.default_rng(7)
    pos, tris = random_scene_triangles(rng)
    res = (60, 80)
    got = cr.rasterize(ctx, pos, tris, res)
    ref = reference.rasterize(pos, tris, res)
    inner = away_from_edges(ref.tri_id) & away_from_edges(got.tri_id)
    # Where two surfaces cross, depth differences below float32 rounding can flip the
    # winner; allow a handful of such pixels, nothing more.
    mismatch = (got.tri_id != ref.tri_id) & inner
    assert mismatch.sum() <= 5
    ok = inner & ~mismatch & (ref.tri_id >= 0)
    assert np.abs(got.depth[ok] - ref.depth[ok]).max() < 1e-3


def test_frames_cleared_by_the_kernel_are_those_cleared_by_the_fills(ctx, monkeypatch):
    """Large frames are cleared by raster.cl's clear_planes, small ones by the driver's
    fills: with either forced, the same fragments, and the empty pixels empty even where
    the recycled memory held a full frame before (a size no multiple of the kernel's
    runs, so their tails are cleared one by one)."""
    from clraster.frame import raster as raster_stage

    rng = np.random.default_rng(11)
    pos, tris = random_scene_triangles(rng, 12)
    full = np.array([[-1, -1, 0.5, 1], [3, -1, 0.5, 1], [-1, 3, 0.5, 1]], np.float32)
    res = (61, 83)
    ref = reference.rasterize(pos, tris, res)
    # both raster forms: the stamp kernel's runs of vector stores, the per-pixel one's
    for lanes in sorted({ctx.policy.stamp_lanes, 0}):
        monkeypatch.setattr(ctx, "policy", dataclasses.replace(ctx.policy, stamp_lanes=lanes))
        frames = {}
        for name, limit in (("kernel", 0), ("fills", 1 << 40)):
            monkeypatch.setattr(raster_stage, "CLEAR_BY_KERNEL_BYTES", limit)
            for _ in range(3):  # the screen covered, its memory let go and taken again
                assert (cr.rasterize(ctx, full, [[0, 1, 2]], res).tri_id == 0).all()
                frames[name] = cr.rasterize(ctx, pos, tris, res)
        kernel, fills = frames["kernel"], frames["fills"]
        assert np.array_equal(kernel.tri_id, fills.tri_id)
        assert np.array_equal(kernel.depth, fills.depth)
        empty = kernel.tri_id < 0
        assert 0 < empty.sum() < empty.size and np.isinf(kernel.depth[empty]).all()
        inner = away_from_edges(ref.tri_id) & away_from_edges(kernel.tri_id)
        assert ((kernel.tri_id < 0) == (ref.tri_id < 0))[inner].all()


@pytest.mark.parametrize("tile_size", TILE_SIZES)
def test_grid_is_watertight(ctx, tile_size):
    """A grid whose vertices sit exactly on pixel centres and pixel corners: every
    pixel centre inside is covered exactly once."""
    res = (40, 56)
    gx, gy = np.meshgrid(np.linspace(4, 52, 13), np.linspace(4.5, 36.5, 9))
    px = np.column_stack([gx.ravel(), gy.ravel()])
    pos = clip_from_ndc(pixels_to_ndc(px, *res))
    n = 13
    quads = [(j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1)
             for j in range(8) for i in range(12)]
    tris = np.array([t for a, b, c, d in quads for t in ((a, c, b), (b, c, d))])
    counts = np.zeros(res, int)
    for tri in tris:
        counts += cr.rasterize(ctx, pos, tri[None], res, tile_size=tile_size).tri_id >= 0
    inside = np.zeros(res, bool)
    cy, cx = np.mgrid[0:res[0], 0:res[1]] + 0.5
    inside = (cx > 4) & (cx < 52) & (cy > 4.5) & (cy < 36.5)
    on_border = ((cx == 4) | (cx == 52) | (cy == 4.5) | (cy == 36.5))
    assert (counts[inside] == 1).all()
    assert (counts[~inside & ~on_border] == 0).all()
    assert counts.max() == 1


def test_fan_is_watertight(ctx):
    """A fan around a pixel centre with spokes through pixel centres and tile corners."""
    res = (64, 64)
    centre = np.array([32.5, 32.5])
    angles = np.linspace(0, 2 * np.pi, 17)[:-1]
    rim = centre + 24 * np.column_stack([np.cos(angles), np.sin(angles)])
    rim = np.round(rim * 2) / 2  # on pixel centres or corners
    pts = np.vstack([centre, rim, [[32, 0.0]], [[0.0, 32]]])
    pos = clip_from_ndc(pixels_to_ndc(pts, *res))
    k = np.arange(16)
    tris = np.column_stack([np.zeros(16, int), 1 + k, 1 + (k + 1) % 16])
    # Orient each counter-clockwise in NDC (y up): screen y points down.
    counts = hit_counts(ctx, pos, tris, res)
    assert counts.max() == 1
    covered = counts == 1
    # Every pixel centre strictly inside the (convex, counter-clockwise on screen)
    # rim polygon is covered.
    cy, cx = np.mgrid[0:64, 0:64] + 0.5
    edge = np.roll(rim, -1, axis=0) - rim
    cross = (edge[:, 0, None, None] * (cy[None] - rim[:, 1, None, None])
             - edge[:, 1, None, None] * (cx[None] - rim[:, 0, None, None]))
    strictly_in = (cross > 1e-9).all(axis=0)
    assert strictly_in.sum() > 1000
    assert covered[strictly_in].all()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_closed_mesh_covered_once_from_each_side(ctx, seed):
    """A closed, star-shaped mesh: at every pixel the front faces and the back faces
    cover the centre equally often, and a convex one exactly once each."""
    rng = np.random.default_rng(seed)
    mesh = cr.meshes.icosphere(1)
    verts = mesh.vertices * rng.uniform(0.85, 1.0, (len(mesh.vertices), 1))
    eye = np.array([0.3, 0.4, 3.0])
    vp = cr.Camera(eye=tuple(eye), fov_y=50).view_proj((1, 1))
    pos = to_clip(verts, vp).astype(np.float32)
    res = (48, 48)
    front = hit_counts(ctx, pos, mesh.faces, res, cull="back")
    back = hit_counts(ctx, pos, mesh.faces, res, cull="front")
    assert (front == back).all()
    assert front.sum() > 300
    if seed == 1:
        convex_pos = to_clip(mesh.vertices, vp).astype(np.float32)
        f1 = hit_counts(ctx, convex_pos, mesh.faces, res, cull="back")
        assert f1.max() == 1


def test_tile_size_invariance(ctx):
    rng = np.random.default_rng(3)
    pos, tris = random_scene_triangles(rng, 120)
    res = (100, 140)
    frags = [cr.rasterize(ctx, pos, tris, res, tile_size=t) for t in (4, *TILE_SIZES, 128)]
    for f in frags[1:]:
        assert np.array_equal(f.tri_id, frags[0].tri_id)
        assert np.array_equal(f.bary, frags[0].bary)
        assert np.array_equal(f.depth, frags[0].depth)


def test_nearest_depth_wins_and_ties_keep_earlier(ctx):
    big = clip_from_ndc([[-1, -1], [3, -1], [-1, 3]])
    near = clip_from_ndc([[-1, -1], [3, -1], [-1, 3]], z=-0.5)
    pos = np.vstack([big, big, near])
    # Triangle 0 and 1 coincide: 0 wins the tie; triangle 2 is nearer than both.
    f = cr.rasterize(ctx, pos[:6], [[0, 1, 2], [3, 4, 5]], (16, 16))
    assert (f.tri_id == 0).all()
    f = cr.rasterize(ctx, pos, [[0, 1, 2], [3, 4, 5], [6, 7, 8]], (16, 16))
    assert (f.tri_id == 2).all()
    assert np.allclose(f.depth, 0.25)


def test_cull_modes(ctx):
    ccw = clip_from_ndc([[-0.5, -0.5], [0.5, -0.5], [0.0, 0.5]])
    cw = ccw[[0, 2, 1]]
    pos = np.vstack([ccw, cw])
    res = (16, 16)
    for cull, expect in (("none", {0, 1}), ("back", {0}), ("front", {1})):
        ids = set()
        for t in ([0, 1, 2], [3, 4, 5]):
            f = cr.rasterize(ctx, pos, [t], res, cull=cull)
            if (f.tri_id >= 0).any():
                ids.add(t[0] // 3)
        assert ids == expect, cull


def test_zero_area_after_snapping_is_culled(ctx):
    # Collinear, and a triangle thinner than 1/256 px that snaps to a line.
    pts = [[0.1, 0.1], [0.5, 0.5], [0.9, 0.9], [0.1, 0.1], [0.9, 0.1], [0.5, 0.1 + 1e-5]]
    f = cr.rasterize(ctx, clip_from_ndc(pts), [[0, 1, 2], [3, 4, 5]], (64, 64))
    assert (f.tri_id < 0).all()


def test_near_plane_clipping_matches_reference(ctx):
    """A floor running from behind the eye to far away: it crosses the near plane."""
    cam = cr.Camera(eye=(0, 1, 0), target=(0, 0.5, -5), near=0.5, far=50.0, fov_y=60)
    verts = np.array([[-4, 0, 3], [4, 0, 3], [4, 0, -30], [-4, 0, -30]], float)
    tris = [[0, 1, 2], [0, 2, 3]]
    res = (48, 64)
    pos = to_clip(verts, cam.view_proj(res)).astype(np.float32)
    assert (pos[:, 3] < 0).any()  # the front vertices are behind the eye
    got = cr.rasterize(ctx, pos, tris, res)
    ref = reference.rasterize(pos, tris, res)
    inner = away_from_edges(ref.tri_id)
    assert (got.tri_id[inner] == ref.tri_id[inner]).all()
    cov = inner & (ref.tri_id >= 0)
    assert cov.sum() > 1000
    # Clipped pieces carry float32 weights; the error stays at float32 rounding of
    # quantities of size ~1, amplified by the clip (a few 1e-5).
    assert np.abs(got.bary[cov] - ref.bary[cov]).max() < 1e-3
    assert np.abs(got.depth[cov] - ref.depth[cov]).max() < 1e-4


def test_shared_edge_across_near_plane_is_watertight(ctx):
    cam = cr.Camera(eye=(0, 1, 0), target=(0, 0.5, -5), near=0.5, far=50.0, fov_y=60)
    gx, gz = np.meshgrid(np.linspace(-4, 4, 5), np.linspace(3, -30, 6))
    verts = np.column_stack([gx.ravel(), np.zeros(gx.size), gz.ravel()])
    quads = [(j * 5 + i, j * 5 + i + 1, (j + 1) * 5 + i, (j + 1) * 5 + i + 1)
             for j in range(5) for i in range(4)]
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (b, d, c))])
    res = (40, 56)
    pos = to_clip(verts, cam.view_proj(res)).astype(np.float32)
    counts = hit_counts(ctx, pos, tris, res)
    ref = reference.rasterize(pos, tris, res)
    assert counts.max() == 1
    assert (counts[ref.tri_id >= 0] == 1).all()


def test_huge_coordinates_cover_the_screen(ctx):
    for scale in (1e6, 1e15, 1e30):
        pos = clip_from_ndc([[-scale, -scale], [scale, -scale], [0.0, scale]])
        f = cr.rasterize(ctx, pos, [[0, 1, 2]], (32, 32))
        assert (f.tri_id == 0).all(), scale
        assert np.isfinite(f.bary).all() and np.isfinite(f.depth).all()


def test_empty_input_gives_empty_fragments(ctx):
    f = cr.rasterize(ctx, np.zeros((0, 4), np.float32), np.zeros((0, 3), np.int32), (8, 12))
    assert f.tri_id.shape == (8, 12) and (f.tri_id == -1).all()
    assert np.isinf(f.depth).all() and (f.bary == 0).all()


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"clip": np.zeros((3, 3), np.float32)}, "clip: expected shape"),
    ({"clip": np.zeros((3, 4), complex)}, "clip: expected floating-point"),
    ({"clip": np.full((3, 4), np.nan, np.float32)}, "clip: all values must be finite"),
    ({"faces": [[0, 1, 3]]}, r"faces: indices must lie in \[0, 3\)"),
    ({"faces": [[0.0, 1.0, 2.0]]}, "faces: expected integer"),
    ({"faces": [0, 1, 2]}, "faces: expected shape"),
    ({"resolution": (0, 8)}, "resolution: height and width must be from 1 to 16384"),
    ({"resolution": (8, 16385)}, "resolution"),
    ({"resolution": (8.0, 8)}, "resolution: expected"),
    ({"resolution": (True, 8)}, "resolution: expected"),  # an int to Python, not a size
    ({"resolution": (8, np.int64(8), 8)}, "resolution: expected"),
    ({"tile_size": 12}, "tile_size: 12 is not a power of two"),
    ({"tile_size": 256}, "tile_size"),
    ({"tile_size": 2}, "tile_size"),
    ({"cull": "sideways"}, "cull: 'sideways' is not one of"),
])
def test_bad_input_is_rejected(ctx, kwargs, message):
    args = {"clip": clip_from_ndc([[0, 0], [1, 0], [0, 1]]), "faces": [[0, 1, 2]],
            "resolution": (8, 8)}
    args.update(kwargs)
    extra = {k: args.pop(k) for k in ("tile_size", "cull") if k in args}
    with pytest.raises((ValueError, TypeError), match=message):
        cr.rasterize(ctx, args["clip"], args["faces"], args["resolution"], **extra)


@pytest.mark.parametrize("tile_size", (4, *TILE_SIZES, 128))
def test_stamp_and_pixel_parallel_kernels_agree(ctx, tile_size):
    """The tile-serial kernel (CPU default) at every stamp width and the pixel-parallel
    one (GPU default) see every pixel's triangles in the same order: identical
    results."""
    from clraster.frame.clock import StageClock
    from clraster.frame.raster import rasterize_to_device
    from clraster.frame.variant import RasterKey

    rng = np.random.default_rng(11)
    pos, tris = random_scene_triangles(rng, 200)
    cam = cr.Camera(eye=(0, 1, 0), target=(0, 0.5, -5), near=0.5, far=50.0, fov_y=60)
    floor = to_clip(np.array([[-4, 0, 3], [4, 0, 3], [4, 0, -30.0]]),
                    cam.view_proj((5, 7))).astype(np.float32)  # crosses the near plane
    pos = np.vstack([pos, floor])
    tris = np.vstack([tris, [[len(pos) - 3, len(pos) - 2, len(pos) - 1]]])
    def frame(lanes: int):
        return rasterize_to_device(ctx, pos, tris, 100, 140,
                                   RasterKey(tile_size=tile_size, stamp_lanes=lanes),
                                   StageClock()).read(ctx)

    pixel = frame(0)
    stamps = [frame(n) for n in (4, 8, 16)]
    assert (pixel.tri_id >= 0).mean() > 0.3  # the picture is not empty
    for frags in stamps:
        assert np.array_equal(frags.tri_id, pixel.tri_id)
        assert np.array_equal(frags.bary, pixel.bary)
        assert np.array_equal(frags.depth, pixel.depth)


@pytest.mark.parametrize("tile_size", [4, 16, 64])
def test_device_binning_makes_the_numpy_references_lists(ctx, tile_size):
    """bin.cl fills each tile with the same triangles as the numpy reference (in any
    order), and the visibility buffer of either is bit for bit the same."""
    import pyopencl as cl

    from clraster.frame.bin import bin_on_device, bin_triangles
    from clraster.frame.clip import screen_geometry
    from clraster.frame.clock import StageClock
    from clraster.frame.raster import check_geometry, rasterize_to_device
    from clraster.frame.setup import run_setup
    from clraster.frame.variant import RasterKey

    rng = np.random.default_rng(5)
    pos, tris = random_scene_triangles(rng, 300)
    cam = cr.Camera(eye=(0, 1, 0), target=(0, 0.5, -5), near=0.5, far=50.0, fov_y=60)
    floor = to_clip(np.array([[-4, 0, 3], [4, 0, 3], [4, 0, -30.0]]),
                    cam.view_proj((5, 7))).astype(np.float32)  # crosses the near plane
    pos = np.vstack([pos, floor])
    tris = np.vstack([tris, [[len(pos) - 3, len(pos) - 2, len(pos) - 1]]])
    pos, tris = check_geometry(pos, tris)  # the stages take checked int32 faces
    key, (h, w) = RasterKey(tile_size=tile_size), (90, 130)
    geo = screen_geometry(pos, tris, h, w)
    setup = run_setup(ctx, geo, key, w, h)
    ref = bin_triangles(setup.bbox(ctx), geo, key, h, w)
    dev = bin_on_device(ctx, setup, key, h, w, StageClock())
    assert np.array_equal(dev.offsets, ref.offsets)
    assert np.array_equal(dev.nonempty, ref.nonempty)
    listed = np.empty(int(dev.offsets[-1]), np.int32)
    cl.enqueue_copy(ctx.queue, listed, dev.tri_index)
    for t in range(len(dev.offsets) - 1):
        lo, hi = dev.offsets[t], dev.offsets[t + 1]
        assert np.array_equal(np.sort(listed[lo:hi]), ref.tri_index[lo:hi])
    assert len(set(ref.tri_index)) > 200  # the scene really fills many tiles
    frames = [rasterize_to_device(ctx, pos, tris, h, w, key, StageClock(),
                                  host_binning=host).read(ctx) for host in (True, False)]
    for a, b in zip(frames[0].__dict__.values(), frames[1].__dict__.values()):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("tile_size", [4, 16, 64])
def test_lists_laid_out_on_the_device_are_the_hosts(ctx, tile_size, monkeypatch):
    """bin.cl's bin_layout (the counts left on the device, no wait) gives the offsets,
    non-empty tiles and lists the host's prefix sum gives, and its summary the pairs
    and tiles; with room enough the visibility buffer is the same bit for bit."""
    import pyopencl as cl

    from clraster.frame.bin import bin_on_device
    from clraster.frame.clip import screen_geometry
    from clraster.frame.clock import StageClock
    from clraster.frame.raster import check_geometry, rasterize_to_device
    from clraster.frame.setup import run_setup
    from clraster.frame.variant import RasterKey

    monkeypatch.setitem(ctx.caches, "bin.capacity", 1 << 16)  # room for tiles of 4
    rng = np.random.default_rng(7)
    pos, tris = check_geometry(*random_scene_triangles(rng, 300))
    key, (h, w) = RasterKey(tile_size=tile_size), (90, 130)
    geo = screen_geometry(pos, tris, h, w)
    host = bin_on_device(ctx, run_setup(ctx, geo, key, w, h), key, h, w, StageClock())
    dev = bin_on_device(ctx, run_setup(ctx, geo, key, w, h, read_counts=False), key, h, w,
                        StageClock())
    offsets = np.empty(host.offsets.size, np.int32)
    nonempty = np.empty(host.tiles_x * host.tiles_y, np.int32)
    summary = np.empty(2, np.int32)
    for array, buffer in ((offsets, dev.offsets), (nonempty, dev.nonempty),
                          (summary, dev.summary)):
        cl.enqueue_copy(ctx.queue, array, buffer)
    assert np.array_equal(offsets, host.offsets)
    assert np.array_equal(nonempty[:host.nonempty.size], host.nonempty)
    assert summary.tolist() == [host.offsets[-1], host.nonempty.size]
    assert dev.capacity >= summary[0] > 300
    lists = [np.empty(int(host.offsets[-1]), np.int32) for _ in range(2)]
    cl.enqueue_copy(ctx.queue, lists[0], host.tri_index)
    cl.enqueue_copy(ctx.queue, lists[1], dev.tri_index)
    for t in host.nonempty:
        lo, hi = host.offsets[t], host.offsets[t + 1]
        assert np.array_equal(np.sort(lists[0][lo:hi]), np.sort(lists[1][lo:hi]))
    frames = [rasterize_to_device(ctx, pos, tris, h, w, key, StageClock(),
                                  lists_on_device=on_device).read(ctx)
              for on_device in (False, True)]
    for a, b in zip(frames[0].__dict__.values(), frames[1].__dict__.values()):
        assert np.array_equal(a, b)


def test_lists_short_of_room_draw_nothing_and_the_frame_is_made_again(ctx, monkeypatch):
    """Lists laid out on the device with less room than the pairs need: nothing is
    written past it, the raster draws nothing, reading the fragments says so
    (ListsTooShort) and grows the room; render() makes such a frame again and gives
    the frame of host-laid lists, colour included."""
    from clraster.frame import bin as bin_module
    from clraster.frame.clock import StageClock
    from clraster.frame.raster import check_geometry, rasterize_to_device
    from clraster.frame.variant import RasterKey

    rng = np.random.default_rng(8)
    pos, tris = check_geometry(*random_scene_triangles(rng, 200))
    monkeypatch.setattr(bin_module, "list_capacity", lambda ctx, faces, tiles: 10)
    monkeypatch.setitem(ctx.caches, "bin.capacity", 0)  # nothing learned yet
    frags = rasterize_to_device(ctx, pos, tris, 60, 80, RasterKey(tile_size=16),
                                StageClock(), lists_on_device=True)
    with pytest.raises(bin_module.ListsTooShort, match="room for 10"):
        frags.read(ctx)
    held = ctx.read(frags.tri_id, (60, 80), np.int32)
    assert (held == -1).all()  # drew nothing: no partial lists
    assert ctx.caches["bin.capacity"] > 200
    scene = cr.load_scene(Path(__file__).resolve().parents[1] / "configs/scenes/spot.toml")
    ctx.caches["bin.capacity"] = 0
    short = cr.render(ctx, scene, resolution=(60, 80))
    assert ctx.caches["bin.capacity"] > 1000  # the first try's lists were short
    monkeypatch.setattr(bin_module, "list_capacity", lambda ctx, faces, tiles: 1 << 20)
    roomy = cr.render(ctx, scene, resolution=(60, 80))
    assert (roomy.tri_id >= 0).mean() > 0.05
    for name in roomy.outputs:
        assert np.array_equal(short.outputs[name], roomy.outputs[name]), name


def test_frames_with_lists_laid_out_on_the_device_and_on_the_host_are_equal(ctx, monkeypatch):
    """render()'s frames with the lists laid out on the device (the shade stage's rows
    then bounded from the geometry: a clipped scene's snapped vertices, a projected
    one's box) are those of host-laid lists, every channel, bit for bit."""
    import clraster.frame.render as render_module

    scenes = [_projected_scene(3.5), _projected_scene(0.5),  # clipped on the host; not
              cr.load_scene(Path(__file__).resolve().parents[1] / "configs/scenes/bunny.toml")]
    outputs = ("color", "depth", "tri_id", "normal")
    device = [cr.render(ctx, scene, resolution=(90, 120), outputs=outputs) for scene in scenes]
    real = render_module._draw_view
    monkeypatch.setattr(render_module, "_draw_view",
                        lambda *a, lists_on_device=False, **k: real(*a, **k))
    host = [cr.render(ctx, scene, resolution=(90, 120), outputs=outputs) for scene in scenes]
    for d, h in zip(device, host):
        assert (h.tri_id >= 0).mean() > 0.05
        for name in outputs:
            assert np.array_equal(d.outputs[name], h.outputs[name]), name


def test_the_rows_bounded_from_geometry_hold_every_covered_pixel(ctx):
    """ScreenGeometry.pixel_rows (snapped vertices on the host) and clip.box_screen (a
    projected box's corners) bound the rows of every pixel a triangle covers."""
    from clraster.frame.clip import box_corners, box_screen, screen_geometry

    boxed = 0
    for offset in (0.5, 2.0, 3.5):
        scene = _projected_scene(offset)
        mesh = scene.meshes[0].data
        view_proj = scene.camera.view_proj((90, 120))
        clip = to_clip(mesh.vertices, view_proj)
        ids = cr.rasterize(ctx, clip.astype(np.float32), mesh.faces, (90, 120)).tri_id
        covered = np.flatnonzero((ids >= 0).any(axis=1))
        assert covered.size
        bounds = [screen_geometry(clip, mesh.faces.astype(np.int32), 90, 120).pixel_rows(90)]
        box = np.stack([mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)])
        corners = box_corners(box)
        rows = box_screen(corners, np.abs(corners).max(), view_proj, 90, 120)
        if rows is not None:
            bounds.append(rows)
            boxed += 1
        for first, end in bounds:
            assert first <= covered[0] and covered[-1] < end
    assert boxed and len(bounds) == 1  # the last scene reaches behind the eye


def test_ties_keep_the_earlier_triangle_whatever_the_list_order(ctx):
    """Coplanar copies of one quad: every pixel shows the first copy, on the device's
    lists whose order varies from run to run."""
    quad = clip_from_ndc([[-0.8, -0.8], [0.8, -0.8], [0.8, 0.8], [-0.8, 0.8]], z=0.25)
    copies = 40
    pos = np.vstack([quad] * copies)
    tris = np.vstack([np.array([[0, 1, 2], [0, 2, 3]]) + 4 * k for k in range(copies)])
    for _ in range(3):
        frags = cr.rasterize(ctx, pos, tris, (32, 32))
        covered = frags.tri_id >= 0
        assert covered.sum() > 500 and (frags.tri_id[covered] < 2).all()


def _projected_scene(offset: float):
    """A bunny-sized random cloud of triangles in front of the camera, shifted by
    `offset` along the view axis (a large shift puts vertices behind the near plane)."""
    rng = np.random.default_rng(23)
    verts = rng.uniform(-1, 1, (3000, 3)) * [1.5, 1.0, 1.0] + [0, 0, offset]
    faces = rng.integers(0, len(verts), (2000, 3))
    mesh = cr.Mesh(cr.MeshData(verts, faces))
    return cr.Scene((mesh,), camera=cr.Camera(eye=(0, 0, 4), target=(0, 0, 0), near=0.1))


def test_device_projection_is_the_host_path_bit_for_bit(ctx):
    """kernels/vertex.cl's transform and snap give the numpy stages' arrays exactly, so a
    frame is the same whichever ran them."""
    from clraster.conformance.selfcheck import vertex_kernel_mismatches

    if "cl_khr_fp64" not in ctx.device.extensions:
        pytest.skip("the device has no float64: frames take the host path")
    wrong, compared = vertex_kernel_mismatches(ctx, _projected_scene(0.0), (90, 160))
    assert wrong == 0 and compared > 0


def test_device_projection_leaves_clipping_to_the_host(ctx):
    """A vertex behind the near plane: the device path declines and the frame, clipped
    on the host, draws as the reference."""
    from clraster.frame.assemble import scene_buffers
    from clraster.frame.variant import variant_for
    from clraster.frame.vertex import project_on_device

    scene = _projected_scene(3.5)  # vertices up to z = 4.5, behind the eye at z = 4
    key = variant_for(scene, RenderOptions())
    buffers, _ = scene_buffers(ctx, scene, key)
    assert project_on_device(ctx, buffers, scene.camera.view_proj((60, 80)), 60, 80,
                             min_vertices=0) is None
    frame = cr.render(ctx, scene, resolution=(60, 80))
    ref = reference.render(scene, resolution=(60, 80), spp=1)
    assert (frame.tri_id >= 0).mean() > 0.3
    # Ids may differ only where two triangles' depths are within float32 rounding.
    assert (frame.tri_id != ref.tri_id).mean() < 0.002


def test_a_box_inside_the_clip_planes_holds_only_points_inside():
    """clip.box_screen, which lets the device projection go on without reading its
    count: wherever it says a box is inside, every point of the box passes the
    per-vertex test (clip._all_inside); and it says so for most boxes in view."""
    from clraster.frame.clip import _all_inside, box_corners, box_screen

    rng = np.random.default_rng(11)
    said_inside = 0
    for _ in range(400):
        lo = rng.normal(size=3) * rng.choice([0.1, 1.0, 10.0])
        hi = lo + rng.random(3) * rng.choice([0.01, 1.0, 10.0])
        cam = cr.Camera(eye=tuple(rng.normal(size=3) * 6), target=(0, 0, 0), near=0.1,
                        far=50.0, fov_y=50.0)
        view_proj = cam.view_proj((90, 130))
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        points = np.vstack([corners, lo + rng.random((100, 3)) * (hi - lo)])
        box = box_corners(np.stack([lo, hi]))
        inside = box_screen(box, np.abs(box).max(), view_proj, 90, 130) is not None
        said_inside += inside
        assert not inside or _all_inside(to_clip(points, view_proj), 90, 130)
    assert 100 < said_inside < 400  # both answers were tried
    # A box reaching behind the eye is never inside.
    cam = cr.Camera(eye=(0, 0, 4), target=(0, 0, 0), near=0.1, far=50.0, fov_y=50.0)
    box = box_corners(np.array([[-1.0, -1, -1], [1, 1, 5]]))
    assert box_screen(box, np.abs(box).max(), cam.view_proj((90, 130)), 90, 130) is None


def test_the_device_projection_waits_only_where_the_box_leaves_it_open(ctx, monkeypatch):
    """Where the scene's box lies inside the clip planes the frame reads nothing back
    after the projection kernel (no wait); where the box test fails (stubbed here) the
    kernel's count is read, once, and decides."""
    from clraster.frame import vertex as vertex_module
    from clraster.frame.assemble import scene_buffers
    from clraster.frame.variant import variant_for

    if "cl_khr_fp64" not in ctx.device.extensions:
        pytest.skip("the device projection needs float64")
    scene = _projected_scene(0.5)
    key = variant_for(scene, RenderOptions())
    buffers, _ = scene_buffers(ctx, scene, key)
    reads = []
    real_read = ctx.read
    monkeypatch.setattr(ctx, "read", lambda *a: reads.append(a) or real_read(*a))
    view_proj = scene.camera.view_proj((60, 80))
    assert vertex_module.project_on_device(ctx, buffers, view_proj, 60, 80,
                                           min_vertices=0) is not None
    assert not reads
    monkeypatch.setattr(vertex_module, "box_screen", lambda *a: None)
    assert vertex_module.project_on_device(ctx, buffers, view_proj, 60, 80,
                                           min_vertices=0) is not None
    assert len(reads) == 1


def test_small_scenes_go_to_the_device_only_where_their_box_is_inside(ctx, monkeypatch):
    """Under DEVICE_PROJECTION_MIN_VERTICES vertices, a scene whose box lies inside the
    clip planes is projected on the device (no wait), and one whose box does not is
    left to the host without a launch (the kernel's count and its wait would cost more
    than the host's stages)."""
    from clraster.frame import vertex as vertex_module
    from clraster.frame.assemble import scene_buffers
    from clraster.frame.variant import variant_for

    if "cl_khr_fp64" not in ctx.device.extensions:
        pytest.skip("the device projection needs float64")
    launches = []
    real_launch = ctx.launch
    monkeypatch.setattr(ctx, "launch", lambda *a: launches.append(a) or real_launch(*a))
    cloud = np.random.default_rng(5).uniform(-0.5, 0.5, (60, 3))
    mesh = cr.Mesh(cr.MeshData(cloud, np.arange(60).reshape(20, 3)))
    assert len(cloud) < vertex_module.DEVICE_PROJECTION_MIN_VERTICES
    for eye, projected in (((0, 0, 4), True), ((0, 0, 0.3), False)):  # in view; inside it
        scene = cr.Scene((mesh,), camera=cr.Camera(eye=eye, target=(0, 0, -1), near=0.1))
        buffers, _ = scene_buffers(ctx, scene, variant_for(scene, RenderOptions()))
        launches.clear()
        result = vertex_module.project_on_device(ctx, buffers,
                                                 scene.camera.view_proj((60, 80)), 60, 80)
        assert (result is not None) == projected
        assert len(launches) == int(projected)


def test_frames_are_equal_with_and_without_device_projection(ctx, monkeypatch):
    """The same bunny frame whether its vertices were projected on the device or by the
    numpy stages (the device path needs DEVICE_PROJECTION_MIN_VERTICES vertices)."""
    import clraster.frame.render as render_module
    from clraster.frame.vertex import DEVICE_PROJECTION_MIN_VERTICES

    scene = cr.load_scene(Path(__file__).resolve().parents[1] / "configs/scenes/bunny.toml")
    assert sum(len(m.data.vertices) for m in scene.meshes) >= DEVICE_PROJECTION_MIN_VERTICES
    device = cr.render(ctx, scene, resolution=(120, 160))
    monkeypatch.setattr(render_module, "project_on_device", lambda *args, **kwargs: None)
    host = cr.render(ctx, scene, resolution=(120, 160))
    assert (host.tri_id >= 0).mean() > 0.1  # the bunny covers some of the frame
    for name in ("color", "depth", "tri_id"):
        assert np.array_equal(getattr(device, name), getattr(host, name)), name


def test_device_projection_rounds_halves_to_even_as_numpy(ctx):
    """Vertices that land exactly halfway between two fixed-point units snap as
    np.rint does (halves to even) on the device too: with the identity as the
    view-projection on a 2x2 raster, x = (n + 0.5) / 256 - 1 lands on n + 0.5."""
    from clraster.frame.assemble import scene_buffers
    from clraster.frame.clip import screen_geometry
    from clraster.frame.variant import variant_for
    from clraster.frame.vertex import project_on_device, to_clip
    from clraster.modes import SCREEN_VERTEX_DTYPE

    if "cl_khr_fp64" not in ctx.device.extensions:
        pytest.skip("the device has no float64: frames take the host path")
    n = np.arange(-300, 300)
    halves = (n + 0.5) / 256 - 1
    verts = np.stack([halves, halves[::-1], np.zeros_like(halves)], axis=1)
    faces = np.arange(len(verts) - len(verts) % 3).reshape(-1, 3)
    scene = cr.Scene((cr.Mesh(cr.MeshData(verts, faces)),))
    key = variant_for(scene, RenderOptions(shading="flat"))
    buffers, _ = scene_buffers(ctx, scene, key)
    identity = np.eye(4)
    projected = project_on_device(ctx, buffers, identity, 2, 2, min_vertices=0)
    host = screen_geometry(to_clip(buffers.arrays.flat.positions, identity),
                           buffers.arrays.flat.faces, 2, 2)
    x = ctx.read(projected.screen.vertices, (len(verts),), SCREEN_VERTEX_DTYPE)["x"]
    assert np.array_equal(x, host.vertices["x"])
    assert np.array_equal(x, np.rint(n + 0.5).astype(np.int32))  # ties went to even
    assert set(x % 2) == {0}
