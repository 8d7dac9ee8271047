"""Polygons: the colour at one point of a quad as the view rolls, and Mach bands."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..frame.render import render
from ..scene.model import Scene
from .charts import polygon_chart
from .text import fmt


def polygon_section(ctx, out: Path) -> dict:
    """The methods' polygon interpolation shown: the colour at a fixed point of a quad
    as the view rolls, per interpolation, and the Mach-band measure of Gouraud and
    Phong shading (the jump of the intensity's slope at edges against inside faces)."""
    from ..scene import meshes
    from ..scene.model import Camera, Light, Material, Mesh
    from ..scene.polygons import triangulate

    square = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    faces, record = triangulate(square, [[0, 1, 2, 3]])
    reds = np.array([[1.0, 0, 0], [0, 0, 0], [0.3, 0, 0], [0, 0, 0]])
    quad = Mesh(meshes.MeshData(square, faces, colors=reds, polygons=record),
                Material(base_color=(1, 1, 1), ambient=1.0, diffuse=0.0, specular=0.0))
    point = np.array([0.25, -0.15, 0.0, 1.0])
    resolution = (241, 241)
    rolls = list(range(0, 91, 5))
    modes = ("perspective", "scanline", "mean_value")
    values: dict[str, list[float]] = {m: [] for m in modes}
    for roll in rolls:
        r = np.radians(roll)
        camera = Camera(eye=(0, 0, 5), up=(-np.sin(r), np.cos(r), 0),
                        projection="orthographic", ortho_height=3.0)
        clip = point @ camera.view_proj(resolution).T
        col = int((clip[0] + 1) / 2 * resolution[1])
        row = int((1 - clip[1]) / 2 * resolution[0])
        for mode in modes:
            frame = render(ctx, Scene((quad,), camera=camera, lights=()),
                           resolution=resolution, shading="gouraud", interpolation=mode)
            values[mode].append(float(frame.color[row, col, 0]))
    cylinder = Mesh(meshes.cylinder(segments=12, caps=False),
                    Material(base_color=(0.8, 0.8, 0.8), specular=0.0))
    lit = Scene((cylinder,), camera=Camera(eye=(0.0, 0.3, 4.0)),
                lights=(Light(direction=(-1.0, -0.3, -0.6)),))
    mach = {}
    for shading in ("gouraud", "phong"):
        frame = render(ctx, lit, resolution=(256, 256), shading=shading)
        mach[shading] = mach_band_ratio(frame.color[..., :3].mean(axis=2), frame.tri_id)
    return {"rolls": rolls, "values": values, "point": point[:2].tolist(),
            "mach": mach, "chart": polygon_chart(out, rolls, values)}


def mach_band_ratio(intensity: np.ndarray, tri_id: np.ndarray) -> dict:
    """Along image rows: the mean jump of the intensity's slope |d(x) - d(x-1)| where
    the pixel triple crosses a triangle edge, over the same inside a triangle. Large for
    Gouraud shading (the slope is discontinuous at edges: Mach bands), near 1 for Phong."""
    d = np.diff(intensity, axis=1)
    jump = np.abs(np.diff(d, axis=1))
    a, b, c = tri_id[:, :-2], tri_id[:, 1:-1], tri_id[:, 2:]
    covered = (a >= 0) & (b >= 0) & (c >= 0)
    inside = covered & (a == b) & (b == c)
    edge = covered & ~inside
    at_edges, in_faces = float(jump[edge].mean()), float(jump[inside].mean())
    return {"at_edges": at_edges, "inside": in_faces, "ratio": at_edges / max(in_faces, 1e-12)}


def md_polygons(report: dict) -> list[str]:
    """The polygon interpolations and the Mach-band measure."""
    p = report.get("polygons")
    if not p:
        return []
    lines = ["## Interpolation over polygons", "", f"![polygon roll]({p['chart']})", "",
             "A quad with vertex colours (red 1, 0, 0.3, 0 at its corners), unlit, seen "
             "from above by an orthographic camera that rolls about its axis; the colour at "
             f"the fixed point {p['point']} of the quad (the pixel whose centre is nearest). "
             "Split into two triangles or interpolated by mean value coordinates the value "
             "does not depend on the roll; Gouraud's scanline interpolation over the "
             "whole quad changes with it (docs/shading-methods.md, section 6).", "",
             "| interpolation | min | max | spread |", "|---|---:|---:|---:|"]
    for mode, v in p["values"].items():
        lines.append(f"| {mode} | {fmt(min(v), 4)} | {fmt(max(v), 4)} | "
                     f"{fmt(max(v) - min(v), 4)} |")
    lines += ["", "Mach bands: on a 12-sided cylinder, 256x256, the mean jump of the "
              "intensity's slope along rows where three pixels cross a triangle edge, over "
              "the same inside a triangle (Gouraud's slope is discontinuous at edges):", "",
              "| shading | at edges | inside faces | ratio |", "|---|---:|---:|---:|"]
    for shading, m in p["mach"].items():
        lines.append(f"| {shading} | {fmt(m['at_edges'], 5)} | {fmt(m['inside'], 5)} | "
                     f"{fmt(m['ratio'], 1)} |")
    lines.append("")
    return lines
