"""The error-against-time section: every variant of each scene timed (interleaved) with
its error against the reference, the ubershader baseline, and llvmpipe on the scene's
default."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .. import io
from ..scene.model import Scene
from ..scene.toml import load_scene
from . import metrics
from .charts import error_chart
from .config import BASELINE, Settings, Variant, apply_variant, distinct_variants
from .references import cached_reference
from .text import fmt
from .timing import time_frames, time_peer


def _save_images(folder: Path, name: str, color: np.ndarray, ref: np.ndarray | None,
                 exr: bool = True) -> dict:
    """NAME.png, NAME.exr unless not `exr` (a scene's `exr = false`: a 1920x1080 float
    image is some 4 MB, too many for the committed report) and NAME-diff.png."""
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for ext in (".png", ".exr") if exr else (".png",):
        io.write_image(folder / f"{name}{ext}", color)
        files[ext[1:]] = f"{folder.name}/{name}{ext}"
    if ref is not None:
        diff = np.abs(metrics.composite(color) - metrics.composite(ref))
        scaled = np.dstack([np.clip(diff * 4, 0, 1), np.ones(diff.shape[:2])]).astype(np.float32)
        io.write_image(folder / f"{name}-diff.png", scaled)
        files["diff"] = f"{folder.name}/{name}-diff.png"
    return files


def scene_section(ctx, gl, settings: Settings, sc: dict, out: Path, cache_dir: Path,
                   progress_bars: bool) -> tuple[dict, dict]:
    """One scene's table: every variant timed (interleaved), its error against the
    reference, the ubershader baseline, and llvmpipe on the scene's default."""
    from tqdm import tqdm

    h, w = sc["resolution"]
    scene_path = (settings.config_dir / sc["file"]).resolve()
    base = load_scene(scene_path)
    listed = [BASELINE] + [v for g in sc["groups"] for v in settings.groups[g]]
    aliases = distinct_variants(base, listed)
    variants = [v for v in listed if v.name in aliases]
    jobs = {v.name: (ctx, apply_variant(base, v), {"resolution": (h, w), **v.render})
            for v in variants}
    jobs["default (ubershader)"] = (ctx, base, {"resolution": (h, w), "ubershader": True})
    with tqdm(total=len(jobs) * (settings.runs + 1), desc=f"{sc['name']}: variants",
              disable=not progress_bars, file=sys.stderr) as bar:
        timed = time_frames(jobs, settings.runs, bar)
    rows, refs = _variant_rows(settings, sc, scene_path, base, variants, timed, out, cache_dir,
                               progress_bars)
    for row in rows:
        row["aliases"] = aliases[row["variant"]]
    uber = timed["default (ubershader)"]
    uber_row = {
        "scene": sc["name"], "specialized_ms": rows[0]["median_ms"],
        "ubershader_ms": 1e3 * uber["median_s"], "specialized_build_ms": rows[0]["build_ms"],
        "ubershader_build_ms": 1e3 * uber["build_s"],
        "speedup": 1e3 * uber["median_s"] / rows[0]["median_ms"],
        "same_ids": bool(np.array_equal(uber["frame"].tri_id,
                                        timed["default"]["frame"].tri_id)),
        "max_color_difference": float(np.abs(uber["frame"].color
                                             - timed["default"]["frame"].color).max())}
    entry = {"scene": sc["name"], "file": sc["file"], "resolution": [w, h], "rows": rows}
    peer_lacks = [what for what, present in (
        ("normal maps", any(m.material.normal_texture is not None for m in base.meshes)),
        ("emission", any(m.material.emits for m in base.meshes))) if present]
    if peer_lacks:  # a peer drawing less than the scene measures nothing
        entry["llvmpipe_skipped"] = f"the peer's program has no {' or '.join(peer_lacks)}"
    elif gl is not None:
        ref = refs[json.dumps(BASELINE.content())]
        default = timed["default"]["frame"]
        edges = metrics.edge_mask(default.tri_id, default.depth)
        entry["llvmpipe"] = _scene_llvmpipe(gl, base, settings, sc, ref, edges,
                                            rows[0]["median_ms"], out, progress_bars)
        # GL's own multisampling beside clraster's msaa-4 (the peer's 4x is its most)
        ours = next((r for r in rows if r["variant"] == "msaa-4"), None)
        if ours is not None:
            entry["llvmpipe_msaa"] = _scene_llvmpipe(gl, base, settings, sc, ref, edges,
                                                     ours["median_ms"], out, progress_bars,
                                                     samples=4)
    entry["chart"] = error_chart(out, sc["name"], rows, entry.get("llvmpipe"),
                                 entry.get("llvmpipe_msaa"))
    return entry, uber_row


