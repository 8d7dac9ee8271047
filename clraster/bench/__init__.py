"""Measuring code: the benchmark run and report, the llvmpipe peer, stability cases,
image metrics. Imported only by `clraster bench` (and its tests)."""
