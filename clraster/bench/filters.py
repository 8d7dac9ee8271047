"""Texture filters on grazing footprints against a supersampled ground truth and
against OpenImageIO's TextureSystem: shared by the tests and bench/filters_vs_oiio.py."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio

from ..reference import bilinear
from ..scene.textures import Texture

OIIO_WRAP = {"repeat": oiio.Wrap.Periodic, "clamp": oiio.Wrap.Clamp, "mirror": oiio.Wrap.Mirror}


def oiio_lookup(path, st, dx, dy, wrap, interp, mipmode, nchannels, aniso=16):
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
    tex = Texture(img, wrap=wrap)
    a = (np.arange(n) + 0.5) / n - 0.5
    u, v = np.meshgrid(a, a)
    offsets = u.ravel()[:, None, None] * dx[None] + v.ravel()[:, None, None] * dy[None]
    pts = (st[None] + offsets).reshape(-1, 2).astype(np.float64)
    return bilinear(tex, pts)[:, :3].reshape(n * n, len(st), 3).mean(axis=0)
