"""clraster and llvmpipe side by side on the peer scenes, each scene's distance from the
machine's limit, and the vector and scalar kernel forms."""

from __future__ import annotations

import dataclasses
import functools
import statistics
import sys

import numpy as np

from ..frame.render import render
from ..scene.toml import load_scene
from .config import Settings
from .limits import (
    FLOPS_PER_FRAGMENT,
    FLOPS_PER_LIGHT,
    FLOPS_PER_SHADED_PIXEL,
    FLOPS_PER_TEXTURE,
    FLOPS_PER_TRIANGLE,
    FLOPS_PER_VERTEX,
    frame_bytes,
    frame_flops,
)
from .text import fmt
from .timing import alternate, time_frames


def _peer_render_options(ps: dict, resolution: tuple[int, int]) -> dict:
    """render()'s options for a peer scene of the config at `resolution` (H, W)."""
    return {"resolution": resolution, "shading": ps.get("shading", "phong"),
            **({"filter": ps["filter"]} if "filter" in ps else {})}


def times_row(ours: list[float], theirs: list[float]) -> dict:
    """Medians, min and max of each side's frame times (ms) and the ratio of the
    medians, llvmpipe / clraster; with the peer, also the median and quartiles of each
    pair's ratio (a frame and the peer's next to it share the machine's phase), and
    how many pairs."""
    row = {"ours_ms": 1e3 * statistics.median(ours), "ours_min_ms": 1e3 * min(ours),
           "ours_max_ms": 1e3 * max(ours), "pairs": len(ours)}
    if theirs:
        ratios = [t / o for t, o in zip(theirs, ours)]
        q1, paired, q3 = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else ratios * 3
        row.update(llvmpipe_ms=1e3 * statistics.median(theirs),
                   llvmpipe_min_ms=1e3 * min(theirs), llvmpipe_max_ms=1e3 * max(theirs),
                   ratio=statistics.median(theirs) / statistics.median(ours),
                   paired_ratio=paired, paired_q1=q1, paired_q3=q3)
    return row


def peer_section(ctx, gl, settings: Settings, progress_bars: bool, bandwidth: float,
                  flops: float) -> list[dict]:
    """The peer scenes at each peer resolution: both renderers, frames alternating."""
    from tqdm import tqdm

    from .peer import LlvmpipeRenderer

    rows = []
    for h, w in settings.peer_resolutions:
        for ps in settings.peer_scenes:
            scene = load_scene((settings.config_dir / ps["file"]).resolve())
            kwargs = _peer_render_options(ps, (h, w))
            renderer = None
            if gl is not None:
                renderer = LlvmpipeRenderer(gl, scene, resolution=(h, w),
                                            shading=kwargs["shading"],
                                            filter=ps.get("filter", "trilinear"))
                renderer.render()
            frame = render(ctx, scene, **kwargs)  # warm-up
            with tqdm(total=settings.peer_runs, desc=f"peer: {ps['name']} {w}x{h}",
                      disable=not progress_bars, file=sys.stderr) as bar:
                ours, theirs, stages = alternate(
                    functools.partial(render, ctx, scene, **kwargs),
                    renderer.render if renderer is not None else None,
                    settings.peer_runs, settings.peer_seconds, bar)
            memory = frame_bytes(scene, (h, w)) / bandwidth
            arithmetic = frame_flops(scene, (h, w), int((frame.tri_id >= 0).sum())) / flops
            limit = max(memory, arithmetic)
            row = {"scene": ps["name"], "resolution": [w, h], "triangles": int(
                       sum(len(m.data.faces) for m in scene.meshes)),
                   **times_row(ours, theirs), "memory_ms": 1e3 * memory,
                   "arithmetic_ms": 1e3 * arithmetic, "limit_ms": 1e3 * limit,
                   "of_limit": statistics.median(ours) / limit,
                   "stages_ms": {k: 1e3 * statistics.median(s[k] for s in stages)
                                 for k in stages[0]}}
            if renderer is not None:
                renderer.release()
            if settings.peer_msaa > 1:
                row["msaa"] = _peer_msaa(ctx, gl, settings, ps, scene, kwargs, progress_bars)
            rows.append(row)
    return rows


def _peer_msaa(ctx, gl, settings: Settings, ps: dict, scene, kwargs: dict,
               progress_bars: bool) -> dict:
    """A peer scene with multisampling on both sides (clraster's msaa, GL's on
    llvmpipe), frames alternating: times_row's figures."""
    from tqdm import tqdm

    from .peer import LlvmpipeRenderer

    samples = settings.peer_msaa
    h, w = kwargs["resolution"]
    renderer = None
    if gl is not None:
        renderer = LlvmpipeRenderer(gl, scene, resolution=(h, w), shading=kwargs["shading"],
                                    filter=ps.get("filter", "trilinear"), samples=samples)
        renderer.render()
    render(ctx, scene, msaa=samples, **kwargs)  # warm-up
    with tqdm(total=settings.peer_runs, desc=f"peer msaa-{samples}: {ps['name']} {w}x{h}",
              disable=not progress_bars, file=sys.stderr) as bar:
        ours, theirs, _ = alternate(functools.partial(render, ctx, scene, msaa=samples, **kwargs),
                                    renderer.render if renderer is not None else None,
                                    settings.peer_runs, settings.peer_seconds, bar)
    if renderer is not None:
        renderer.release()
    return {"samples": samples, **times_row(ours, theirs)}


