"""Scaling with triangles, resolution and tile size."""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from ..frame.render import render
from ..scene.toml import load_scene
from ..validate import DEFAULT_TILE_SIZE
from .charts import scaling_chart
from .config import Settings
from .text import fmt
from .timing import NullBar, time_peer


def scaling_section(ctx, gl, settings: Settings, out: Path, progress_bars: bool) -> dict:
    """Frame time and throughput against triangles, resolution and tile size."""
    from tqdm import tqdm

    from ..scene import meshes
    from ..scene.model import Mesh
    from .peer import LlvmpipeRenderer

    sc = settings.scaling
    base = load_scene((settings.config_dir / sc["scene"]).resolve())
    runs = max(2, settings.runs // 2)

    def measure(scene, resolution, tile_size=DEFAULT_TILE_SIZE, peer=True):
        render(ctx, scene, resolution=resolution, tile_size=tile_size)
        ours = []
        for _ in range(runs):
            start = time.perf_counter()
            render(ctx, scene, resolution=resolution, tile_size=tile_size)
            ours.append(time.perf_counter() - start)
        theirs = None
        if gl is not None and peer:
            renderer = LlvmpipeRenderer(gl, scene, resolution=resolution, shading="phong")
            theirs = time_peer(renderer, runs, NullBar())["median_s"]
            renderer.release()
        return statistics.median(ours), theirs

    result: dict[str, Any] = {"triangles": [], "resolution": [], "tile_size": [],
                              "scene": Path(sc["scene"]).stem}
    work = len(sc["subdivisions"]) + len(sc["resolutions"]) + len(sc["tile_sizes"])
    with tqdm(total=work, desc="scaling", disable=not progress_bars, file=sys.stderr) as bar:
        material = base.meshes[0].material
        for sub in sc["subdivisions"]:
            scene = dataclasses.replace(base, meshes=(Mesh(meshes.icosphere(sub), material),))
            n = 20 * 4**sub
            ours, theirs = measure(scene, (720, 1280))
            result["triangles"].append({"triangles": n, "ours_ms": 1e3 * ours,
                                        "llvmpipe_ms": theirs and 1e3 * theirs,
                                        "ours_mtris": n / ours / 1e6,
                                        "llvmpipe_mtris": theirs and n / theirs / 1e6})
            bar.update(1)
        for w, h in sc["resolutions"]:
            ours, theirs = measure(base, (h, w))
            px = w * h
            result["resolution"].append({"resolution": [w, h], "ours_ms": 1e3 * ours,
                                         "llvmpipe_ms": theirs and 1e3 * theirs,
                                         "ours_mpix": px / ours / 1e6,
                                         "llvmpipe_mpix": theirs and px / theirs / 1e6})
            bar.update(1)
        for tile in sc["tile_sizes"]:
            ours, _ = measure(base, (1080, 1920), tile, peer=False)
            result["tile_size"].append({"tile_size": tile, "ours_ms": 1e3 * ours})
            bar.update(1)
    result["chart"] = scaling_chart(out, result)
    return result


def md_scaling(report: dict) -> list[str]:
    """Scaling with triangles, resolution and tile size."""
    lines: list[str] = []
    sc = report["scaling"]
    if sc:
        lines += ["## Scaling", "", f"![scaling]({sc['chart']})", "",
                  f"Against triangles: icospheres with {sc['scene']}'s material at 1280x720.",
                  "",
                  "| triangles | clraster ms | llvmpipe ms | clraster Mtri/s | llvmpipe Mtri/s |",
                  "|---:|---:|---:|---:|---:|"]
        for r in sc["triangles"]:
            lines.append(f"| {r['triangles']} | {fmt(r['ours_ms'])} | {fmt(r['llvmpipe_ms'])} "
                         f"| {fmt(r['ours_mtris'])} | {fmt(r['llvmpipe_mtris'])} |")
        lines += ["", f"Against resolution: {sc['scene']}.", "",
                  "| resolution | clraster ms | llvmpipe ms | clraster Mpix/s | "
                  "llvmpipe Mpix/s |", "|---|---:|---:|---:|---:|"]
        for r in sc["resolution"]:
            lines.append(f"| {r['resolution'][0]}x{r['resolution'][1]} | {fmt(r['ours_ms'])} | "
                         f"{fmt(r['llvmpipe_ms'])} | {fmt(r['ours_mpix'])} | "
                         f"{fmt(r['llvmpipe_mpix'])} |")
        lines += ["", f"Against tile size: {sc['scene']} at 1920x1080 (clraster only).", "",
                  "| tile size | clraster ms |", "|---:|---:|"]
        for r in sc["tile_size"]:
            lines.append(f"| {r['tile_size']} | {fmt(r['ours_ms'])} |")
        lines.append("")
    return lines
