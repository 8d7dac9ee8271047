"""Stiff and extreme cases: each gives finite output, the same result for every tile
size, and an error against the float64 reference within a stated bound."""
from __future__ import annotations

import pytest

from clraster.bench import stability


@pytest.mark.parametrize("case", stability.CASES, ids=lambda c: c.__name__)
def test_benchmark_stability_cases_hold_their_bounds(ctx, case):
    """The stability section of the benchmark report: each case finite, the same for
    every tile size, and within its stated bound."""
    result = case(ctx)
    assert result.finite and result.tile_invariant, result
    assert result.worst <= result.bound, result
