"""render's analytic edge antialiasing (aa="analytic"): against the supersampled
image at the silhouettes, untouched elsewhere, with supersampling and in batches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import sphere_scene

import clraster as cr
from clraster import diff
from clraster.scene.flatten import flatten
from clraster.scene.meshes import edge_opposites

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _scenes():
    return {"sphere": sphere_scene(subdivisions=3),
            "spot": cr.load_scene(ROOT / "configs/scenes/spot_textured.toml")}


def _next_to_another_id(ids: np.ndarray) -> np.ndarray:
    """Pixels with a 4-neighbour of another id (or the background)."""
    near = np.zeros(ids.shape, bool)
    near[1:] |= ids[1:] != ids[:-1]
    near[:-1] |= ids[:-1] != ids[1:]
    near[:, 1:] |= ids[:, 1:] != ids[:, :-1]
    near[:, :-1] |= ids[:, :-1] != ids[:, 1:]
    return near


@pytest.mark.parametrize("name", ["sphere", "spot"])
def test_analytic_antialiasing_approaches_the_supersampled_edges(ctx, name):
    scene, size = _scenes()[name], (90, 160)
    plain = cr.render(ctx, scene, resolution=size)
    smooth = cr.render(ctx, scene, resolution=size, aa="analytic")
    truth = cr.render(ctx, scene, resolution=size, spp=64).color
    changed = np.abs(smooth.color - plain.color).max(-1) > 0
    # only pixels beside another triangle or the background change, and some do
    assert changed.sum() > 20
    assert not (changed & ~_next_to_another_id(plain.tri_id)).any()
    # ... towards the 64-sample image: there, the error falls at least by half (on the
    # sphere's silhouette 0.19 -> 0.05 RMS at this size)
    error = {k: np.sqrt(((img.color[changed] - truth[changed]) ** 2).mean())
             for k, img in (("plain", plain), ("smooth", smooth))}
    assert error["smooth"] < 0.5 * error["plain"], error
    # every other channel is the visibility's, unchanged
    assert np.array_equal(smooth.tri_id, plain.tri_id)
    assert np.array_equal(smooth.depth, plain.depth)
    assert smooth.variant.aa == "analytic" and plain.variant.aa == "none"


@pytest.mark.parametrize("name", ["sphere", "spot"])
def test_the_frames_antialias_is_the_differentiable_operation_bit_for_bit(ctx, name):
    """render's aa="analytic", in place (the pixels it changes listed with their values,
    then written), is clraster.diff.antialias, nvdiffrast's operation as clraster.torch
    runs it out of place, on the frame's own colour, ids and depth (rows flipped: that
    one's rows run up) and the scene's clip-space positions."""
    scene, size = _scenes()[name], (270, 480)
    plain = cr.render(ctx, scene, resolution=size)
    smooth = cr.render(ctx, scene, resolution=size, aa="analytic")
    flat = flatten(scene, normals=False, uv=False)
    clip = (np.column_stack([flat.positions, np.ones(len(flat.positions))])
            @ scene.camera.view_proj(size).T).astype(np.float32)
    faces = flat.faces.astype(np.int32)
    edges = diff.silhouettes(ctx, clip, 0, 1, faces, edge_opposites(faces, flat.positions))

    def rows_up(a):
        return np.ascontiguousarray(a[::-1])
    ours = diff.antialias(ctx, rows_up(plain.color)[None], rows_up(plain.tri_id).reshape(-1),
                          rows_up(plain.depth).reshape(-1).astype(np.float32), clip, 0, faces,
                          edges).reshape(*size, 4)[::-1]
    assert (np.abs(smooth.color - plain.color).max(-1) > 0).sum() > 20
    # the same arithmetic; but the clip-space positions here are numpy's float64 product,
    # the frame's the vertex kernel's, an ulp apart at a few vertices: where an edge's
    # crossing moves by that, a colour moves by some 1e-9 (one pixel of the spot here)
    assert np.abs(ours - smooth.color).max() < 1e-6


def test_the_antialias_kernels_refuse_indices_past_their_arrays(ctx):
    """clraster.diff (under clraster.torch) checks every index a kernel would follow:
    a topology of another mesh (nvdiffrast's topology_hash for other triangles) had
    read past the positions and crashed the process."""
    pos = np.array([[0, 0, 0, 1], [1, 0, 0, 1], [0, 1, 0, 1], [1, 1, 0, 1]], np.float32)
    faces = np.array([[0, 1, 2], [2, 1, 3]], np.int32)
    good = edge_opposites(faces)
    assert diff.silhouettes(ctx, pos, 0, 1, faces, good).shape == (1, 2)
    for bad_faces, opposite, message in (
            (faces, good[:1], r"opposite \(the topology\): expected shape \(2, 3\)"),
            (faces, good + 7, r"opposite \(the topology\): indices from 6 to 10, outside -1 to 3"),
            (faces + 1, good, r"faces: indices from 1 to 4, outside 0 to 3")):
        with pytest.raises(ValueError, match=message):
            diff.silhouettes(ctx, pos, 0, 1, bad_faces, opposite)
    color = np.zeros((1, 2, 2, 4), np.float32)
    depth = np.zeros(4, np.float32)
    edges = diff.silhouettes(ctx, pos, 0, 1, faces, good)
    with pytest.raises(ValueError, match=r"ids \(the triangle at each pixel\): indices from "
                                         r"-1 to 2, outside -1 to 1"):
        diff.antialias(ctx, color, np.array([-1, 0, 1, 2], np.int32), depth, pos, 0, faces,
                       edges)


def test_the_changed_pixels_list_counts_in_the_memory_a_frame_needs():
    """The pass lists at most every sample, an index and a value (20 bytes): a frame that
    fits in a device's memory without it (48 bytes a pixel by the estimate) may not
    with it."""
    from types import SimpleNamespace

    from clraster.frame.render import check_memory

    gib = 2 ** 30
    device = SimpleNamespace(device=SimpleNamespace(global_mem_size=gib,
                                                    max_mem_alloc_size=gib))
    side = int((0.8 * gib / 58) ** 0.5)  # 48 bytes a pixel fit in 80%, 68 do not
    check_memory(device, side, side, 1)
    with pytest.raises(MemoryError, match="needs about"):
        check_memory(device, side, side, 1, aa="analytic")


def test_coverage_becomes_fractional_alpha(ctx):
    """The colour is premultiplied with alpha as coverage: at the silhouette against an
    empty background, blended pixels take alpha strictly between 0 and 1."""
    smooth = cr.render(ctx, sphere_scene(), resolution=(64, 64), aa="analytic").color
    alpha = smooth[..., 3]
    partial = (alpha > 0) & (alpha < 1)
    assert partial.sum() > 10
    assert not smooth[alpha == 0][:, :3].any()  # premultiplied: no colour without coverage


def test_with_supersampling_and_in_batches(ctx):
    scene = sphere_scene()
    both = cr.render(ctx, scene, resolution=(48, 64), spp=4, aa="analytic")
    four = cr.render(ctx, scene, resolution=(48, 64), spp=4)
    assert both.color.shape == (48, 64, 4) and not np.array_equal(both.color, four.color)
    cameras = [dataclasses.replace(scene.camera, eye=eye) for eye in
               ((0.5, 1.0, 3.0), (-1.0, 0.5, 2.5))]
    batch = cr.render_batch(ctx, scene, cameras, resolution=(48, 64), aa="analytic")
    for camera, frame in zip(cameras, batch.frames):
        alone = cr.render(ctx, dataclasses.replace(scene, camera=camera),
                          resolution=(48, 64), aa="analytic")
        assert np.array_equal(frame.color, alone.color)


def test_only_a_frame_that_asks_builds_it(ctx):
    scene = sphere_scene()
    ctx_fresh = cr.Context(ctx.device)
    frame = cr.render(ctx_fresh, scene, resolution=(16, 16))
    assert all(b.kernel_file != "diff.cl" for b in frame.builds)
    frame = cr.render(ctx_fresh, scene, resolution=(16, 16), aa="analytic")
    assert [b.kernel_file for b in frame.builds] == ["diff.cl"]
    with pytest.raises(ValueError, match=r"aa: 'msaa' is not one of .*analytic"):
        cr.render(ctx, scene, resolution=(16, 16), aa="msaa")


def test_edges_join_across_seams_by_position():
    """Two triangles of a quad whose shared edge has split vertices (a seam of normals
    or texture coordinates) still face each other across it, given the positions."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [1, 1, 0], [0, 0, 0]],
                         float)
    faces = np.array([[0, 1, 2], [3, 5, 4]])  # 4 and 5 repeat 2 and 0
    assert (edge_opposites(faces) == -1).all()
    joined = edge_opposites(faces, positions)
    assert joined[0, 1] == 3 and joined[1, 0] == 1  # across the diagonal 0-2 / 5-4
    assert (np.delete(joined.reshape(-1), [1, 3]) == -1).all()
