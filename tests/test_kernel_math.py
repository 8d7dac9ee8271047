"""The kernels' own square roots, logarithms and powers (kernels/lane_ops.h: PoCL's
library functions are calls there, so the hot code has inline forms), at every lane
width the kernels are built for, against float64 numpy, with the special values OpenCL
defines; and its lane reductions, in both their forms."""

from __future__ import annotations

import numpy as np
import pyopencl as cl
import pytest

from clraster.context import KERNEL_DIR

SOURCE = """
#define LW {lw}
#include "lane_ops.h"
__kernel void k(__global const float *x, __global float *out)
{{
    const int i = get_global_id(0) * LW;
    const floatL v = *(__global const floatL *)(x + i);
    *(__global floatL *)(out + i) = FN({fn})(v);
}}
"""


def _run(ctx, fn: str, lw: int, x: np.ndarray) -> np.ndarray:
    program = cl.Program(ctx.cl_context, SOURCE.format(lw=lw, fn=fn)).build(
        options=["-I", str(KERNEL_DIR)])
    n = -(-x.size // 16) * 16  # whole vectors of any width
    padded = np.ones(n, np.float32)
    padded[:x.size] = x
    src = cl.Buffer(ctx.cl_context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                    hostbuf=padded)
    dst = cl.Buffer(ctx.cl_context, cl.mem_flags.WRITE_ONLY, padded.nbytes)
    program.k(ctx.queue, (n // lw,), None, src, dst)
    out = np.empty_like(padded)
    cl.enqueue_copy(ctx.queue, out, dst)
    return out[:x.size]


def _ulps(got: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """Error in units of float32's spacing at the exact value."""
    return np.abs(got.astype(np.float64) - exact) / np.spacing(np.abs(exact).astype(np.float32))


# Every float32 exponent of the normal range, with mantissas spread over each octave,
# and the values around 1 where log2 is near 0.
RNG = np.random.default_rng(7)
POSITIVE = np.concatenate([
    np.ldexp(RNG.uniform(1.0, 2.0, 20000), RNG.integers(-125, 127, 20000)),
    1.0 + RNG.uniform(-0.3, 0.4, 20000), [1.0, 2.0, 0.5, np.sqrt(2.0), 1e-37, 3e38]]
).astype(np.float32)


@pytest.mark.parametrize("lw", [1, 4, 8, 16])
def test_log2_within_opencls_bound_and_special_values(ctx, lw):
    got = _run(ctx, "log2_of", lw, POSITIVE)
    exact = np.log2(POSITIVE.astype(np.float64))
    away = np.abs(exact) > 1e-30  # log2(1) = 0 exactly: its error is absolute
    assert _ulps(got[away], exact[away]).max() <= 3.0  # OpenCL's bound for log2
    assert np.abs(got[~away]).max() <= 1e-7
    special = np.array([0.0, -0.0, -1.0, np.inf, np.nan], np.float32)
    out = _run(ctx, "log2_of", lw, special)
    assert out[0] == -np.inf and out[1] == -np.inf and np.isnan(out[2])
    assert out[3] == np.inf and np.isnan(out[4])


@pytest.mark.parametrize("lw", [1, 4, 8, 16])
def test_exp2_within_opencls_bound_and_special_values(ctx, lw):
    x = np.concatenate([RNG.uniform(-126.0, 127.4, 40000), RNG.uniform(-1.0, 1.0, 10000),
                        [0.0, 1.0, -1.0, 0.5, -126.0, 127.0]]).astype(np.float32)
    got = _run(ctx, "exp2_of", lw, x)
    exact = np.exp2(x.astype(np.float64))
    assert _ulps(got, exact).max() <= 3.0  # OpenCL's bound for exp2
    # below float32's normal range: 0 (no subnormals); past its top: inf
    special = np.array([-127.0, -200.0, -np.inf, 127.5, np.inf, np.nan], np.float32)
    out = _run(ctx, "exp2_of", lw, special)
    assert (out[:3] == 0.0).all() and (out[3:5] == np.inf).all() and np.isnan(out[5])


@pytest.mark.parametrize("lw", [1, 4, 8, 16])
def test_sqrt_and_rsqrt(ctx, lw):
    got = _run(ctx, "sqrt_of", lw, POSITIVE)
    exact = np.sqrt(POSITIVE.astype(np.float64))
    assert _ulps(got, exact).max() <= 0.5  # correctly rounded, as IEEE's square root
    got = _run(ctx, "rsqrt_of", lw, POSITIVE[POSITIVE < 1e37])
    exact = 1.0 / exact[POSITIVE < 1e37]
    assert _ulps(got, exact).max() <= 2.0  # OpenCL's bound for rsqrt
    assert _run(ctx, "rsqrt_of", lw, np.array([0.0], np.float32))[0] == np.inf


REDUCTIONS = """
#define LW {lw}
#include "lane_ops.h"
__kernel void k(__global const int *x, __global int *out)
{{
    const int i = get_global_id(0);
    const intL v = *(__global const intL *)(x + i * LW);
    out[4 * i] = FN(any_lane)(v < 0);
    out[4 * i + 1] = FN(all_lanes)(v < 0);
    out[4 * i + 2] = FN(hmax)(v);
    out[4 * i + 3] = FN(hsum)(v);
}}
"""


@pytest.mark.parametrize("lw", [4, 8, 16])
@pytest.mark.parametrize("portable", [False, True])
def test_lane_reductions(ctx, lw, portable):
    """A mask's any and all, a vector's largest lane and sum, by clang's reductions
    where the compiler has them and by the operators (LANE_OPERATORS, the form other
    compilers take), against numpy: vectors with no, some and every lane negative."""
    rng = np.random.default_rng(lw)
    rows = 60
    x = rng.integers(-1000, 1000, (rows, lw)).astype(np.int32)
    x[:20] = np.abs(x[:20])        # no lane negative
    x[20:40] = -np.abs(x[20:40]) - 1  # every lane negative
    x[40:, 0] = -5                 # some
    x[40:, 1] = 7
    options = ["-I", str(KERNEL_DIR)] + (["-DLANE_OPERATORS"] if portable else [])
    program = cl.Program(ctx.cl_context, REDUCTIONS.format(lw=lw)).build(options=options)
    src = cl.Buffer(ctx.cl_context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                    hostbuf=x)
    dst = cl.Buffer(ctx.cl_context, cl.mem_flags.WRITE_ONLY, 16 * rows)
    program.k(ctx.queue, (rows,), None, src, dst)
    out = np.empty((rows, 4), np.int32)
    cl.enqueue_copy(ctx.queue, out, dst)
    negative = x < 0
    assert np.array_equal(out[:, 0] != 0, negative.any(axis=1))
    assert np.array_equal(out[:, 1] != 0, negative.all(axis=1))
    assert np.array_equal(out[:, 2], x.max(axis=1))
    assert np.array_equal(out[:, 3], x.sum(axis=1))
