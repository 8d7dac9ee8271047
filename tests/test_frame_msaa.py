"""Multisampling (render's msaa): coverage per sample at the standard positions, the
colour shaded once per pixel for each triangle, against the float64 reference."""

from __future__ import annotations

import numpy as np
import pyopencl as cl
import pytest
from helpers import sphere_scene

import clraster as cr
from clraster import reference
from clraster.modes import SAMPLE_POSITION_UNIT, SAMPLE_POSITIONS


def _flat_colour_scene(mesh: cr.MeshData, camera: cr.Camera) -> cr.Scene:
    """Unlit: every covered sample is the base colour times the vertex colours."""
    material = cr.Material(base_color=(1.0, 1.0, 1.0), ambient=1.0, diffuse=0.0, specular=0.0)
    return cr.Scene((cr.Mesh(mesh, material),), camera=camera, lights=())


@pytest.mark.parametrize("msaa", [2, 4, 8, 16])
def test_msaa_matches_reference(ctx, scalar_ctx, msaa):
    scene = sphere_scene()
    res = (30, 40)
    ref = reference.render(scene, resolution=res, msaa=msaa)
    for context in (ctx, scalar_ctx):
        got = cr.render(context, scene, resolution=res, msaa=msaa)
        # At a silhouette or crease one of msaa samples may change owner under
        # snapping (1/256 px): 1/msaa of a colour step of at most 1; elsewhere the
        # 1-sample bound of test_frame_render (5e-3: snapping and float32 lighting).
        err = np.abs(got.color - ref.color)
        assert err.max() < 1 / msaa + 5e-3, err.max()
        assert err.mean() < 2e-3
        alpha = got.color[..., 3]
        levels = np.unique(np.round(alpha * msaa))
        assert len(levels) == msaa + 1  # every coverage count appears on the silhouette
        assert np.allclose(alpha * msaa, np.round(alpha * msaa), atol=1e-5)


@pytest.mark.parametrize("msaa", [2, 4, 8, 16])
def test_coverage_of_an_edge_counts_the_standard_samples(ctx, msaa):
    """A vertical and a horizontal edge at a known fraction of a pixel: each pixel's
    alpha is the share of the standard sample positions on the covered side (a wrong
    position, an ordered grid, or a lost sample would change the count)."""
    res = (16, 16)
    cut = 7 + 5 / 16  # the edges' pixel coordinate, in a column and a row of pixels
    # a rectangle covering x < cut and y < cut (pixels, y down): NDC from pixels
    x1, y1 = cut / 16 * 2 - 1, 1 - cut / 16 * 2
    clip = np.array([[-2, 2, 0, 1], [-2, y1, 0, 1], [x1, y1, 0, 1], [x1, 2, 0, 1]], np.float32)
    mesh = cr.MeshData(np.array(clip[:, :3], np.float64), np.array([[0, 1, 2], [0, 2, 3]]))
    # an identity camera: clip = world for this frame (eye at +z looking down -z with
    # no perspective would need a matrix; the frame instead rasterizes clip space)
    frags = [cr.rasterize(ctx, clip, mesh.faces, res,
                          sample_offset=(dx / SAMPLE_POSITION_UNIT, dy / SAMPLE_POSITION_UNIT))
             for dx, dy in SAMPLE_POSITIONS[msaa]]
    inside = np.mean([f.tri_id >= 0 for f in frags], axis=0)
    offsets = np.array(SAMPLE_POSITIONS[msaa]) / SAMPLE_POSITION_UNIT
    want_x = np.mean(7.5 + offsets[:, 0] < cut)   # the column of pixels the edge cuts
    want_y = np.mean(7.5 + offsets[:, 1] < cut)
    assert inside[3, 7] == want_x and inside[7, 3] == want_y
    assert inside[7, 7] == np.mean((7.5 + offsets[:, 0] < cut) & (7.5 + offsets[:, 1] < cut))
    assert (inside[:7, :7] == 1).all() and (inside[8:] == 0).all() and (inside[:, 8:] == 0).all()
    assert 0 < want_x < 1 and 0 < want_y < 1


