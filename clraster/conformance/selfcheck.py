"""`clraster check`: a conformance run on the user's own OpenCL device. OpenCL drivers
miscompile (PoCL garbled values kept across a barrier in a branch for this project),
so before trusting a dataset made on a device, run every stage's kernels there
against their float64 or numpy forms and report each case with its worst error.

Groups: the fill rule (a watertight mesh split in two: every pixel once), the raster
paths (the differential harness on every path, on the device's raster forms), the
vertex kernel against numpy (bit for bit), the texture sampler against its host
form, and shading against the reference renderer."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from .. import reference
from ..bench import stability
from ..context import Context
from ..frame.assemble import scene_buffers
from ..frame.clip import screen_geometry
from ..frame.raster import rasterize
from ..frame.sample import sample
from ..frame.variant import variant_for
from ..frame.vertex import project_on_device, to_clip
from ..modes import SCREEN_VERTEX_DTYPE
from ..options import RenderOptions
from ..scene.meshes import MeshData, uv_sphere
from ..scene.model import Camera, Material, Mesh, Scene
from ..scene.textures import Texture
from ..validate import TILE_SIZES
from .cases import PATHS, make_case
from .harness import FormContexts, RasterForm, run_case, summarize


@dataclass(frozen=True)
class CheckResult:
    """One check: its group and name, whether it passed, its worst error against the
    bound it must stay within (both 0 for exact checks: then worst counts the wrong
    values), and what was compared."""

    group: str
    name: str
    passed: bool
    worst: float
    bound: float
    detail: str

    def line(self) -> str:
        verdict = "PASS" if self.passed else "FAIL"
        return (f"{verdict}  {self.group}: {self.name}: worst {self.worst:.3g} "
                f"(bound {self.bound:.3g}); {self.detail}")


def device_forms(ctx: Context, quick: bool) -> tuple[RasterForm, ...]:
    """The raster forms a device renders with: its stamp kernel at its own width and
    the per-pixel kernel, at every tile size (a few with `quick`); a device whose
    policy is the per-pixel kernel (a GPU) runs the stamp kernel at 4 lanes too."""
    tiles = (8, 16, 64) if quick else TILE_SIZES
    return tuple(RasterForm(kernel, lanes, t) for kernel, lanes in
                 (("stamps", ctx.policy.stamp_lanes or 4), ("pixels", 0)) for t in tiles)


def check_fill_rule(ctx: Context, forms: tuple[RasterForm, ...]) -> Iterator[CheckResult]:
    """A screen-filling grid with vertices jittered to random fixed-point positions,
    its triangles split in two sets that share no edge within a set (the two halves
    of each quad): each set rasterized alone, every pixel centre is covered by
    exactly one of them (the top-left rule on every shared edge)."""
    res = (37, 61)
    rng = np.random.default_rng(21)
    n = 9
    gx, gy = np.meshgrid(np.linspace(-1.3, 1.3, n), np.linspace(-1.3, 1.3, n))
    # jitter by whole 1/256-pixel steps so the snapped vertices are the drawn ones
    step = np.array([2.0 / res[1], 2.0 / res[0]]) / 256
    xy = np.stack([gx, gy], -1).reshape(-1, 2)
    xy[:, 0] = np.round(xy[:, 0] / step[0] + rng.integers(-900, 900, len(xy))) * step[0]
    xy[:, 1] = np.round(xy[:, 1] / step[1] + rng.integers(-900, 900, len(xy))) * step[1]
    pos = np.column_stack([xy, np.zeros(len(xy)), np.ones(len(xy))]).astype(np.float32)
    quads = [(j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i)
             for j in range(n - 1) for i in range(n - 1)]
    halves = (np.array([(a, b, c) for a, b, c, d in quads]),
              np.array([(a, c, d) for a, b, c, d in quads]))
    contexts = FormContexts(ctx)
    for form in forms:
        cover = sum((rasterize(contexts[form], pos, half, res, tile_size=form.tile_size)
                     .tri_id >= 0).astype(int) for half in halves)
        wrong = int((cover != 1).sum())
        yield CheckResult("fill rule", f"shared edges, {form.name}", wrong == 0, wrong, 0,
                          f"{cover.size} pixel centres, {wrong} covered other than once")


def check_raster_paths(ctx: Context, forms: tuple[RasterForm, ...], cases_per_path: int,
                       seed: int) -> Iterator[CheckResult]:
    """The differential harness: each path's random cases on the device's forms."""
    contexts = FormContexts(ctx)
    rng = np.random.default_rng(seed)
    for path in PATHS:
        count = max(1, cases_per_path // 20) if path == "mesh-device" else cases_per_path
        seeds = rng.integers(0, 2**31, count)
        verdicts = [run_case(contexts, make_case(path, int(s)), forms[i % len(forms)])
                    for i, s in enumerate(seeds)]
        (summary,) = summarize(verdicts)
        worst = max(summary.weight_excess, summary.depth_excess)
        detail = (f"{summary.cases} cases on {min(count, len(forms))} forms, "
                  f"{summary.judged} pixel centres judged, {summary.id_mismatches} wrong ids")
        if summary.first_failure is not None:
            detail += f"; replay: {summary.first_failure.replay()}"
        yield CheckResult("raster", path, summary.failures == 0, worst, 1.0,
                          detail + " (worst: error over its bound)")


def vertex_kernel_mismatches(ctx: Context, scene: Scene, resolution: tuple[int, int]
                             ) -> tuple[int, int] | None:
    """(values that differ, values compared) between the vertex kernel's clip-space
    positions and fixed-point screen and the numpy path's; None where the kernel
    declines the frame (a vertex outside the view). Forces the kernel whatever the
    vertex count."""
    key = variant_for(scene, RenderOptions(shading="flat"))
    buffers, _ = scene_buffers(ctx, scene, key)
    view_proj = scene.camera.view_proj(resolution)
    device = project_on_device(ctx, buffers, view_proj, *resolution, min_vertices=0)
    if device is None:
        return None
    clip = to_clip(buffers.arrays.flat.positions, view_proj)
    host = screen_geometry(clip, buffers.arrays.flat.faces, *resolution)
    n = len(clip)
    wrong = 0
    screen = ctx.read(device.screen.vertices, (n,), SCREEN_VERTEX_DTYPE)
    for name in ("x", "y", "depth_hi", "depth_lo", "inv_w"):  # the padding is no value
        wrong += int((screen[name] != host.vertices[name]).sum())
    wrong += int((ctx.read(device.clip, (n, 4), np.float32) != clip.astype(np.float32)).sum())
    return wrong, 9 * n


def check_vertex_kernel(ctx: Context) -> Iterator[CheckResult]:
    """The vertex kernel against the numpy path, bit for bit, on a mesh in view."""
    if "cl_khr_fp64" not in ctx.device.extensions:
        yield CheckResult("vertex kernel", "projection", True, 0, 0,
                          "the device has no float64: frames take the numpy path, "
                          "nothing to compare")
        return
    sphere = uv_sphere(segments=130, rings=128)
    scene = Scene((Mesh(MeshData(sphere.vertices, sphere.faces), Material()),),
                  camera=Camera(eye=(0.4, 0.9, 4.0), fov_y=50))
    counts = vertex_kernel_mismatches(ctx, scene, (61, 83))
    if counts is None:
        yield CheckResult("vertex kernel", "projection and snapping", False, 1, 0,
                          "the kernel found a vertex outside the view")
        return
    wrong, compared = counts
    yield CheckResult("vertex kernel", "projection and snapping", wrong == 0, wrong, 0,
                      f"{compared} values, {wrong} differ from numpy")


def check_sampler(ctx: Context) -> Iterator[CheckResult]:
    """Bilinear and nearest lookups of level 0 against the host's float64 forms."""
    rng = np.random.default_rng(4)
    for wrap in ("repeat", "clamp", "mirror"):
        tex = Texture(rng.random((13, 22, 3)).astype(np.float32), wrap=wrap)
        st = rng.uniform(-1.5, 2.5, (500, 2)).astype(np.float32)
        zero = np.zeros_like(st)
        got = sample(ctx, tex, st, zero, zero, filter="bilinear")
        want = reference.bilinear(tex, st.astype(np.float64))[:, :got.shape[1]]
        # float32 coordinates: s * width carries ~1e-6 relative error, times a texel
        # step of at most 1 in value
        err = float(np.abs(got - want).max())
        yield CheckResult("sampler", f"bilinear, {wrap}", err < 2e-5, err, 2e-5,
                          f"{len(st)} lookups against reference.bilinear")
    case = stability.texture_extremes(ctx)
    yield CheckResult("sampler", "whole texture in one footprint; s at 2**20", case.ok,
                      case.worst, case.bound, "trilinear, aniso and mip bilinear against "
                      "the texture's mean; nearest far from the unit square")