def _variant_rows(settings: Settings, sc: dict, scene_path: Path, base: Scene,
                  variants: list[Variant], timed: dict, out: Path, cache_dir: Path,
                  progress_bars: bool) -> tuple[list[dict], dict[str, np.ndarray]]:
    """Each variant's row (times, stages, images, errors) and the references by content."""
    from tqdm import tqdm

    h, w = sc["resolution"]
    rows = []
    refs: dict[str, np.ndarray] = {}
    default = timed["default"]["frame"]
    edges = metrics.edge_mask(default.tri_id, default.depth)
    with tqdm(total=len(variants), desc=f"{sc['name']}: errors", disable=not progress_bars,
              file=sys.stderr) as bar:
        for v in variants:
            key = json.dumps(v.content(), sort_keys=True)
            if key not in refs:
                refs[key], _ = cached_reference(scene_path, base, v, (h, w),
                                                settings.reference_spp, cache_dir)
                _save_images(out / sc["name"], f"reference-{len(refs)}", refs[key], None,
                             sc["exr"])
            t = timed[v.name]
            color = t["frame"].color
            row = {"variant": v.name, "group": v.group, "speed_only": v.speed_only,
                   "median_ms": 1e3 * t["median_s"], "min_ms": 1e3 * t["min_s"],
                   "max_ms": 1e3 * t["max_s"], "build_ms": 1e3 * t["build_s"],
                   "builds": t["builds"],
                   "stages_ms": {k: 1e3 * x for k, x in t["stage_median_s"].items()},
                   "images": _save_images(out / sc["name"], v.name, color, refs[key],
                                          sc["exr"])}
            row["images"]["reference"] = \
                f"{sc['name']}/reference-{list(refs).index(key) + 1}.png"
            if not v.speed_only:
                row.update(rmse=metrics.rmse(color, refs[key]),
                           edge_rmse=metrics.rmse(color, refs[key], edges),
                           psnr=metrics.psnr(color, refs[key]),
                           flip=metrics.flip(color, refs[key]))
            rows.append(row)
            bar.update(1)
    return rows, refs


def _scene_llvmpipe(gl, base: Scene, settings: Settings, sc: dict, ref: np.ndarray,
                    edges: np.ndarray, ours_ms: float, out: Path, progress_bars: bool,
                    samples: int = 1) -> dict:
    """llvmpipe on the scene's default (with `samples`, GL's multisampling): time,
    error (`edges`: the silhouette mask of the edge error) and the ratio to `ours_ms`."""
    from tqdm import tqdm

    from .peer import LlvmpipeRenderer

    textured = [m.material for m in base.meshes if m.material.texture is not None]
    renderer = LlvmpipeRenderer(gl, base, resolution=sc["resolution"], shading="phong",
                                filter=textured[0].filter if textured else "trilinear",
                                max_aniso=textured[0].max_aniso if textured else 16,
                                samples=samples)
    name = "llvmpipe" if samples == 1 else f"llvmpipe-msaa-{samples}"
    with tqdm(total=settings.runs + 1, desc=f"{sc['name']}: {name}",
              disable=not progress_bars, file=sys.stderr) as bar:
        p = time_peer(renderer, settings.runs, bar)
    renderer.release()
    return {"samples": samples, "median_ms": 1e3 * p["median_s"], "min_ms": 1e3 * p["min_s"],
            "max_ms": 1e3 * p["max_s"], "rmse": metrics.rmse(p["image"], ref),
            "edge_rmse": metrics.rmse(p["image"], ref, edges),
            "psnr": metrics.psnr(p["image"], ref), "flip": metrics.flip(p["image"], ref),
            "ratio": 1e3 * p["median_s"] / ours_ms,
            "images": _save_images(out / sc["name"], name, p["image"], ref,
                                   sc["exr"])}


