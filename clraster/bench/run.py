"""`clraster bench`: error against run time for every variant, the ubershader baseline,
Mesa llvmpipe side by side, and scaling with triangles, resolution and tile size.

Method. Each variant is rendered once to warm up (its kernel builds are timed
then, apart), then `runs` more times; the runs of a scene's variants interleave (round
robin, a fresh order each round), so machine noise hits them alike, and the report
gives medians with min and max. A frame is timed end to end: host stages, uploads,
kernels and read-back into numpy. Errors are against the float64 reference at
`reference_spp` samples per pixel (the pixels' true average), cached on disk under a
key of everything that produced it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
from pathlib import Path
from typing import Any

from . import conformance, metrics, stability
from .batch_section import batch_section
from .config import load_config
from .html import write_html
from .limits import copy_bandwidth, fixed_cost, peak_flops
from .peer_section import kernel_forms_section, peer_section
from .polygons import polygon_section
from .references import prefetch_references
from .report import markdown
from .scaling import scaling_section
from .scenes import scene_section
from .timing import set_threads
from .torch_section import torch_section
from .transparency_section import transparency_section


def _cpuinfo(field: str) -> str | None:
    """The first value of `field` in /proc/cpuinfo (None where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(field):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def _cpu_model() -> str:
    """The CPU's model name."""
    return _cpuinfo("model name") or platform.processor() or "unknown"


def _vector_isa() -> str:
    """The widest x86 vector instruction set the CPU reports (the machine may be an
    AVX2 or an AVX-512 one from one day to the next), or "unknown"."""
    flags = (_cpuinfo("flags") or "").split()
    for flag, name in (("avx512f", "AVX-512"), ("avx2", "AVX2"), ("avx", "AVX"),
                       ("sse2", "SSE2")):
        if flag in flags:
            return name
    return "unknown"


def _machine(ctx) -> dict:
    import pyopencl as cl

    return {"machine": platform.machine(), "processor": _cpu_model(), "isa": _vector_isa(),
            "cpu_count": os.cpu_count(), "system": platform.platform(),
            "python": platform.python_version(), "pyopencl": cl.VERSION_TEXT,
            "device": ctx.name, "compute_units": ctx.device.max_compute_units,
            "vector_width": ctx.policy.vector_width, "stamp_lanes": ctx.policy.stamp_lanes}


def run(config: str | Path, *, quick: bool, out: str | Path, command: str,
        progress_bars: bool = True, client=None) -> dict:
    """Run the benchmark and write report.md, report.json, charts and images to `out`.
    With a dask `client`, the float64 references the cache lacks are rendered on its
    cluster first (the timings still run here, one renderer at a time)."""
    from ..context import Context
    from .peer import PeerUnavailable, open_llvmpipe

    settings = load_config(config, quick)
    set_threads(settings.threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache_dir = Path(os.environ.get("CLRASTER_REFERENCE_CACHE",
                                    Path.home() / ".cache" / "clraster" / "references"))
    references_on_cluster = prefetch_references(settings, cache_dir, client) \
        if client is not None else None
    ctx = Context()
    report: dict[str, Any] = {"command": command, "quick": quick, "machine": _machine(ctx),
                              "references_on_cluster": references_on_cluster,
                              "settings": {"resolution": settings.resolution,
                                           "reference_spp": settings.reference_spp,
                                           "runs": settings.runs, "threads": settings.threads},
                              "flip": metrics.flip_available(), "scenes": [], "peer": {},
                              "ubershader": [], "scaling": {}}
    try:
        gl = open_llvmpipe()
        report["peer"]["renderer"] = gl.info["GL_RENDERER"]
    except PeerUnavailable as exc:
        gl = None
        report["peer"]["unavailable"] = str(exc)

    for sc in settings.scenes:
        entry, uber = scene_section(ctx, gl, settings, sc, out, cache_dir, progress_bars)
        report["scenes"].append(entry)
        report["ubershader"].append(uber)

    bandwidth, flops = copy_bandwidth(ctx), peak_flops(ctx)
    report["peer"]["bandwidth_gbs"] = bandwidth / 1e9
    report["peer"]["peak_gflops"] = flops / 1e9
    report["peer"]["scenes"] = peer_section(ctx, gl, settings, progress_bars, bandwidth,
                                             flops)
    report["fixed_cost"] = fixed_cost(ctx, runs=max(settings.peer_runs, 5) * 5,
                                      seconds=settings.peer_seconds)
    report["kernel_forms"] = kernel_forms_section(ctx, settings, progress_bars)
    report["scaling"] = scaling_section(ctx, gl, settings, out, progress_bars)
    report["batch"] = batch_section(ctx, gl, settings) if settings.batch else {}
    report["transparency"] = transparency_section(ctx, gl, settings, out) \
        if settings.transparency else {}
    report["torch"] = torch_section(settings.torch) if settings.torch else {}
    report["polygons"] = polygon_section(ctx, out)
    report["stability"] = [dict(dataclasses.asdict(r), ok=r.ok) for r in stability.run_all(ctx)]
    if settings.conformance["cases"]:
        report["conformance"] = conformance.run_section(settings.conformance["cases"],
                                                        settings.conformance["seed"],
                                                        workers=settings.threads)
    report["programs_built"] = len({(b.kernel_file, b.options) for b in ctx.builds})
    (out / "report.json").write_text(json.dumps(report, indent=1, default=float))
    (out / "report.md").write_text(markdown(report))
    write_html(report, out)
    return report