def _zigzag_scene() -> cr.Scene:
    """A strip facing the camera whose vertex colours alternate 0 and 1 every column of
    vertices, about 2 pixels apart at 32 px wide: the colour changes by about half a
    unit a pixel, so where in the pixel it is shaded shows."""
    columns = 17
    x = np.linspace(-1, 1, columns)
    vertices = np.array([[xi, yi, 0.0] for xi in x for yi in (-0.5, 0.5)])
    colors = np.array([[c, c, c] for c in (np.arange(columns) % 2) for _ in range(2)], float)
    faces = [[2 * i, 2 * i + 2, 2 * i + 3] for i in range(columns - 1)] + \
        [[2 * i, 2 * i + 3, 2 * i + 1] for i in range(columns - 1)]
    mesh = cr.MeshData(vertices, np.array(faces), colors=colors)
    return _flat_colour_scene(mesh, cr.Camera(eye=(0.0, 0.0, 2.5), fov_y=45))


def test_colour_is_shaded_at_the_centre_inside_a_triangle_and_at_the_centroid_at_edges(ctx):
    """Where every sample of a pixel sees one triangle the colour is shaded once, at the
    pixel centre, as a frame without multisampling shades it (at the first sample,
    (-2, -6)/16 px away, the ramp's colour moved by about 0.06: the whole image
    shifted); where a triangle covers some of the samples, at their centroid, inside
    it, as the reference does."""
    scene = _zigzag_scene()
    res = (32, 32)
    got = cr.render(ctx, scene, resolution=res, msaa=4, shading="phong")
    ref = reference.render(scene, resolution=res, msaa=4, shading="phong")
    plain = cr.render(ctx, scene, resolution=res, shading="phong")
    mesh = scene.meshes[0].data
    clip = np.column_stack([mesh.vertices, np.ones(len(mesh.vertices))]) \
        @ scene.camera.view_proj(res).T
    planes = [reference.rasterize(clip, mesh.faces, res, sample_offset=offset)
              for offset in reference.sample_offsets(4)]
    ids = np.stack([p.tri_id for p in planes])
    inner = np.all(ids == ids[0], axis=0) & (ids[0] >= 0)
    edge = ~np.all(ids == ids[0], axis=0) & np.all(ids >= 0, axis=0)
    assert inner.sum() > 100 and edge.sum() > 50
    # interpolation of the colours: snapping (1/512 px) at a slope of ~0.5 a pixel,
    # and float32: 3e-3
    assert np.abs(got.color - plain.color)[inner].max() < 3e-3
    assert np.abs(got.color - ref.color)[inner].max() < 3e-3
    # at the edges a sample within snapping of the edge between two triangles may
    # change owner (a quarter of a colour step there; rare); otherwise the same 3e-3
    edge_err = np.abs(got.color - ref.color)[edge][:, 0]
    assert np.median(edge_err) < 3e-3 and edge_err.max() < 0.25 + 3e-3


def test_msaa_with_supersampling_matches_reference(ctx):
    scene = sphere_scene()
    res = (16, 20)
    got = cr.render(ctx, scene, resolution=res, msaa=4, spp=4)
    ref = reference.render(scene, resolution=res, msaa=4, spp=4)
    err = np.abs(got.color - ref.color)
    assert err.max() < 1 / 16 + 5e-3  # one of 16 samples may change owner (as above)
    assert err.mean() < 2e-3
    assert len(np.unique(np.round(got.color[..., 3] * 16))) > 8


def test_channels_are_the_first_samples(ctx):
    """Depth, ids, normals...: those of the pixel's first sample, with colour or not."""
    scene = sphere_scene()
    res = (24, 32)
    outputs = ("color", "depth", "tri_id", "normal")
    with_colour = cr.render(ctx, scene, resolution=res, msaa=8, outputs=outputs)
    without = cr.render(ctx, scene, resolution=res, msaa=8, outputs=outputs[1:])
    for name in outputs[1:]:
        assert np.array_equal(with_colour.outputs[name], without.outputs[name])
    ref = reference.render(scene, resolution=res, msaa=8)
    assert np.array_equal(without.tri_id >= 0, ref.tri_id >= 0)
    plain = cr.render(ctx, scene, resolution=res, outputs=("tri_id",))
    assert not np.array_equal(plain.tri_id, without.tri_id)  # not the pixel centre's


