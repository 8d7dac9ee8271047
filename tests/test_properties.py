"""Property-based tests: random shapes, dtypes and values into the public functions.
The outcome is a valid result or a documented error (ValueError, TypeError,
MemoryError), never a crash, a hang or a kernel fault."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import clraster as cr
from clraster.modes import FILTERS, RAYS, SURFACES
from clraster.scene.mapping import Mapping, map_points

SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
DOCUMENTED = (ValueError, TypeError, MemoryError)

floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
finite = st.floats(-1e6, 1e6, allow_nan=False, width=32)


@SETTINGS
@given(pos=hnp.arrays(st.sampled_from([np.float32, np.float64, np.int32, np.bool_]),
                      hnp.array_shapes(min_dims=1, max_dims=3, max_side=8), elements=None),
       tris=hnp.arrays(st.sampled_from([np.int32, np.int64, np.float32]),
                       hnp.array_shapes(min_dims=1, max_dims=3, max_side=6)),
       res=st.tuples(st.integers(-2, 40), st.integers(-2, 40)),
       tile=st.sampled_from([2, 4, 8, 12, 16, 64, 128, 256]))
def test_rasterize_any_input(ctx, pos, tris, res, tile):
    try:
        f = cr.rasterize(ctx, pos, tris, res, tile_size=tile)
    except DOCUMENTED:
        return
    assert f.tri_id.shape == res and np.isfinite(f.bary).all()
    assert ((f.tri_id >= -1) & (f.tri_id < len(tris))).all()


@SETTINGS
@given(pos=hnp.arrays(np.float32, st.tuples(st.integers(3, 12), st.just(4)), elements=floats),
       seed=st.integers(0, 1000), cull=st.sampled_from(["none", "back", "front"]))
def test_rasterize_any_values(ctx, pos, seed, cull):
    tris = np.random.default_rng(seed).integers(0, len(pos), (6, 3))
    try:
        f = cr.rasterize(ctx, pos, tris, (24, 24), cull=cull)
    except DOCUMENTED:
        assert not np.isfinite(pos).all()  # the only refusal here: non-finite positions
        return
    assert np.isfinite(f.bary).all() and (f.depth[f.tri_id >= 0] <= 1).all()


@SETTINGS
@given(st_=hnp.arrays(np.float32, st.tuples(st.integers(0, 9), st.just(2)), elements=finite),
       d=hnp.arrays(np.float32, st.tuples(st.just(9), st.just(2)), elements=floats),
       filter=st.sampled_from(FILTERS), aniso=st.floats(-1, 80),
       wrap=st.sampled_from(["repeat", "clamp", "mirror"]), size=st.integers(1, 9))
def test_sample_any_input(ctx, st_, d, filter, aniso, wrap, size):
    img = np.random.default_rng(size).random((size, size + 2, 3)).astype(np.float32)
    tex = cr.Texture(img, wrap=wrap)
    k = len(st_)
    try:
        out = cr.sample(ctx, tex, st_, d[:k], d[:k][::-1].copy(), filter=filter,
                        max_aniso=aniso)
    except DOCUMENTED:
        assert not 1 <= aniso <= 64
        return
    assert out.shape == (k, 3) and np.isfinite(out).all()
    assert (out >= img.min() - 1e-5).all() and (out <= img.max() + 1e-5).all()


@SETTINGS
@given(res=st.tuples(st.integers(-1, 30), st.integers(-1, 30)),
       spp=st.integers(-1, 20), tile=st.sampled_from([3, 4, 8, 16, 32]),
       shading=st.sampled_from(["flat", "gouraud", "phong", "toon"]),
       interp=st.sampled_from(["perspective", "screen"]))
def test_render_any_options(ctx, res, spp, tile, shading, interp):
    scene = cr.load_scene("configs/scenes/mapped_shapes.toml")
    try:
        frame = cr.render(ctx, scene, resolution=res, spp=spp, tile_size=tile,
                          shading=shading, interpolation=interp)
    except DOCUMENTED:
        return
    assert frame.color.shape == (*res, 4) and np.isfinite(frame.color).all()


@SETTINGS
@given(points=hnp.arrays(np.float64, st.tuples(st.integers(1, 20), st.just(3)),
                         elements=st.floats(-1e3, 1e3)),
       normals=hnp.arrays(np.float64, st.tuples(st.just(20), st.just(3)),
                          elements=st.floats(-1, 1)),
       surface=st.sampled_from(SURFACES), ray=st.sampled_from(RAYS),
       radius=st.floats(1e-3, 1e3))
def test_mapping_any_points(points, normals, surface, ray, radius):
    n = normals[: len(points)]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1), [0, 0, 1])
    m = Mapping(surface=surface, ray=ray, radius=radius, size=(radius,) * 3, height=radius)
    st_ = map_points(m, points, n, eye=np.array([0.0, 0.0, 5.0]), centroid=np.zeros(3))
    assert st_.shape == (len(points), 2) and np.isfinite(st_).all()
