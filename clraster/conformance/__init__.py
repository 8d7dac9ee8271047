"""Conformance: the differential harness against the float64 oracle (random cases
over every path of the pipeline, on every raster form) and `clraster check`, the
self-check a user runs on their own OpenCL device."""

from .cases import PATHS, RasterCase, draw_cases, make_case
from .harness import FORMS, FormContexts, RasterForm, Verdict, run_case, run_cases, summarize

__all__ = ["FORMS", "PATHS", "FormContexts", "RasterCase", "RasterForm", "Verdict",
           "draw_cases", "make_case", "run_case", "run_cases", "summarize"]
