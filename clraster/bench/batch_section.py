"""Many views of one scene: render_batch against a loop of render calls and llvmpipe."""

from __future__ import annotations

import dataclasses
import random
import statistics
import time
from pathlib import Path

import numpy as np

from ..frame.render import render
from ..scene.toml import load_scene
from .config import Settings
from .text import fmt


def batch_section(ctx, gl, settings: Settings) -> dict:
    """Frames per second for many views of one scene: one render_batch call, a loop of
    render() calls, and llvmpipe drawing the same views (colour, depth and, when
    asked, normals from a second target), each timed as a whole batch, alternating."""
    from ..frame.render import render_batch
    from .peer import LlvmpipeRenderer

    b = settings.batch
    base = load_scene((settings.config_dir / b["scene"]).resolve())
    w, h = b["resolution"]
    cameras = base.camera.orbit(int(b["views"]))
    outputs = tuple(b.get("outputs", ["color", "depth"]))
    options = {"resolution": (h, w), "outputs": outputs, "shading": "phong"}

    def batch() -> None:
        render_batch(ctx, base, cameras, **options)

    def loop() -> list:
        return [render(ctx, dataclasses.replace(base, camera=camera), **options)
                for camera in cameras]

    def loop_stacked() -> None:
        frames = loop()
        for name in outputs:  # the stacked arrays render_batch returns
            np.stack([f.outputs[name] for f in frames])

    renderers = {"render_batch": batch, "render loop": loop,
                 "render loop, then np.stack": loop_stacked}
    peer = None
    if gl is not None:
        peer = LlvmpipeRenderer(gl, base, resolution=(h, w), shading="phong",
                                normals="normal" in outputs)

        def llvmpipe() -> None:
            for camera in cameras:
                peer.render(camera)
        renderers["llvmpipe"] = llvmpipe
    times: dict[str, list[float]] = {name: [] for name in renderers}
    for draw in renderers.values():
        draw()  # warm-up: builds, uploads, shader compilation
    # A shuffled order each round, as the other sections: in a fixed order the first
    # renderer always ran right after llvmpipe (render_batch: 52 frames/s there, 60 in
    # shuffled rounds, 78-81 timed alone in a process).
    order, rng = list(renderers), random.Random(0)
    for _ in range(int(b.get("runs", 3))):
        rng.shuffle(order)
        for name in order:
            start = time.perf_counter()
            renderers[name]()
            times[name].append(time.perf_counter() - start)
    if peer is not None:
        peer.release()
    views = len(cameras)
    return {"scene": Path(b["scene"]).stem, "views": views, "resolution": [w, h],
            "outputs": list(outputs), "triangles": sum(len(m.data.faces) for m in base.meshes),
            "rows": [{"renderer": name, "median_s": statistics.median(t), "min_s": min(t),
                      "max_s": max(t), "fps": views / statistics.median(t)}
                     for name, t in times.items()]}


def md_batch(report: dict) -> list[str]:
    """Many views of one scene."""
    b = report.get("batch")
    if not b:
        return []
    lines = ["## Batches of views", "",
             f"{b['views']} views of {b['scene']} ({b['triangles']} triangles) orbiting its "
             f"target, {b['resolution'][0]}x{b['resolution'][1]}, outputs "
             f"{', '.join(b['outputs'])}, Phong shading; each renderer times the whole "
             "batch, the renderers in a shuffled order each round, medians (min-max) of "
             "the runs. The loop keeps each frame's arrays as render() returns them "
             "(mapped device buffers); render_batch copies each view into stacked "
             "(N, H, W, ...) arrays, as the loop followed by np.stack does. llvmpipe "
             "draws the same views with the program of the peer section (normals from a "
             "second colour target) and "
             "reads every target back.", "",
             "| renderer | batch s | min-max s | frames/s |", "|---|---:|---:|---:|"]
    for r in b["rows"]:
        lines.append(f"| {r['renderer']} | {fmt(r['median_s'], 3)} | {fmt(r['min_s'], 3)}-"
                     f"{fmt(r['max_s'], 3)} | {fmt(r['fps'], 1)} |")
    lines.append("")
    return lines
