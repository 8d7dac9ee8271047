"""Textures: pyramids, files, the kernel sampler against OpenImageIO and ground truth."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

import clraster as cr
from clraster.textures import FILTERS, Texture, level_sizes, sample, srgb_to_linear

OIIO_WRAP = {"repeat": oiio.Wrap.Periodic, "clamp": oiio.Wrap.Clamp, "mirror": oiio.Wrap.Mirror}


@pytest.mark.parametrize(("w", "h"), [(1, 1), (1, 7), (16, 16), (37, 23), (1024, 3), (5, 64)])
def test_level_count_and_sizes(w, h):
    tex = Texture(np.zeros((h, w, 3), np.float32))
    assert len(tex.levels) == int(np.floor(np.log2(max(w, h)))) + 1
    assert tex.levels[-1].shape[:2] == (1, 1)
    for (lw, lh), lv in zip(level_sizes(w, h), tex.levels):
        assert lv.shape == (lh, lw, 3)


@pytest.mark.parametrize("n", [0, 1, 4, 9])
def test_pyramid_texel_count_is_four_thirds_not_the_lectures(n):
    tex = Texture(np.zeros((2**n, 2**n), np.float32))
    assert tex.texel_count == (4 ** (n + 1) - 1) // 3
    if n > 1:  # the lecture's 2^(2n-1) is wrong
        assert tex.texel_count != 2 ** (2 * n - 1)


@pytest.mark.parametrize("mip_filter", ["box", "lanczos"])
@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_constant_image_stays_constant(mip_filter, wrap):
    tex = Texture(np.full((37, 50, 2), [0.3, 0.7], np.float32), wrap=wrap,
                  mip_filter=mip_filter)
    for lv in tex.levels:
        assert np.allclose(lv, [0.3, 0.7], atol=1e-6)


def test_box_of_odd_size_does_not_shift():
    """On an odd size each texel of the next level is the exact average of the span
    of the image it covers, [i, i + 1] * 37 / 18 texels: the image does not shift (a
    plain 2x2 mean would drop the last column and move the picture by 1/37)."""
    w = 37
    values = np.random.default_rng(5).random(w).astype(np.float64)
    tex = Texture(np.tile(values.astype(np.float32), (4, 1)), wrap="clamp")
    lv = tex.levels[1][0, :, 0]
    edges = np.arange(lv.size + 1) * (w / lv.size)
    integral = np.interp(edges, np.arange(w + 1), np.concatenate([[0], np.cumsum(values)]))
    assert np.allclose(lv, np.diff(integral) / (w / lv.size), atol=1e-6)
    # A linear ramp (value = x) keeps its values at the new texel centres.
    ramp = np.tile(np.arange(w, dtype=np.float32) + 0.5, (4, 1))
    centres = (np.arange(lv.size) + 0.5) * (w / lv.size)
    # (within 0.03: the texels are a staircase, not a line, sampled at a 37/18 step)
    assert np.allclose(Texture(ramp, wrap="clamp").levels[1][0, :, 0], centres, atol=0.03)
    lanczos = Texture(ramp, wrap="clamp", mip_filter="lanczos").levels[1][0, :, 0]
    inner = slice(3, -3)  # away from the border, a symmetric filter keeps a ramp
    assert np.allclose(lanczos[inner], centres[inner], atol=0.03)


def test_box_is_the_lectures_2x2_average():
    img = np.random.default_rng(1).random((8, 8, 3)).astype(np.float32)
    lv = Texture(img).levels[1]
    expect = img.reshape(4, 2, 4, 2, 3).mean(axis=(1, 3))
    assert np.allclose(lv, expect, atol=1e-7)


def test_lanczos_is_sharper_than_box():
    """On a zone plate the Lanczos level keeps more contrast below its Nyquist limit."""
    img = cr.textures.zone_plate(256, frequency=0.2)
    box = Texture(img, mip_filter="box").levels[1]
    lanczos = Texture(img, mip_filter="lanczos").levels[1]
    assert lanczos.std() > box.std()


def test_srgb_is_decoded_before_filtering(tmp_path):
    img = np.zeros((2, 2, 3), np.uint8)
    img[0, 0] = 255
    path = tmp_path / "t.png"
    buf = oiio.ImageBuf(img)
    assert buf.write(str(path))
    tex = Texture.from_file(path)
    assert np.allclose(tex.levels[0][0, 1], 0) and np.allclose(tex.levels[0][0, 0], 1)
    # The 1x1 level averages linear light: 1/4, not the sRGB value's quarter.
    assert np.allclose(tex.levels[-1], 0.25, atol=1e-6)
    assert np.allclose(srgb_to_linear(np.float32(128 / 255)), 0.21586, atol=1e-5)


def test_maketx_levels_are_used(tmp_path):
    img = np.random.default_rng(2).random((32, 64, 3)).astype(np.float32)
    src = tmp_path / "src.exr"
    oiio.ImageBuf(img).write(str(src))
    tx = tmp_path / "t.tx"
    config = oiio.ImageSpec()
    config.attribute("maketx:filtername", "lanczos3")
    assert oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, str(src), str(tx), config)
    tex = Texture.from_file(tx)
    inp = oiio.ImageInput.open(str(tx))
    assert inp.seek_subimage(0, 3)
    stored = inp.read_image(oiio.FLOAT)
    inp.close()
    assert np.array_equal(tex.levels[3], stored)
    assert not np.allclose(tex.levels[3], Texture(img).levels[3], atol=1e-4)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"image": np.zeros((4, 4, 5))}, "image: expected shape"),
    ({"image": np.full((2, 2), np.nan)}, "must be finite"),
    ({"image": np.zeros((2, 2)), "wrap": "tile"}, "wrap: 'tile' is not one of"),
    ({"image": np.zeros((2, 2)), "wrap": ("clamp",)}, "wrap: expected a mode or"),
    ({"image": np.zeros((2, 2)), "mip_filter": "gauss"}, "mip_filter"),
    ({"image": np.zeros((2, 2)), "colorspace": "rec2020"}, "colorspace"),
])
def test_texture_rejects_bad_input(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        Texture(**kwargs)


def test_missing_and_corrupt_texture_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="texture file not found"):
        Texture.from_file(tmp_path / "none.png")
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(ValueError, match="bad.png"):
        Texture.from_file(bad)


# --- the sampler --------------------------------------------------------------

def _oiio_lookup(path, st, dx, dy, wrap, interp, mipmode, nchannels, aniso=16):
    ts = oiio.TextureSystem(shared=False)
    opt = oiio.TextureOpt()
    opt.swrap, opt.twrap = OIIO_WRAP[wrap[0]], OIIO_WRAP[wrap[1]]
    opt.interpmode = interp
    opt.mipmode = mipmode
    opt.anisotropic = aniso
    out = np.array([ts.texture(str(path), opt, float(s), float(t), float(a), float(b),
                               float(c), float(d), nchannels)
                    for (s, t), (a, b), (c, d) in zip(st, dx, dy)])
    ts.destroy(ts)
    return out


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
    theirs = _oiio_lookup(path, st, zero, zero, wrap, oiio.InterpMode.Bilinear,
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


def grazing_footprints(n_rows=24, width=16):
    """Texture coordinates and derivatives of pixels on a plane seen at a grazing angle
    (rows further away are more minified and more anisotropic)."""
    rows = np.linspace(0.05, 0.95, n_rows)
    cols = np.linspace(-0.9, 0.9, width)
    yy, xx = np.meshgrid(rows, cols, indexing="ij")
    # Camera at height 1 looking along +t; screen y = 1 / distance.
    dist = 1.0 / (0.02 + 0.25 * yy)
    s = xx * dist * 0.05 + 0.37
    t = dist * 0.05
    dsdx = dist * 0.05 * 2 / 256 * np.ones_like(s)
    dtdy = -(0.05 * 0.25) * dist**2 * 2 / 256 / 1.0
    st = np.column_stack([s.ravel(), t.ravel()]).astype(np.float32)
    dx = np.column_stack([dsdx.ravel(), np.zeros(s.size)]).astype(np.float32)
    dy = np.column_stack([np.zeros(s.size), dtdy.ravel()]).astype(np.float32)
    return st, dx, dy


def ground_truth(img, wrap, st, dx, dy, n=48):
    """The box-filtered average of the bilinear level 0 over each pixel's footprint."""
    from clraster.reference import bilinear
    tex = Texture(img, wrap=wrap)
    a = (np.arange(n) + 0.5) / n - 0.5
    u, v = np.meshgrid(a, a)
    offsets = u.ravel()[:, None, None] * dx[None] + v.ravel()[:, None, None] * dy[None]
    pts = (st[None] + offsets).reshape(-1, 2).astype(np.float64)
    return bilinear(tex, pts)[:, :3].reshape(n * n, len(st), 3).mean(axis=0)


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
        theirs = _oiio_lookup(path, st, dx, dy, ("repeat", "repeat"),
                              oiio.InterpMode.Bilinear, mode, 3)
        oiio_err = np.sqrt(((theirs - truth) ** 2).mean())
        assert err[ours] <= oiio_err * 1.05, (ours, err[ours], oiio_err)
