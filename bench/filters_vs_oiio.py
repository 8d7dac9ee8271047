"""Each texture filter's error on grazing footprints, and OpenImageIO's on the same points.

python bench/filters_vs_oiio.py   (from the repo root)

The footprints, the ground truth and the OpenImageIO lookup are the ones
tests/test_frame_sample.py asserts on; this prints the figures."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

import clraster as cr
from clraster.bench.filters import grazing_footprints, ground_truth, oiio_lookup
from clraster.modes import FILTERS


def main() -> None:
    ctx = cr.Context()
    img = cr.textures.checkerboard(256, 16)
    st, dx, dy = grazing_footprints()
    truth = ground_truth(img, ("repeat", "repeat"), st, dx, dy)
    tex = cr.Texture(img)
    print(f"{len(st)} grazing footprints, 256x256 checkerboard, RMSE against ground truth")
    for f in FILTERS:
        out = cr.sample(ctx, tex, st, dx, dy, filter=f)
        times = []
        for _ in range(5):
            start = time.perf_counter()
            cr.sample(ctx, tex, st, dx, dy, filter=f)
            times.append(time.perf_counter() - start)
        rmse = np.sqrt(((out - truth) ** 2).mean())
        print(f"clraster {f:13s} RMSE {rmse:.5f}  sample() {1e3 * statistics.median(times):.2f} ms")
    folder = Path(tempfile.mkdtemp())
    src, tx = folder / "checker.exr", folder / "checker.tx"
    oiio.ImageBuf(img).write(str(src))
    oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, str(src), str(tx), oiio.ImageSpec())
    for name, mode in (("bilinear", oiio.MipMode.NoMIP), ("trilinear", oiio.MipMode.Trilinear),
                       ("aniso", oiio.MipMode.Aniso)):
        theirs = oiio_lookup(tx, st, dx, dy, ("repeat", "repeat"), oiio.InterpMode.Bilinear,
                                mode, 3)
        print(f"OpenImageIO {name:10s} RMSE {np.sqrt(((theirs - truth) ** 2).mean()):.5f}")


if __name__ == "__main__":
    main()
