"""Textures: pyramids, files, the kernel sampler against OpenImageIO and ground truth."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

import clraster as cr
from clraster.scene.textures import Texture, level_sizes, srgb_to_linear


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
    # the file's 8 bits a channel are kept (OpenImageIO hands floats): 16-bit unorm texels
    assert tex.source_bits == 8 and tex.unorm16_exact and tex.colour_only() is tex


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
    assert tex.source_bits is None and not tex.unorm16_exact  # a float file: float texels


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"image": np.zeros((4, 4, 5))}, "image: expected shape"),
    ({"image": np.full((2, 2), np.nan)}, "must be finite"),
    ({"image": np.zeros((2, 2)), "wrap": "tile"}, "wrap: 'tile' is not one of"),
    ({"image": np.zeros((2, 2)), "wrap": ("clamp",)}, "wrap: expected a mode or"),
    ({"image": np.zeros((2, 2)), "mip_filter": "gauss"}, "mip_filter"),
    ({"image": np.zeros((2, 2)), "colorspace": "rec2020"}, "colorspace"),
    ({"image": np.zeros((2, 2)), "source_bits": 0}, "source_bits: expected a positive int"),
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


def test_truncated_png_is_one_message_and_nothing_on_stderr(tmp_path, capfd):
    whole = tmp_path / "whole.png"
    rng = np.random.default_rng(0)  # noise: the compressed pixel data is most of the file
    oiio.ImageBuf(rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)).write(str(whole))
    data = whole.read_bytes()
    cut = tmp_path / "cut.png"
    cut.write_bytes(data[:len(data) // 2])
    capfd.readouterr()
    with pytest.raises(ValueError, match=r"cut.png: cannot read mip level 0 \(.*end of file") \
            as error:
        Texture.from_file(cut)
    assert "\n" not in str(error.value)
    assert capfd.readouterr().err == ""  # libpng's own line went into the message
    assert Texture.from_file(whole).levels[0].shape == (64, 64, 3)


def test_texture_larger_than_memory_is_refused_before_allocating():
    huge = np.broadcast_to(np.float32(0.5), (2**20, 2**20, 4))  # a view: no memory yet
    with pytest.raises(MemoryError, match=r"needs about .* GiB for its pyramid"):
        cr.Texture(huge)
