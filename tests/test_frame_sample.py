"""Stiff and extreme cases: each gives finite output, the same result for every tile
size, and an error against the float64 reference within a stated bound."""
from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

import clraster as cr
from clraster.bench.filters import grazing_footprints, ground_truth, oiio_lookup
from clraster.frame.sample import sample
from clraster.modes import FILTERS
from clraster.scene.textures import Texture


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
    for f in FILTERS:
        out = cr.sample(ctx, tex, st, d, d, filter=f)
        assert np.isfinite(out).all() and (out >= img.min() - 1e-6).all() \
            and (out <= img.max() + 1e-6).all(), f


@pytest.mark.parametrize("wrap", [("repeat", "repeat"), ("clamp", "mirror"), ("mirror", "clamp")])
def test_bilinear_matches_openimageio(ctx, tmp_path, wrap):
    """One level, bilinear: both define the same thing, so they agree to rounding."""
    rng = np.random.default_rng(3)
    img = rng.random((13, 22, 3)).astype(np.float32)
    path = tmp_path / "t.exr"
    oiio.ImageBuf(img).write(str(path))
    st = rng.uniform(-1.5, 2.5, (300, 2)).astype(np.float32)
    zero = np.zeros_like(st)
    ours = sample(ctx, Texture(img, wrap=wrap), st, zero, zero, filter="bilinear")
    theirs = oiio_lookup(path, st, zero, zero, wrap, oiio.InterpMode.Bilinear,
                          oiio.MipMode.NoMIP, 3)
    # float32 coordinates: s * width carries ~1e-6 relative error, times a texel
    # step of at most 1 in value.
    assert np.abs(ours - theirs).max() < 2e-5


def test_nearest_picks_the_texel_containing_the_point(ctx):
    img = np.arange(12, dtype=np.float32).reshape(3, 4)
    tex = Texture(img, wrap="repeat")
    st = np.array([[0.01, 0.01], [0.26, 0.01], [0.99, 0.99], [1.26, 0.34], [-0.01, 0.5]],
                  np.float32)
    zero = np.zeros_like(st)
    got = sample(ctx, tex, st, zero, zero, filter="nearest")[:, 0]
    assert got.tolist() == [0, 1, 11, 5, 7]


def test_level_of_detail_extremes_are_defined(ctx):
    img = np.random.default_rng(4).random((64, 64, 3)).astype(np.float32)
    tex = Texture(img)
    st = np.full((4, 2), 0.3, np.float32)
    dx = np.array([[0, 0], [1e30, 0], [np.inf, 0], [np.nan, np.nan]], np.float32)
    dy = np.array([[0, 0], [0, 1e30], [0, np.inf], [np.nan, 0]], np.float32)
    for f in FILTERS:
        out = sample(ctx, tex, st, dx, dy, filter=f)
        assert np.isfinite(out).all(), f
        if f in ("trilinear", "nearest_mip", "bilinear_mip"):
            assert np.allclose(out[1:], tex.levels[-1][0, 0], atol=1e-6), f
    tri = sample(ctx, tex, st[:1], dx[:1], dy[:1], filter="trilinear")
    bil = sample(ctx, tex, st[:1], dx[:1], dy[:1], filter="bilinear")
    assert np.allclose(tri, bil)  # zero footprint: level 0


def test_lod_bias_moves_the_level(ctx):
    img = np.zeros((64, 64), np.float32)
    levels = [np.full((64 >> k, 64 >> k, 1), float(k), np.float32) for k in range(7)]
    tex = Texture(img, levels=tuple(levels))
    st = np.full((1, 2), 0.5, np.float32)
    dx = np.array([[4 / 64, 0]], np.float32)  # 4 texels per pixel: level 2
    dy = np.array([[0, 4 / 64]], np.float32)
    assert np.allclose(sample(ctx, tex, st, dx, dy, filter="trilinear"), 2)
    assert np.allclose(sample(ctx, tex, st, dx, dy, filter="trilinear", lod_bias=1.5), 3.5)
    assert np.allclose(sample(ctx, tex, st, dx, dy, filter="nearest_mip", lod_bias=0.6), 3)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"st": np.zeros((3, 3))}, "st: expected shape"),
    ({"dst_dx": np.zeros((2, 2))}, r"dst_dx: expected shape \(3, 2\)"),
    ({"filter": "cubic"}, "filter: 'cubic' is not one of"),
    ({"max_aniso": 0}, "max_aniso"),
    ({"lod_bias": np.nan}, "lod_bias"),
    ({"st": np.full((3, 2), np.inf)}, "st: all values must be finite"),
])
def test_sample_rejects_bad_input(ctx, kwargs, message):
    args = {"st": np.zeros((3, 2)), "dst_dx": np.zeros((3, 2)), "dst_dy": np.zeros((3, 2))}
    args.update(kwargs)
    with pytest.raises((ValueError, TypeError), match=message):
        sample(ctx, Texture(np.zeros((4, 4))), **args)


def test_filters_against_ground_truth_and_openimageio(ctx, tmp_path):
    """On a grazing footprint, error falls from nearest to bilinear to trilinear to
    anisotropic, and ours is no worse than OpenImageIO's for trilinear and aniso."""
    img = cr.textures.checkerboard(256, 16)
    st, dx, dy = grazing_footprints()
    truth = ground_truth(img, ("repeat", "repeat"), st, dx, dy)
    tex = Texture(img)
    err = {f: np.sqrt(((sample(ctx, tex, st, dx, dy, filter=f) - truth) ** 2).mean())
           for f in ("nearest", "bilinear", "trilinear", "aniso")}
    assert err["nearest"] > err["bilinear"] > err["trilinear"] > err["aniso"], err
    path = tmp_path / "checker.tx"
    src = tmp_path / "checker.exr"
    oiio.ImageBuf(img).write(str(src))
    assert oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, str(src), str(path),
                                          oiio.ImageSpec())
    for ours, mode in (("trilinear", oiio.MipMode.Trilinear), ("aniso", oiio.MipMode.Aniso)):
        theirs = oiio_lookup(path, st, dx, dy, ("repeat", "repeat"),
                              oiio.InterpMode.Bilinear, mode, 3)
        oiio_err = np.sqrt(((theirs - truth) ** 2).mean())
        assert err[ours] <= oiio_err * 1.05, (ours, err[ours], oiio_err)