# The kernel forms the "Vector and scalar kernels" section times: DevicePolicy fields
# beside the defaults (a CPU's stamp raster and vector shading).
KERNEL_FORMS = {
    "default": {},
    "scalar shading": {"vector_width": 1},
    "per-pixel raster": {"stamp_lanes": 0},
}


def kernel_forms_section(ctx, settings: Settings, progress_bars: bool) -> list[dict]:
    """Each peer scene at the report's resolution with each of KERNEL_FORMS, frames
    interleaved in shuffled rounds: frame, raster and shade medians, whether the ids
    are the default's and the largest colour difference from it."""
    from tqdm import tqdm

    from ..context import Context

    contexts = {}
    for name, attrs in KERNEL_FORMS.items():
        contexts[name] = form = Context(ctx.device) if attrs else ctx
        form.policy = dataclasses.replace(form.policy, **attrs)
    h, w = settings.resolution
    rows = []
    for ps in settings.peer_scenes:
        scene = load_scene((settings.config_dir / ps["file"]).resolve())
        kwargs = _peer_render_options(ps, (h, w))
        with tqdm(total=len(contexts) * (settings.runs + 1), desc=f"kernel forms: {ps['name']}",
                  disable=not progress_bars, file=sys.stderr) as bar:
            timed = time_frames({name: (form, scene, kwargs)
                                  for name, form in contexts.items()}, settings.runs, bar)
        base = timed["default"]["frame"]
        for name, t in timed.items():
            frame = t["frame"]
            rows.append({
                "scene": ps["name"], "form": name, "resolution": [w, h],
                "vector_width": frame.variant.vector_width,
                "median_ms": 1e3 * t["median_s"],
                "raster_ms": 1e3 * t["stage_median_s"]["raster"],
                "shade_ms": 1e3 * t["stage_median_s"].get("shade", 0.0),
                "same_ids": bool(np.array_equal(frame.tri_id, base.tri_id)),
                "max_color_difference": float(np.abs(frame.color - base.color).max())})
    return rows