def check_shading(ctx: Context, quick: bool) -> Iterator[CheckResult]:
    """Each shading mode on a lit sphere against the reference renderer, and the stiff
    cases of the benchmark's stability section."""
    for shading in ("flat", "gouraud", "phong"):
        case = stability.render_case(ctx, f"{shading} sphere", stability.sphere(), (48, 48),
                                     5e-3, shading=shading)
        yield _from_case("shading", case, "colour where the ids agree, 4 tile sizes")
    if not quick:
        for make in (stability.stiff_specular, stability.many_lights,
                     stability.corrugated_normals):
            yield _from_case("shading", make(ctx), "colour where the ids agree")


def _from_case(group: str, case: stability.CaseResult, detail: str) -> CheckResult:
    extra = "" if case.finite else "; non-finite values"
    extra += "" if case.tile_invariant else "; tile sizes disagree"
    return CheckResult(group, case.case, case.ok, case.worst, case.bound, detail + extra)


def run_check(ctx: Context, *, quick: bool = False, seed: int = 21,
              on_result: Callable[[CheckResult], None] | None = None) -> list[CheckResult]:
    """Every check on ctx's device; `quick`: fewer cases and tile sizes (under a minute
    on two cores). on_result sees each result as it comes."""
    forms = device_forms(ctx, quick)
    groups = (check_fill_rule(ctx, forms),
              check_raster_paths(ctx, forms, 12 if quick else 100, seed),
              check_vertex_kernel(ctx), check_sampler(ctx), check_shading(ctx, quick))
    results = []
    for group in groups:
        for result in group:
            results.append(result)
            if on_result is not None:
                on_result(result)
    return results


def main(device: object, quick: bool) -> int:
    """`clraster check`: each result as a line, a summary line; 0 only if all pass."""
    # the drivers' build logs (warnings of forms the device is not tuned for) are not
    # the check's results
    warnings.filterwarnings("ignore", category=cl.CompilerWarning)
    ctx = Context(device)
    print(f"clraster check on {ctx.name} ({'quick' if quick else 'full'})", flush=True)
    start = time.perf_counter()
    results = run_check(ctx, quick=quick, on_result=lambda r: print(r.line(), flush=True))
    failed = sum(not r.passed for r in results)
    print(f"clraster check: {len(results) - failed} passed, {failed} failed on {ctx.name} "
          f"in {time.perf_counter() - start:.1f} s")
    return 0 if failed == 0 else 1
