"""Transparency: a scene of crossing transparent panes and a transparent ball in front
of an opaque teapot, rendered by clraster (depth-peeled layers, frame/blend.py) and by
llvmpipe as a GL program draws transparency (opaque meshes, then the blended ones back
to front by their centres, blended, depth not written), each against the reference
with every layer; frames alternating."""

from __future__ import annotations

import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np

from ..frame.render import render
from ..modes import MAX_LAYERS
from ..reference import render as reference_render
from ..scene.toml import load_scene
from . import metrics
from .config import Settings
from .scenes import _save_images
from .text import fmt


def transparency_section(ctx, gl, settings: Settings, out: Path) -> dict:
    """Time and error of clraster at each of `layers` and of llvmpipe; the error over
    the whole frame and over the pixels a transparent surface covers."""
    from .peer import LlvmpipeRenderer

    t = settings.transparency
    scene = load_scene((settings.config_dir / t["scene"]).resolve())
    w, h = t["resolution"]
    truth = reference_render(scene, resolution=(h, w), spp=int(t["reference_spp"]),
                             layers=MAX_LAYERS).color
    opaque = reference_render(
        dataclasses.replace(scene, meshes=tuple(m for m in scene.meshes
                                                if m.material.alpha_mode != "blend")),
        resolution=(h, w), spp=int(t["reference_spp"])).color
    glass = np.abs(truth - opaque).max(axis=-1) > 1e-3   # where a transparent surface shows
    folder = out / "transparency"
    _save_images(folder, "reference", truth, None)
    renderers = {f"clraster, layers={k}": (lambda k=k: render(ctx, scene, resolution=(h, w),
                                                               layers=k).color)
                 for k in t["layers"]}
    if gl is not None:
        peer = LlvmpipeRenderer(gl, scene, resolution=(h, w), shading="phong")
        renderers["llvmpipe, back to front per object"] = peer.render
    images = {name: draw() for name, draw in renderers.items()}  # warm-up
    times: dict[str, list[float]] = {name: [] for name in renderers}
    for _ in range(int(t["runs"])):
        for name, draw in renderers.items():
            start = time.perf_counter()
            draw()
            times[name].append(time.perf_counter() - start)
    rows = []
    for name, image in images.items():
        rows.append({"renderer": name, "median_ms": 1e3 * statistics.median(times[name]),
                     "min_ms": 1e3 * min(times[name]), "max_ms": 1e3 * max(times[name]),
                     "rmse": metrics.rmse(image, truth),
                     "glass_rmse": metrics.rmse(image, truth, glass),
                     "images": _save_images(folder, name.split(",")[0] + (
                         "-" + name.split("=")[1] if "=" in name else ""), image, truth)})
    if gl is not None:
        peer.release()
    return {"scene": t["scene"], "resolution": [w, h], "reference_spp": int(t["reference_spp"]),
            "glass_pixels": int(glass.sum()), "rows": rows}


def md_transparency(report: dict) -> list[str]:
    section = report.get("transparency")
    if not section:
        return []
    w, h = section["resolution"]
    lines = ["## Transparency", "",
             f"`{section['scene']}` at {w}x{h}: two transparent panes crossing each other "
             "and a transparent ball in front of the opaque teapot. clraster lays up to "
             "`layers` transparent surfaces a pixel over the opaque ones in depth order "
             "(depth peeling; farther ones dropped and counted); llvmpipe draws it as a GL "
             "program does: the opaque meshes, then the blended ones sorted back to front "
             "by their centres, blended, not writing depth, which cannot be right where "
             "surfaces cross or inside one object (the ball's far side against its near "
             f"side). Errors against the reference ({section['reference_spp']} spp, every "
             f"layer), over the frame and over the {section['glass_pixels']} pixels a "
             "transparent surface shows in; frames alternating, medians (min-max).", "",
             "| renderer | ms | RMSE | RMSE where transparent | images |",
             "|---|---:|---:|---:|---|"]
    for r in section["rows"]:
        img = r["images"]
        lines.append(f"| {r['renderer']} | {fmt(r['median_ms'])} ({fmt(r['min_ms'])}-"
                     f"{fmt(r['max_ms'])}) | {fmt(r['rmse'], 5)} | {fmt(r['glass_rmse'], 5)} | "
                     f"[png]({img['png']}) [diff]({img['diff']}) |")
    return lines + [""]
