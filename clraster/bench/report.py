"""report.md from report.json: the header and every section's Markdown in order."""

from __future__ import annotations

from . import conformance
from .batch_section import md_batch
from .limits import md_fixed_cost
from .peer_section import md_kernel_forms, md_peer
from .polygons import md_polygons
from .scaling import md_scaling
from .scenes import md_scenes, md_ubershader
from .torch_section import md_torch
from .transparency_section import md_transparency


def _md_header(report: dict) -> list[str]:
    """The machine, the settings, the peer, how to read the report."""
    m = report["machine"]
    s = report["settings"]
    h, w = s["resolution"]
    lines = [
        "# clraster benchmark report", "",
        f"Command: `{report['command']}`" + (" (quick: a smoke test, not for judging)"
                                            if report["quick"] else ""), "",
        f"Machine: {m['processor']} ({m['machine']}, {m['cpu_count']} cores, "
        f"{m.get('isa', 'ISA not recorded')}), {m['system']}; "
        f"Python {m['python']}, pyopencl {m['pyopencl']}.", "",
        f"OpenCL device: {m['device']} ({m['compute_units']} compute units); kernels "
        f"shading {m.get('vector_width', '?')} pixels per work-item and rasterizing stamps "
        f"of {m.get('stamp_lanes', '?')} lanes. Threads given to PoCL and llvmpipe: "
        f"{s['threads']}.", "",
        f"Variants at {w}x{h}; frame times are medians of {s['runs']} end-to-end frames "
        "(host stages, uploads, kernels, read-back) after a warm-up, runs of all variants "
        "interleaved; build time is the first frame's kernel builds, apart. Errors are "
        f"against the float64 reference at {s['reference_spp']} spp, in linear light.", ""]
    if not report["flip"]:
        lines += ["FLIP: not measured (`pip install flip-evaluator` adds it).", ""]
    if report.get("references_on_cluster") is not None:
        lines += [f"References: {report['references_on_cluster']} rendered on the dask "
                  "cluster (the rest came from the cache).", ""]
    peer = report["peer"]
    if "unavailable" in peer:
        lines += [f"**llvmpipe: not measured** - {peer['unavailable']}", ""]
    else:
        lines += [f"Peer: {peer['renderer']} through moderngl (EGL).", ""]
    lines += ["## How to read it", "",
              "Each scene has a table (one row per variant) and a chart of error against "
              "time with the Pareto front: the variants no other beats on both. A variant "
              "is the scene's own settings plus the overrides its name says; `default` is the "
              "scene unchanged. Variants that make the same frame (same options once the "
              "defaults are filled in, same meshes and materials) are timed once, in one row "
              "that lists the other names after `=`. `*` marks the Pareto front. `edge "
              "RMSE` is the error at the silhouettes alone: the pixels within 2 of a depth "
              "discontinuity of the default frame (coverage, or a jump of 0.002 in depth), "
              "where antialiasing (the `spp` group: supersampling and `aa-analytic`) "
              "shows. Each scene's "
              "folder holds every variant's image (`NAME.png`, `NAME.exr`), its difference "
              "from the reference (`NAME-diff.png`, x4) and the references themselves "
              "(`reference-1.png`, and `reference-2.png` ... where a variant changes the "
              "picture itself, as a mapping's surface does, not only how it is rendered).",
              ""]
    return lines


def _md_stability(report: dict) -> list[str]:
    """The stiff and extreme cases."""
    lines: list[str] = []
    if report.get("stability"):
        lines += ["## Stability", "",
                  "Stiff and extreme cases (`clraster/bench/stability.py`): the float32 kernels "
                  "against the float64 reference, for tile sizes 8 to 64.", "",
                  "| case | measured | worst | 99th percentile | bound | finite | same for "
                  "every tile size | ok |", "|---|---|---:|---:|---:|---|---|---|"]
        for r in report["stability"]:
            lines.append(f"| {r['case']} | {r['metric']} | {r['worst']:.3g} | {r['p99']:.3g} "
                         f"| {r['bound']:.3g} | {r['finite']} | {r['tile_invariant']} | "
                         f"{r['ok']} |")
        lines.append("")
    return lines


def _md_conformance(report: dict) -> list[str]:
    """The differential harness: mismatches by path."""
    return conformance.markdown(report.get("conformance", {}))


def markdown(report: dict) -> str:
    lines = []
    for section in (_md_header, md_scenes, md_ubershader, md_peer, md_kernel_forms,
                    md_fixed_cost, md_batch, md_transparency, md_torch, md_polygons,
                    _md_stability,
                    _md_conformance, md_scaling):
        lines += section(report)
    return "\n".join(lines)