def test_batch_equals_frames(ctx):
    scene = sphere_scene()
    cameras = [cr.Camera(eye=(0.5, 1.0, 3.0), fov_y=45), cr.Camera(eye=(2, 0.5, 2), fov_y=40)]
    batch = cr.render_batch(ctx, scene, cameras, resolution=(20, 24), msaa=4)
    for camera, frame in zip(cameras, batch.frames):
        one = cr.render(ctx, cr.Scene(scene.meshes, camera=camera, lights=scene.lights),
                        resolution=(20, 24), msaa=4)
        assert np.array_equal(frame.color, one.color)
        assert np.array_equal(frame.depth, one.depth)


def test_a_frame_without_msaa_builds_none_of_it(ctx):
    scene = sphere_scene(subdivisions=1)
    fresh = cr.Context(ctx.device)
    cr.render(fresh, scene, resolution=(8, 8))
    assert not any("CENTROID_OF" in " ".join(b.options) or "SAMPLES" in " ".join(b.options)
                   for b in fresh.builds)
    frame = cr.render(fresh, scene, resolution=(8, 8), msaa=4)
    assert frame.variant.msaa == 4
    assert any("-DCENTROID_OF=4" in b.options for b in fresh.builds)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"msaa": 3}, "msaa: 3 is not one of 1, 2, 4, 8, 16"),
    ({"msaa": True}, "msaa: True"),
    ({"msaa": 4, "aa": "analytic"}, "both antialias the edges"),
])
def test_bad_msaa_is_refused(ctx, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cr.render(ctx, sphere_scene(subdivisions=1), resolution=(8, 8), **kwargs)


@pytest.mark.parametrize("offset", [(0.1, 0.0), (0.0, 0.75), ("a", 0), (0.5,)])
def test_bad_sample_offsets_are_refused(ctx, offset):
    with pytest.raises((ValueError, TypeError), match="sample_offset"):
        cr.rasterize(ctx, np.zeros((3, 4), np.float32), [[0, 1, 2]], (4, 4),
                     sample_offset=offset)


@pytest.mark.parametrize("tile_size", [4, 16, 64])
def test_one_setup_for_every_sample_is_a_pass_a_sample_bit_for_bit(ctx, tile_size):
    """The frame's samples share one setup and one binning (setup grows the bounds and
    tile tests; offset_tris moves each sample's edges, or the stamp kernel tests every
    sample in one pass): every plane equals the raster of its sample alone, ids,
    weights and depth, on both raster kernels and both multisampled forms, with
    triangles crossing the near plane (clipped pieces) among them. Either way, given
    the buffers over every plane, the pixels whose samples differ are flagged and each
    later plane's pixels to shade listed (the one pass writes them, classify_samples
    after a pass a sample); leaving the later planes' weights unwritten, the one pass
    writes their ids at the flagged pixels alone (the shading reads them nowhere
    else)."""
    from clraster.frame.clock import StageClock
    from clraster.frame.msaa import plane_stride, sample_offsets
    from clraster.frame.raster import (
        ONE_PASS_TILE_SAMPLES,
        SampleOutputs,
        mixed_bytes,
        rasterize_samples_to_device,
        rasterize_to_device,
    )
    from clraster.frame.variant import RasterKey

    rng = np.random.default_rng(5)
    n = 120
    centre = rng.uniform(-1, 1, (n, 1, 2))
    xy = centre + 0.3 * rng.normal(0, 1, (n, 3, 2))
    w = rng.uniform(0.5, 3.0, (n, 3, 1))
    z = rng.uniform(-1.2, 0.95, (n, 3, 1))  # some vertices before the near plane
    pos = np.concatenate([xy * w, z * w, w], axis=2).reshape(-1, 4).astype(np.float32)
    tris = np.arange(3 * n).reshape(n, 3)
    h, wd = 37, 53
    for lanes in (0, ctx.policy.stamp_lanes or 8):
        key = RasterKey(tile_size=tile_size, stamp_lanes=lanes)
        for msaa, given, first_weights in ((4, False, False), (4, True, False),
                                           (16, False, False), (16, True, False),
                                           (4, True, True), (16, True, True)):
            offsets = sample_offsets(msaa)
            stride = plane_stride(ctx, h * wd)
            whole = tuple(ctx.buffer(size * stride * msaa) for size in (4, 4, 8))
            # stale ids in the later planes: where the one pass writes them alone, it
            # must write every pixel the shading reads there
            cl.enqueue_fill_buffer(ctx.queue, whole[0], np.int32(12345), 0, 4 * stride * msaa)
            outputs = SampleOutputs(planes=whole, stride=stride,
                                    mixed=ctx.buffer(mixed_bytes(h * wd)),
                                    lists=ctx.buffer(4 * stride * (msaa - 1)),
                                    counts=ctx.upload(np.zeros(msaa - 1, np.int32),
                                                      writable=True))
            planes = [tuple(ctx.sub_buffer(b, size * stride * s, size * h * wd)
                            for b, size in zip(whole, (4, 4, 8))) for s in range(msaa)]
            clock = StageClock()
            shared = rasterize_samples_to_device(
                ctx, pos, tris, h, wd, key, clock, offsets, planes,
                shared=outputs if given else None, first_plane_weights=first_weights)
            # the stamp kernel takes every sample in one launch where asked and the tile's
            # samples fit its arrays; otherwise a launch a sample, then the classification
            rasters = sum(stage == "raster" for stage, _ in clock._kernels)
            one_pass = given and lanes and tile_size ** 2 * msaa <= ONE_PASS_TILE_SAMPLES
            assert rasters == (1 if one_pass else msaa + given), (lanes, msaa)
            alone = [rasterize_to_device(ctx, pos, tris, h, wd, key, StageClock(),
                                         sample_offset=offset).read(ctx) for offset in offsets]
            ids = np.array([a.tri_id for a in alone])
            differ = np.any(ids[1:] != ids[0], axis=0)
            assert differ.mean() > 0.05
            if given:
                flags = np.empty(mixed_bytes(h * wd), np.uint8)
                counts = np.empty(msaa - 1, np.int32)
                lists = np.empty((msaa - 1) * stride, np.int32)
                for host, device in ((flags, outputs.mixed), (counts, outputs.counts),
                                     (lists, outputs.lists)):
                    cl.enqueue_copy(ctx.queue, host, device)
                assert np.array_equal(flags[:h * wd].reshape(h, wd), differ.astype(np.uint8))
                for s in range(1, msaa):  # the first of a pixel's samples to see its face
                    first = (ids[s] >= 0) & np.all(ids[:s] != ids[s], axis=0)
                    assert first.sum() > 0
                    listed = lists[(s - 1) * stride:][:counts[s - 1]]
                    assert np.array_equal(np.sort(listed), np.flatnonzero(first)), s
            for s, (frags, sample) in enumerate(zip(shared, alone)):
                assert (sample.tri_id >= 0).mean() > 0.2
                if s and frags.bary is None:  # the ids at the flagged pixels alone
                    assert first_weights and frags.depth is None
                    ids = np.empty(h * wd, np.int32)
                    cl.enqueue_copy(ctx.queue, ids, frags.tri_id)
                    assert np.array_equal(ids.reshape(h, wd)[differ], sample.tri_id[differ])
                    continue
                got = frags.read(ctx)
                assert np.array_equal(got.tri_id, sample.tri_id), (lanes, msaa, s)
                assert np.array_equal(got.bary, sample.bary)
                assert np.array_equal(got.depth, sample.depth)


@pytest.mark.parametrize("per_pixel", [False, True])
def test_textured_msaa_matches_reference(ctx, scalar_ctx, per_pixel):
    """The later planes' samples are shaded packed, each lane its own pixel: the
    texture's coordinates (per vertex), or its per-pixel mapping (a lane at a time),
    must be those of each lane's own pixel."""
    tex = cr.Texture(cr.textures.checkerboard(128, 8))
    mat = cr.Material(base_color=(1, 1, 1), texture=tex, filter="bilinear",
                      mapping=cr.Mapping.projection("cylindrical", radius=1.0, height=2.0,
                                                    per_pixel=per_pixel))
    scene = cr.Scene((cr.Mesh(cr.meshes.cylinder(segments=24, caps=False), mat),),
                     camera=cr.Camera(eye=(0.0, 0.5, 3.5)),
                     lights=(cr.Light(direction=(0, 0, -1)),))
    res = (48, 48)
    ref = reference.render(scene, resolution=res, msaa=4)
    for context in (ctx, scalar_ctx):
        got = cr.render(context, scene, resolution=res, msaa=4)
        err = np.abs(got.color - ref.color)
        # as test_msaa_matches_reference: a sample may change owner under snapping
        # (1/4 of a colour step of at most 1); elsewhere texturing's 1-sample bound
        # (test_frame_shade_texturing: 2e-2 at checker edges, far less on average)
        assert err.max() < 1 / 4 + 2e-2, err.max()
        assert err.mean() < 3e-3, err.mean()


def test_cut_outs_multisample_alike_in_one_pass_and_in_a_pass_a_sample(ctx, monkeypatch):
    """The alpha test at each sample's own weights: the stamp kernel's pass over every
    sample gives the frame a pass a sample gives, bit for bit, and both the reference's
    coverage of the fence's bands."""
    from test_frame_shade_texturing import fence_scene

    import clraster.frame.raster as raster_stage

    scene, res = fence_scene(), (40, 56)
    one_pass = cr.render(ctx, scene, resolution=res, msaa=4)
    assert one_pass.variant.cutouts
    monkeypatch.setattr(raster_stage, "ONE_PASS_TILE_SAMPLES", 0)
    passes = cr.render(ctx, scene, resolution=res, msaa=4)
    assert np.array_equal(one_pass.tri_id, passes.tri_id)
    assert np.array_equal(one_pass.color, passes.color)
    ref = reference.render(scene, resolution=res, msaa=4)
    err = np.abs(one_pass.color - ref.color)
    # as test_msaa_matches_reference: a sample may change owner under snapping, or its
    # alpha test flip where a band's edge passes it (1/4 of a colour step of at most 1)
    assert err.max() < 1 / 4 + 5e-3, err.max()
    assert err.mean() < 3e-3, err.mean()


def test_later_planes_shade_alike_from_solved_and_from_stored_weights(ctx, monkeypatch):
    """The one-pass raster leaves the later planes' weights unwritten (their shading
    solves them at the centroid); shading from weights the raster wrote, moved there
    along their derivatives, gives the same colours but for the move's second order,
    and the solved ones are the nearer to the reference's."""
    import clraster.frame.render as render_stage

    scene = sphere_scene()
    res = (36, 48)
    solved = cr.render(ctx, scene, resolution=res, msaa=4)
    assert any("-DFIRST_PLANE_WEIGHTS" in b.options for b in ctx.builds)
    assert any("-DCENTROID_SOLVED" in b.options for b in ctx.builds)
    original = render_stage.rasterize_samples_to_device
    monkeypatch.setattr(render_stage, "rasterize_samples_to_device",
                        lambda *a, **k: original(*a, **dict(k, first_plane_weights=False)))
    stored = cr.render(ctx, scene, resolution=res, msaa=4)
    assert np.array_equal(solved.tri_id, stored.tri_id)
    # the move's second order: 1.2e-3 of colour at most here, at the rim (measured)
    differ = np.abs(solved.color - stored.color).max(axis=-1)
    assert differ.max() < 3e-3
    ref = reference.render(scene, resolution=res, msaa=4)
    moved = differ > 1e-5
    assert moved.sum() > 50  # the later planes' pixels: the edges

    def error(frame):
        return np.abs(frame.color - ref.color).max(axis=-1)[moved].mean()
    assert error(solved) < error(stored)