def md_peer(report: dict) -> list[str]:
    """clraster and llvmpipe side by side."""
    lines: list[str] = []
    peer = report["peer"]
    rows = peer.get("scenes", [])
    if rows:
        bw = peer.get("bandwidth_gbs")
        lines += ["## clraster and llvmpipe side by side", "",
                  "Both renderers with the same threads, read-back included, their frames "
                  "alternating; medians (min-max) of the frames; ratio = llvmpipe time / "
                  "clraster time (above 1: clraster is faster); `of 2x` is the ratio over 2, "
                  "how far each scene is from twice llvmpipe's speed. `paired` is the median "
                  "(quartiles) of each pair's own ratio, a frame and the peer's next to it, "
                  "which share the machine's phase: how far one run's ratio can be "
                  "read; `pairs` how many (the config's runs, and more until its seconds "
                  "have passed).", "",
                  "The peer is written as an expert would write it with moderngl: one program "
                  "per scene variant (shading mode, light counts, specular model and texture "
                  "use as `#define`s), indexed triangles from one shared vertex buffer "
                  "(flat shading alone draws three corners a face, for the face's centroid "
                  "and normal), geometry, textures (llvmpipe's own mip-maps, trilinear or 16x "
                  "anisotropic) and lights uploaded once; a frame sets the camera uniforms, "
                  "clears, draws each mesh with its material's uniforms, and reads colour "
                  "and depth back into numpy (`clraster/bench/peer.py`).", "",
                  f"The machine's limit is the larger of two floors. Memory: the bytes a "
                  f"frame must move at least (its colour, depth and id written, the "
                  f"vertices, faces and texels read once) over the bandwidth a float4 copy "
                  f"kernel measures on the device ({fmt(bw, 1)} GB/s). Arithmetic: the "
                  f"floating-point operations it cannot do without, estimated from "
                  f"operation counts (per vertex {FLOPS_PER_VERTEX}, per triangle "
                  f"{FLOPS_PER_TRIANGLE}, per fragment tested {FLOPS_PER_FRAGMENT} (the "
                  f"triangles' summed screen area, hidden ones too), per visible pixel "
                  f"{FLOPS_PER_SHADED_PIXEL}, {FLOPS_PER_LIGHT} a light, "
                  f"{FLOPS_PER_TEXTURE} for a trilinear lookup; anisotropic filtering's "
                  f"extra probes not counted, so a lower bound), over the rate a kernel of "
                  f"independent multiply-adds measures ({fmt(peer.get('peak_gflops'), 0)} "
                  f"GFLOP/s). `x limit` is clraster's time over the larger.", "",
                  "| scene | resolution | triangles | clraster ms | llvmpipe ms | ratio | "
                  "paired | pairs | of 2x | memory ms | arithmetic ms | x limit | largest stage "
                  "| clraster stages (ms) |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|"]
        for r in rows:
            stages = ", ".join(f"{k} {v:.1f}" for k, v in r["stages_ms"].items())
            top = max(r["stages_ms"], key=r["stages_ms"].get)
            share = r["stages_ms"][top] / max(sum(r["stages_ms"].values()), 1e-9)
            ratio = r.get("ratio")
            theirs = (f"{fmt(r['llvmpipe_ms'])} ({fmt(r['llvmpipe_min_ms'])}-"
                      f"{fmt(r['llvmpipe_max_ms'])})" if ratio else "not measured")
            lines.append(f"| {r['scene']} | {r['resolution'][0]}x{r['resolution'][1]} | "
                         f"{r['triangles']} | {fmt(r['ours_ms'])} ({fmt(r['ours_min_ms'])}-"
                         f"{fmt(r['ours_max_ms'])}) | {theirs} | {fmt(ratio)} | "
                         f"{_paired(r)} | {r.get('pairs', '-')} | "
                         f"{fmt(ratio / 2 if ratio else None)} | {fmt(r['memory_ms'])} | "
                         f"{fmt(r['arithmetic_ms'])} | {fmt(r['of_limit'], 1)} | "
                         f"{top} ({share:.0%}) | {stages} |")
        lines.append("")
        multisampled = [r for r in rows if "msaa" in r]
        if multisampled:
            n = multisampled[0]["msaa"]["samples"]
            lines += [f"Both multisampled, {n} samples a pixel: clraster's `msaa={n}` "
                      f"(coverage and depth per sample at the standard positions, shading "
                      f"once per pixel and triangle) and GL's MSAA {n}x on llvmpipe "
                      "(multisampled colour and depth buffers, resolved by a blit, then "
                      "read back), frames alternating:", "",
                      "| scene | resolution | clraster ms | llvmpipe ms | ratio | paired "
                      "| pairs |",
                      "|---|---|---:|---:|---:|---:|---:|"]
            for r in multisampled:
                m = r["msaa"]
                theirs = (f"{fmt(m['llvmpipe_ms'])} ({fmt(m['llvmpipe_min_ms'])}-"
                          f"{fmt(m['llvmpipe_max_ms'])})" if "ratio" in m else "not measured")
                lines.append(f"| {r['scene']} | {r['resolution'][0]}x{r['resolution'][1]} | "
                             f"{fmt(m['ours_ms'])} ({fmt(m['ours_min_ms'])}-"
                             f"{fmt(m['ours_max_ms'])}) | {theirs} | {fmt(m.get('ratio'))} | "
                             f"{_paired(m)} | {m.get('pairs', '-')} |")
            lines.append("")
    return lines


def _paired(row: dict) -> str:
    """A peer row's paired ratio and its quartiles (times_row), or a dash."""
    if "paired_ratio" not in row:
        return "-"
    return f"{fmt(row['paired_ratio'])} ({fmt(row['paired_q1'])}-{fmt(row['paired_q3'])})"


def md_kernel_forms(report: dict) -> list[str]:
    """The vector kernels against their scalar forms."""
    rows = report.get("kernel_forms")
    if not rows:
        return []
    w, h = rows[0]["resolution"]
    lines = ["## Vector and scalar kernels", "",
             f"Each peer scene at {w}x{h} with the CPU's kernels (the stamp raster, shading "
             f"{rows[0]['vector_width']} pixels a work-item) against the scalar forms kept "
             "for GPUs: shading one pixel a work-item (`DevicePolicy.vector_width = 1`), "
             "and the raster's one work-item a pixel (`DevicePolicy.stamp_lanes = 0`); "
             "frames interleaved, medians; whether the triangle ids equal the default's and "
             "the largest colour difference from it (the raster forms must agree exactly; "
             "the shading forms are one source at two widths, kernels/shade_lanes.h, and "
             "differ only where the compiler fuses a multiply-add in one width and not the "
             "other: a last float32 bit).", "",
             "| scene | kernels | frame ms | raster ms | shade ms | same ids | "
             "colour difference |",
             "|---|---|---:|---:|---:|---|---:|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['form']} | {fmt(r['median_ms'])} | "
                     f"{fmt(r['raster_ms'])} | {fmt(r['shade_ms'])} | {r['same_ids']} | "
                     f"{r['max_color_difference']:.1e} |")
    return lines + [""]