def md_scenes(report: dict) -> list[str]:
    """One table and chart per scene."""
    lines: list[str] = []
    h, w = report["settings"]["resolution"]
    for entry in report["scenes"]:
        size = entry.get("resolution", [w, h])  # reports before scenes had their own
        at = f" at {size[0]}x{size[1]}" if size != [w, h] else ""
        lines += [f"## {entry['scene']}{at}", "", f"![error against time]({entry['chart']})", "",
                  "| variant | group | median ms | min-max ms | build ms | RMSE | edge RMSE | "
                  "PSNR dB | FLIP | stages (ms) | images |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---|---|"]
        for r in entry["rows"]:
            stages = ", ".join(f"{k} {v:.1f}" for k, v in r["stages_ms"].items())
            img = r["images"]
            links = " ".join(f"[{kind}]({img[kind]})" for kind in ("png", "exr", "diff")
                             if kind in img)
            mark = "*" if r.get("pareto") else ""
            also = f" (= {', '.join(r['aliases'])})" if r.get("aliases") else ""
            lines.append(
                f"| {r['variant']}{mark}{also} | {r['group']} | {fmt(r['median_ms'])} | "
                f"{fmt(r['min_ms'])}-{fmt(r['max_ms'])} | {fmt(r['build_ms'], 0)} | "
                f"{fmt(r.get('rmse'), 5)} | {fmt(r.get('edge_rmse'), 5)} | "
                f"{fmt(r.get('psnr'), 1)} | "
                f"{fmt(r.get('flip'), 4)} | {stages} | {links} |")
        by_name = {r["variant"]: r for r in entry["rows"]}
        if {"msaa-4", "spp-4"} <= by_name.keys() and by_name["spp-4"].get("edge_rmse"):
            ms, ss = by_name["msaa-4"], by_name["spp-4"]
            lines += ["", "msaa-4 against spp-4: frame time "
                      f"x{fmt(ms['median_ms'] / ss['median_ms'])}, edge RMSE "
                      f"x{fmt(ms['edge_rmse'] / ss['edge_rmse'])}."]
        if "llvmpipe_skipped" in entry:
            lines += ["", f"llvmpipe: not compared on this scene ({entry['llvmpipe_skipped']})."]
        if "llvmpipe" in entry:
            lines += _md_peer_line(entry["llvmpipe"], "llvmpipe (Phong, the scene's own "
                                   "texture filter, per-vertex coordinates for per-pixel "
                                   "mappings)", "llvmpipe / clraster default frame time")
        if "llvmpipe_msaa" in entry:
            lines += _md_peer_line(entry["llvmpipe_msaa"], "llvmpipe with GL's MSAA 4x "
                                   "(multisampled buffers resolved by a blit before the "
                                   "read-back)", "llvmpipe MSAA 4x / clraster msaa-4 frame time")
        lines.append("")
    return lines


def _md_peer_line(p: dict, how: str, versus: str) -> list[str]:
    """A line on an llvmpipe render of a scene: its time, errors and ratio."""
    return ["", f"{how}: {fmt(p['median_ms'])} ms ({fmt(p['min_ms'])}-{fmt(p['max_ms'])}), "
            f"RMSE {fmt(p['rmse'], 5)}, edge RMSE {fmt(p.get('edge_rmse'), 5)}, PSNR "
            f"{fmt(p['psnr'], 1)} dB; {versus}: **{fmt(p['ratio'])}** "
            f"([png]({p['images']['png']}))."]


def md_ubershader(report: dict) -> list[str]:
    """Specialized kernels against the ubershader."""
    lines: list[str] = []
    lines += ["## Specialized kernels against the ubershader", "",
              "The same default variant of each scene, built for what it needs against one "
              "program with every feature compiled in and chosen at run time; measured in the "
              "same interleaved runs; whether the ids agree and the largest colour "
              "difference (the ubershader shades one pixel a work-item, so it rounds as "
              "the scalar kernel does: see the vector and scalar kernels below).", "",
              "| scene | specialized ms | ubershader ms | ubershader / specialized | "
              "build ms (specialized) | build ms (ubershader) | same ids | colour difference |",
              "|---|---:|---:|---:|---:|---:|---|---:|"]
    for u in report["ubershader"]:
        lines.append(f"| {u['scene']} | {fmt(u['specialized_ms'])} | {fmt(u['ubershader_ms'])} "
                     f"| {fmt(u['speedup'])} | {fmt(u['specialized_build_ms'], 0)} | "
                     f"{fmt(u['ubershader_build_ms'], 0)} | {u['same_ids']} | "
                     f"{u['max_color_difference']:.1e} |")
    lines += ["", f"Distinct programs built in this run: {report['programs_built']}.", ""]
    return lines
