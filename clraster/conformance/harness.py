"""The differential harness: raster cases (cases.py) run on every raster form and
judged against the float64 oracle (`clraster.reference.rasterize` with snapping
margins).

What is judged, per case: at every pixel centre the oracle calls decided (farther
than SNAP_MARGIN_PX from every edge line, the near and far planes as lines of depth,
and not within both depth bounds of another surface), the triangle id must be the
oracle's exactly; where covered, the weights and depth must lie within the oracle's
bounds (twice the snap margin times their screen gradients, plus float32's part).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from .. import reference
from ..context import Context
from ..frame.msaa import rasterize_at_samples
from ..frame.raster import rasterize
from ..frame.render import render
from ..frame.vertex import to_clip
from ..modes import SUBPIXEL
from ..scene.flatten import flatten
from ..validate import TILE_SIZES
from .cases import RasterCase, make_case

# Snapping to 1/SUBPIXEL of a pixel moves a vertex by at most 1/(2 SUBPIXEL) along
# each axis, sqrt(2)/(2 SUBPIXEL) in all; a pixel centre decides only beyond twice
# that from an edge (the factor covers second-order terms and float64 clipping).
SNAP_MARGIN_PX = 2 * np.sqrt(2) / (2 * SUBPIXEL)


@dataclass(frozen=True)
class RasterForm:
    """A raster kernel and tile size. kernel: "stamps" (a work-item per tile testing
    `lanes` pixels at once, CPUs) or "pixels" (a work-item per pixel, GPUs)."""

    kernel: str
    lanes: int
    tile_size: int

    @property
    def name(self) -> str:
        kernel = f"stamps-{self.lanes}" if self.kernel == "stamps" else "pixels"
        return f"{kernel}/tile-{self.tile_size}"


KERNELS = (("stamps", 4), ("stamps", 8), ("stamps", 16), ("pixels", 0))
FORMS = tuple(RasterForm(k, lanes, t) for k, lanes in KERNELS for t in TILE_SIZES)


@dataclass(frozen=True)
class Verdict:
    """One case on one form. judged: decided pixel centres; covered: those the oracle
    covers. id_mismatches: judged pixels with another id. weight_excess, depth_excess:
    the largest error over its bound (<= 1 passes). finite: no NaN or inf where a
    value is defined."""

    path: str
    seed: int
    form: str
    judged: int
    covered: int
    id_mismatches: int
    weight_excess: float
    depth_excess: float
    finite: bool

    @property
    def ok(self) -> bool:
        return (self.finite and self.id_mismatches == 0 and self.weight_excess <= 1.0
                and self.depth_excess <= 1.0)

    def replay(self) -> str:
        """Python that renders this case again."""
        return (f"clraster.conformance.run_case(ctx, clraster.conformance.make_case("
                f"{self.path!r}, {self.seed}), '{self.form}')")


class FormContexts:
    """A Context for each raster kernel on one device (the kernel is a Context's
    choice), each with its own program cache."""

    def __init__(self, device: object = None) -> None:
        self.base = device if isinstance(device, Context) else Context(device)
        self._contexts: dict[tuple[str, int], Context] = {}

    def __getitem__(self, form: RasterForm) -> Context:
        key = (form.kernel, form.lanes)
        ctx = self._contexts.get(key)
        if ctx is None:
            ctx = self._contexts[key] = Context(self.base.device)
            ctx.policy = dataclasses.replace(ctx.policy, stamp_lanes=form.lanes)
        return ctx


def oracle(case: RasterCase) -> reference.ReferenceFragments:
    """The float64 reference of a case, with its snapping margins."""
    clip, faces = case_geometry(case)
    return reference.rasterize(clip, faces, case.resolution, snap_px=SNAP_MARGIN_PX,
                               sample_offset=case.sample_offset)


def case_geometry(case: RasterCase) -> tuple[np.ndarray, np.ndarray]:
    """Clip-space positions and faces as the raster sees them (a mesh case's through
    the vertex stage's float64 transform)."""
    if case.scene is None:
        return case.clip, case.faces
    flat = flatten(case.scene, normals=False, uv=False)
    return to_clip(flat.positions, case.scene.camera.view_proj(case.resolution)), flat.faces


def raster_case(ctx: Context, case: RasterCase, tile_size: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tri_id, bary, depth) of the case on ctx's raster kernel (an msaa-planes case:
    each (S, H, W ...), a plane a sample)."""
    if case.path == "msaa-planes":
        planes = rasterize_at_samples(ctx, case.clip, case.faces, case.resolution, case.msaa,
                                      tile_size=tile_size)
        return tuple(np.stack([getattr(p, name) for p in planes])
                     for name in ("tri_id", "bary", "depth"))
    if case.scene is None:
        f = rasterize(ctx, case.clip, case.faces, case.resolution, tile_size=tile_size,
                      sample_offset=case.sample_offset)
        return f.tri_id, f.bary, f.depth
    frame = render(ctx, case.scene, resolution=case.resolution, tile_size=tile_size,
                   outputs=("tri_id", "bary", "depth"), msaa=case.msaa)
    return frame.tri_id, frame.bary, frame.depth


def judge(case: RasterCase, form: RasterForm, got: tuple[np.ndarray, np.ndarray, np.ndarray],
          ref: reference.ReferenceFragments) -> Verdict:
    tri_id, bary, depth = got
    decided = ref.decided
    mismatch = decided & (tri_id != ref.tri_id)
    covered = decided & (ref.tri_id >= 0) & ~mismatch
    with np.errstate(invalid="ignore", divide="ignore"):
        weight = np.abs(bary - ref.bary).max(axis=-1)[covered] / ref.bary_bound[covered]
        dz = np.abs(depth - ref.depth)[covered] / ref.depth_bound[covered]
    finite = bool(np.isfinite(bary).all() and np.isfinite(depth[tri_id >= 0]).all())
    return Verdict(path=case.path, seed=case.seed, form=form.name, judged=int(decided.sum()),
                   covered=int(covered.sum()), id_mismatches=int(mismatch.sum()),
                   weight_excess=float(np.nan_to_num(weight, nan=np.inf).max(initial=0.0)),
                   depth_excess=float(np.nan_to_num(dz, nan=np.inf).max(initial=0.0)),
                   finite=finite)


def form_named(name: str) -> RasterForm:
    for form in FORMS:
        if form.name == name:
            return form
    raise ValueError(f"form: '{name}' is not one of {', '.join(f.name for f in FORMS)}")


def run_case(ctx: Context | FormContexts, case: RasterCase, form: RasterForm | str,
             ref: reference.ReferenceFragments | None = None) -> Verdict:
    """One case on one form, judged (`ref`: the case's oracle, if already made)."""
    form = form_named(form) if isinstance(form, str) else form
    contexts = ctx if isinstance(ctx, FormContexts) else FormContexts(ctx)
    got = raster_case(contexts[form], case, form.tile_size)
    if case.path != "msaa-planes":
        return judge(case, form, got, ref if ref is not None else oracle(case))
    # every sample's plane against the oracle at that sample, added up
    verdicts = [judge(case, form, plane, oracle(dataclasses.replace(case, sample=s)))
                for s, plane in enumerate(zip(*got))]
    return dataclasses.replace(
        verdicts[0], judged=sum(v.judged for v in verdicts),
        covered=sum(v.covered for v in verdicts),
        id_mismatches=sum(v.id_mismatches for v in verdicts),
        weight_excess=max(v.weight_excess for v in verdicts),
        depth_excess=max(v.depth_excess for v in verdicts),
        finite=all(v.finite for v in verdicts))


def run_cases(contexts: FormContexts, cases: Iterable[tuple[str, int]],
              forms: tuple[RasterForm, ...] = FORMS) -> Iterator[Verdict]:
    """Each (path, seed) case made and run on one form, the forms taken in turn."""
    for i, (path, seed) in enumerate(cases):
        yield run_case(contexts, make_case(path, seed), forms[i % len(forms)])


@dataclass(frozen=True)
class PathSummary:
    """A path's verdicts added up: cases, failures, pixels judged and the worst
    excesses; first_failure replays the first failing case."""

    path: str
    cases: int
    failures: int
    judged: int
    id_mismatches: int
    weight_excess: float
    depth_excess: float
    first_failure: Verdict | None


def summarize(verdicts: Iterable[Verdict]) -> list[PathSummary]:
    by_path: dict[str, list[Verdict]] = {}
    for v in verdicts:
        by_path.setdefault(v.path, []).append(v)
    return [PathSummary(
        path=path, cases=len(vs), failures=sum(not v.ok for v in vs),
        judged=sum(v.judged for v in vs), id_mismatches=sum(v.id_mismatches for v in vs),
        weight_excess=max(v.weight_excess for v in vs),
        depth_excess=max(v.depth_excess for v in vs),
        first_failure=next((v for v in vs if not v.ok), None)) for path, vs in by_path.items()]
