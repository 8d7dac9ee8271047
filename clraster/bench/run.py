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
import hashlib
import json
import os
import platform
import random
import statistics
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import io, reference, validate
from ..frame.render import render
from ..options import RenderOptions
from ..scene.mapping import Mapping
from ..scene.model import Scene
from ..scene.textures import Texture
from ..scene.toml import load_scene, scene_files
from . import conformance, metrics, stability

CONTENT_MAPPING_FIELDS = tuple(f.name for f in dataclasses.fields(Mapping) if f.name != "per_pixel")
# What a reference image depends on: the oracle and the scene code it reads.
REFERENCE_SOURCES = ("reference.py", "scene/mapping.py", "scene/textures.py",
                     "scene/flatten.py", "scene/model.py", "scene/toml.py", "scene/normals.py",
                     "scene/meshes.py")


@dataclass(frozen=True)
class Variant:
    """One row of a scene's table: overrides of the scene's own settings."""

    name: str
    group: str
    render: dict = field(default_factory=dict)
    material: dict = field(default_factory=dict)
    mesh: dict = field(default_factory=dict)
    texture: dict = field(default_factory=dict)
    mapping: dict = field(default_factory=dict)
    speed_only: bool = False

    def content(self) -> dict:
        """The overrides that change what the ideal picture is (its reference)."""
        return {k: v for k, v in self.mapping.items() if k in CONTENT_MAPPING_FIELDS}


BASELINE = Variant("default", "baseline")


def apply_variant(scene: Scene, v: Variant, *, for_reference: bool = False) -> Scene:
    """The scene with the variant's overrides (only its content ones, mappings per pixel,
    for the reference)."""
    meshes = []
    for mesh in scene.meshes:
        material = mesh.material
        texture = material.texture
        if texture is not None and v.texture and not for_reference:
            texture = Texture(texture.levels[0], wrap=texture.wrap,
                              mip_filter=v.texture.get("mip_filter", texture.mip_filter),
                              source=texture.source)
        mapping = material.mapping
        if mapping is not None:
            overrides = v.content() if for_reference else dict(v.mapping)
            if for_reference:
                overrides["per_pixel"] = True
            mapping = dataclasses.replace(mapping, **overrides)
        material_overrides = {} if for_reference else v.material
        mesh_overrides = {} if for_reference else v.mesh
        if (texture is material.texture and mapping == material.mapping
                and not material_overrides and not mesh_overrides):
            # Nothing of this mesh changes: keep the object, so variants that differ only
            # in render options share its cached device buffers (the renderer caches
            # scenes by mesh identity) and the tables time frames, not cache misses.
            meshes.append(mesh)
            continue
        material = dataclasses.replace(material, texture=texture, mapping=mapping,
                                       **material_overrides)
        meshes.append(dataclasses.replace(mesh, material=material, **mesh_overrides))
    return dataclasses.replace(scene, meshes=tuple(meshes))


def configuration(scene: Scene, render_options: dict) -> str:
    """What decides a variant's frame: the render options with their defaults filled in
    and each mesh's geometry, normals, material and texture. Variants with the same
    configuration are one frame under several names (`phong` is the default of a Phong
    scene) and get one row that names them all."""
    options = dataclasses.asdict(RenderOptions.of(None, "variant", **render_options))
    forced_filter = options.pop("filter")
    meshes = []
    for mesh in scene.meshes:
        material, texture = mesh.material, mesh.material.texture
        meshes.append([id(mesh.data), mesh.normal_weighting, mesh.crease_angle,
                       mesh.transform.tolist(),
                       repr(dataclasses.replace(material, texture=None,
                                                filter=forced_filter or material.filter)),
                       None if texture is None else
                       [id(texture.levels[0]), texture.wrap, texture.mip_filter]])
    return json.dumps([options, meshes], sort_keys=True, default=str)


def distinct_variants(scene: Scene, variants: list[Variant]) -> dict[str, list[str]]:
    """The first variant of each configuration, by name, with the names of the others."""
    first: dict[str, str] = {}
    aliases: dict[str, list[str]] = {}
    for v in variants:
        key = configuration(apply_variant(scene, v), v.render) + json.dumps(v.speed_only)
        if key in first:
            aliases[first[key]].append(v.name)
        else:
            first[key] = v.name
            aliases[v.name] = []
    return aliases


@dataclass(frozen=True)
class Settings:
    resolution: tuple[int, int]          # (H, W)
    reference_spp: int
    runs: int
    threads: int
    scenes: tuple[dict, ...]
    groups: dict[str, tuple[Variant, ...]]
    peer_resolutions: tuple[tuple[int, int], ...]
    peer_scenes: tuple[dict, ...]
    peer_runs: int
    scaling: dict
    config_dir: Path
    batch: dict = field(default_factory=dict)
    conformance: dict = field(default_factory=dict)  # cases, seed of the harness run


def _hw(value: Any, name: str) -> tuple[int, int]:
    w, h = value
    return validate.resolution((h, w), name)


def load_config(path: str | Path, quick: bool) -> Settings:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"bench config not found: {path}")
    doc = tomllib.loads(path.read_text())
    s = dict(doc.get("settings", {}))
    q = doc.get("quick", {}) if quick else {}
    groups = {name: tuple(Variant(group=name, **v) for v in g["variants"])
              for name, g in doc.get("groups", {}).items()}
    scenes = [sc for sc in doc.get("scenes", []) if not q or sc["name"] in q.get("scenes", [])]
    for sc in scenes:
        if q:
            sc["groups"] = [g for g in sc["groups"] if g in q.get("groups", sc["groups"])]
        for g in sc["groups"]:
            if g not in groups:
                raise ValueError(f"{path}: scene '{sc['name']}' names unknown group '{g}'")
    peer = doc.get("peer", {})
    peer_scenes = [p for p in peer.get("scenes", [])
                   if not q or p["name"] in q.get("peer_scenes", [])]
    scaling = dict(doc.get("scaling", {}))
    if q:
        scaling.update(subdivisions=q["scaling_subdivisions"],
                       resolutions=q["scaling_resolutions"], tile_sizes=q["scaling_tile_sizes"])
    return Settings(
        resolution=_hw(q.get("resolution", s.get("resolution", [480, 270])), "resolution"),
        reference_spp=int(q.get("reference_spp", s.get("reference_spp", 64))),
        runs=int(q.get("runs", s.get("runs", 5))),
        threads=int(s.get("threads", os.cpu_count() or 1)),
        scenes=tuple(scenes), groups=groups,
        peer_resolutions=tuple(_hw(r, "peer.resolutions") for r in q.get(
            "peer_resolutions", peer.get("resolutions", [[1920, 1080], [480, 270]]))),
        peer_scenes=tuple(peer_scenes),
        peer_runs=int(q.get("runs", peer.get("runs", s.get("runs", 5)))),
        scaling=scaling, config_dir=path.parent, batch=_batch_settings(doc, q),
        conformance={"cases": int(q.get("conformance_cases", doc.get("conformance", {}).get(
            "cases", 100_000))), "seed": int(doc.get("conformance", {}).get("seed", 21))})


def _batch_settings(doc: dict, quick: dict) -> dict:
    """[batch]: many views of one scene (quick: batch_views, batch_resolution)."""
    batch = dict(doc.get("batch", {}))
    if batch and quick:
        batch.update(views=quick.get("batch_views", 4),
                     resolution=quick.get("batch_resolution", [128, 128]), runs=1)
    return batch


# ---------------------------------------------------------------------------------
# References, cached on disk

def reference_key(scene_path: Path, variant: Variant, resolution, spp: int) -> str:
    h = hashlib.sha256()
    package = Path(__file__).parent.parent
    for name in REFERENCE_SOURCES:
        h.update((package / name).read_bytes())
    for f in scene_files(scene_path):
        h.update(f.read_bytes())
    h.update(json.dumps([variant.content(), list(resolution), spp], sort_keys=True).encode())
    return h.hexdigest()[:24]


def _reference_path(scene_path: Path, variant: Variant, resolution, spp: int,
                    cache_dir: Path) -> Path:
    key = reference_key(scene_path, variant, resolution, spp)
    return cache_dir / f"{scene_path.stem}-{key}.exr"


def cached_reference(scene_path: Path, scene: Scene, variant: Variant, resolution, spp: int,
                     cache_dir: Path) -> tuple[np.ndarray, bool]:
    """The reference colour (H, W, 4), from the cache when it has it; and whether it did."""
    path = _reference_path(scene_path, variant, resolution, spp, cache_dir)
    if path.is_file():
        pixels, _ = io.read_image(path)
        return pixels[..., :4].astype(np.float64), True
    color = render_reference(scene_path, variant, resolution, spp, scene)
    cache_dir.mkdir(parents=True, exist_ok=True)
    io.write_image(path, color)
    return color.astype(np.float64), False


def render_reference(scene_path: Path, variant: Variant, resolution, spp: int,
                     scene: Scene | None = None) -> np.ndarray:
    """The float64 reference of a variant, as float32 (H, W, 4): what the cache keeps
    (a dask task when the references render on a cluster)."""
    scene = scene if scene is not None else load_scene(scene_path)
    ref = reference.render(apply_variant(scene, variant, for_reference=True),
                           resolution=resolution, spp=spp)
    return ref.color.astype(np.float32)


def prefetch_references(settings: Settings, cache_dir: Path, client) -> int:
    """Render on the dask cluster of `client` every reference the cache lacks, one
    task each, and store them in the cache; the number rendered. Timings stay local."""
    from distributed import as_completed

    h, w = settings.resolution
    wanted: dict[Path, tuple[Path, Variant]] = {}
    for sc in settings.scenes:
        scene_path = (settings.config_dir / sc["file"]).resolve()
        for v in [BASELINE] + [v for g in sc["groups"] for v in settings.groups[g]]:
            path = _reference_path(scene_path, v, (h, w), settings.reference_spp, cache_dir)
            if not path.is_file():
                wanted.setdefault(path, (scene_path, v))
    futures = {client.submit(render_reference, scene_path, v, (h, w),
                             settings.reference_spp, pure=False): path
               for path, (scene_path, v) in wanted.items()}
    cache_dir.mkdir(parents=True, exist_ok=True)
    for future in as_completed(futures):
        io.write_image(futures[future], future.result())
    return len(futures)


# ---------------------------------------------------------------------------------
# Timing

def _time_frames(jobs: dict[str, tuple], runs: int, progress) -> dict[str, dict]:
    """Warm up every job (Context, scene, render options), then `runs` interleaved
    rounds; medians, min, max, stages."""
    results: dict[str, dict] = {}
    for name, (ctx, scene, kwargs) in jobs.items():
        builds = len(ctx.builds)
        frame = render(ctx, scene, **kwargs)
        results[name] = {"build_s": sum(b.seconds for b in ctx.builds[builds:]),
                         "builds": len(ctx.builds) - builds, "times": [], "stages": [],
                         "frame": frame}
        progress.update(1)
    order = list(jobs)
    rng = random.Random(0)
    for _ in range(runs):
        rng.shuffle(order)
        for name in order:
            ctx, scene, kwargs = jobs[name]
            start = time.perf_counter()
            frame = render(ctx, scene, **kwargs)
            results[name]["times"].append(time.perf_counter() - start)
            results[name]["stages"].append(frame.timings)
            results[name]["frame"] = frame
            progress.update(1)
    for r in results.values():
        t = r["times"]
        r["median_s"], r["min_s"], r["max_s"] = statistics.median(t), min(t), max(t)
        r["stage_median_s"] = {k: statistics.median(s[k] for s in r["stages"])
                               for k in r["stages"][0]}
    return results


def _time_peer(renderer, runs: int, progress) -> dict:
    image = renderer.render()  # warm-up: shader compilation, first uploads
    progress.update(1)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        image = renderer.render()
        times.append(time.perf_counter() - start)
        progress.update(1)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "image": image}


def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats on both time and error (sorted by time)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


# ---------------------------------------------------------------------------------
# The run

def _set_threads(threads: int) -> None:
    """Give PoCL and llvmpipe the same number of threads (before either starts)."""
    os.environ["LP_NUM_THREADS"] = str(threads)
    os.environ["POCL_MAX_PTHREAD_COUNT"] = str(threads)
    os.environ["POCL_CPU_MAX_CU_COUNT"] = str(threads)


def _cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _machine(ctx) -> dict:
    import pyopencl as cl

    return {"machine": platform.machine(), "processor": _cpu_model(),
            "cpu_count": os.cpu_count(), "system": platform.platform(),
            "python": platform.python_version(), "pyopencl": cl.VERSION_TEXT,
            "device": ctx.name, "compute_units": ctx.device.max_compute_units}


def _save_images(folder: Path, name: str, color: np.ndarray, ref: np.ndarray | None) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for ext in (".png", ".exr"):
        io.write_image(folder / f"{name}{ext}", color)
        files[ext[1:]] = f"{folder.name}/{name}{ext}"
    if ref is not None:
        diff = np.abs(metrics.composite(color) - metrics.composite(ref))
        scaled = np.dstack([np.clip(diff * 4, 0, 1), np.ones(diff.shape[:2])]).astype(np.float32)
        io.write_image(folder / f"{name}-diff.png", scaled)
        files["diff"] = f"{folder.name}/{name}-diff.png"
    return files


def run(config: str | Path, *, quick: bool, out: str | Path, command: str,
        progress_bars: bool = True, client=None) -> dict:
    """Run the benchmark and write report.md, report.json, charts and images to `out`.
    With a dask `client`, the float64 references the cache lacks are rendered on its
    cluster first (the timings still run here, one renderer at a time)."""
    from ..context import Context
    from .peer import PeerUnavailable, open_llvmpipe

    settings = load_config(config, quick)
    _set_threads(settings.threads)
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
        entry, uber = _scene_section(ctx, gl, settings, sc, out, cache_dir, progress_bars)
        report["scenes"].append(entry)
        report["ubershader"].append(uber)

    bandwidth, flops = copy_bandwidth(ctx), peak_flops(ctx)
    report["peer"]["bandwidth_gbs"] = bandwidth / 1e9
    report["peer"]["peak_gflops"] = flops / 1e9
    report["peer"]["scenes"] = _peer_section(ctx, gl, settings, progress_bars, bandwidth,
                                             flops)
    report["fixed_cost"] = fixed_cost(ctx, runs=max(settings.peer_runs, 5) * 5)
    report["kernel_forms"] = _kernel_forms_section(ctx, settings, progress_bars)
    report["scaling"] = _scaling_section(ctx, gl, settings, out, progress_bars)
    report["batch"] = _batch_section(ctx, gl, settings) if settings.batch else {}
    report["polygons"] = _polygon_section(ctx, out)
    report["stability"] = [dict(dataclasses.asdict(r), ok=r.ok) for r in stability.run_all(ctx)]
    report["conformance"] = conformance.run_section(settings.conformance["cases"],
                                                    settings.conformance["seed"],
                                                    workers=settings.threads)
    report["programs_built"] = len({(b.kernel_file, b.options) for b in ctx.builds})
    (out / "report.json").write_text(json.dumps(report, indent=1, default=float))
    (out / "report.md").write_text(markdown(report))
    return report


def _scene_section(ctx, gl, settings: Settings, sc: dict, out: Path, cache_dir: Path,
                   progress_bars: bool) -> tuple[dict, dict]:
    """One scene's table: every variant timed (interleaved), its error against the
    reference, the ubershader baseline, and llvmpipe on the scene's default."""
    from tqdm import tqdm

    h, w = settings.resolution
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
        timed = _time_frames(jobs, settings.runs, bar)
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
    entry = {"scene": sc["name"], "file": sc["file"], "rows": rows}
    if gl is not None:
        entry["llvmpipe"] = _scene_llvmpipe(gl, base, settings, sc, refs[json.dumps(
            BASELINE.content())], rows[0]["median_ms"], out, progress_bars)
    entry["chart"] = _error_chart(out, sc["name"], rows, entry.get("llvmpipe"))
    return entry, uber_row


def _variant_rows(settings: Settings, sc: dict, scene_path: Path, base: Scene,
                  variants: list[Variant], timed: dict, out: Path, cache_dir: Path,
                  progress_bars: bool) -> tuple[list[dict], dict[str, np.ndarray]]:
    """Each variant's row (times, stages, images, errors) and the references by content."""
    from tqdm import tqdm

    h, w = settings.resolution
    rows = []
    refs: dict[str, np.ndarray] = {}
    with tqdm(total=len(variants), desc=f"{sc['name']}: errors", disable=not progress_bars,
              file=sys.stderr) as bar:
        for v in variants:
            key = json.dumps(v.content(), sort_keys=True)
            if key not in refs:
                refs[key], _ = cached_reference(scene_path, base, v, (h, w),
                                                settings.reference_spp, cache_dir)
                _save_images(out / sc["name"], f"reference-{len(refs)}", refs[key], None)
            t = timed[v.name]
            color = t["frame"].color
            row = {"variant": v.name, "group": v.group, "speed_only": v.speed_only,
                   "median_ms": 1e3 * t["median_s"], "min_ms": 1e3 * t["min_s"],
                   "max_ms": 1e3 * t["max_s"], "build_ms": 1e3 * t["build_s"],
                   "builds": t["builds"],
                   "stages_ms": {k: 1e3 * x for k, x in t["stage_median_s"].items()},
                   "images": _save_images(out / sc["name"], v.name, color, refs[key])}
            if not v.speed_only:
                row.update(rmse=metrics.rmse(color, refs[key]),
                           psnr=metrics.psnr(color, refs[key]),
                           flip=metrics.flip(color, refs[key]))
            rows.append(row)
            bar.update(1)
    return rows, refs


def _scene_llvmpipe(gl, base: Scene, settings: Settings, sc: dict, ref: np.ndarray,
                    ours_ms: float, out: Path, progress_bars: bool) -> dict:
    """llvmpipe on the scene's default: time, error, ratio to clraster's default."""
    from tqdm import tqdm

    from .peer import LlvmpipeRenderer

    textured = [m.material for m in base.meshes if m.material.texture is not None]
    renderer = LlvmpipeRenderer(gl, base, resolution=settings.resolution, shading="phong",
                                filter=textured[0].filter if textured else "trilinear",
                                max_aniso=textured[0].max_aniso if textured else 16)
    with tqdm(total=settings.runs + 1, desc=f"{sc['name']}: llvmpipe",
              disable=not progress_bars, file=sys.stderr) as bar:
        p = _time_peer(renderer, settings.runs, bar)
    renderer.release()
    return {"median_ms": 1e3 * p["median_s"], "min_ms": 1e3 * p["min_s"],
            "max_ms": 1e3 * p["max_s"], "rmse": metrics.rmse(p["image"], ref),
            "psnr": metrics.psnr(p["image"], ref), "flip": metrics.flip(p["image"], ref),
            "ratio": 1e3 * p["median_s"] / ours_ms,
            "images": _save_images(out / sc["name"], "llvmpipe", p["image"], ref)}


def copy_bandwidth(ctx, nbytes: int = 1 << 27, runs: int = 5) -> float:
    """The device's memory bandwidth in bytes per second, as a float4 copy kernel
    measures it (the best of `runs`, reading and writing `nbytes` each)."""
    import pyopencl as cl

    program = cl.Program(ctx.cl_context, "__kernel void copy(__global const float4 *a, "
                         "__global float4 *b) { b[get_global_id(0)] = a[get_global_id(0)]; }"
                         ).build()
    kernel = cl.Kernel(program, "copy")
    src, dst = ctx.buffer(nbytes), ctx.buffer(nbytes)
    cl.enqueue_fill_buffer(ctx.queue, src, np.float32(1), 0, nbytes)
    best = float("inf")
    for _ in range(runs + 1):
        start = time.perf_counter()
        kernel(ctx.queue, (nbytes // 16,), None, src, dst)
        ctx.queue.finish()
        best = min(best, time.perf_counter() - start)
    return 2 * nbytes / best


def peak_flops(ctx, runs: int = 20) -> float:
    """The device's float throughput in flop/s, as a kernel of independent multiply-adds
    on vectors of its preferred width measures it (the best of `runs`, a few ms each: on
    the shared machine single runs vary by 2x; a multiply-add counts two)."""
    import pyopencl as cl

    width = max(int(ctx.device.preferred_vector_width_float), 1)
    vector = f"float{width}" if width > 1 else "float"
    chains, steps = 8, 4096
    body = "; ".join(f"x{k} = x{k} * a + b" for k in range(chains))
    source = (f"__kernel void fma_peak(__global {vector} *out, const float a, const float b) {{"
              f" {vector} " + ", ".join(f"x{k} = ({vector})(get_global_id(0) + {k})"
                                      for k in range(chains)) +
              f"; for (int i = 0; i < {steps}; ++i) {{ {body}; }} out[get_global_id(0)] = "
              + " + ".join(f"x{k}" for k in range(chains)) + "; }")
    kernel = cl.Kernel(cl.Program(ctx.cl_context, source).build(), "fma_peak")
    items = 256 * max(int(ctx.device.max_compute_units), 1)
    out = ctx.buffer(4 * width * items)
    best = float("inf")
    for _ in range(runs + 1):
        start = time.perf_counter()
        kernel(ctx.queue, (items,), None, out, np.float32(0.999), np.float32(1e-3))
        ctx.queue.finish()
        best = min(best, time.perf_counter() - start)
    return 2.0 * chains * steps * width * items / best


# Floating-point operations a frame cannot do without, per item (frame_flops).
FLOPS_PER_VERTEX = 32          # 3x4 transform, the divide by w, the viewport
FLOPS_PER_TRIANGLE = 30        # edge coefficients, area, depth plane
FLOPS_PER_FRAGMENT = 5         # three edge steps, a depth step, the depth test
FLOPS_PER_SHADED_PIXEL = 50    # perspective weights; normal, position and uv interpolated
FLOPS_PER_LIGHT = 40           # light and half vectors, two dot products, the power
FLOPS_PER_TEXTURE = 80         # level of detail and two bilinear lookups, trilinear


def frame_flops(scene: Scene, resolution: tuple[int, int], shaded_pixels: int) -> float:
    """A floor on a frame's arithmetic, from operation counts (FLOPS_PER_*): its
    vertices projected, triangles set up, every fragment tested (the pixel centres the
    triangles cover, hidden ones too: their summed screen area), every visible pixel
    shaded once, Phong per light, one trilinear lookup where textured (anisotropic
    filtering's extra probes not counted)."""
    from ..frame.vertex import to_clip
    from ..scene.flatten import flatten

    h, w = resolution
    flat = flatten(scene, normals=False, uv=False)
    clip = to_clip(flat.positions, scene.camera.view_proj(resolution))
    corners = clip[flat.faces]                                   # (T, 3, 4)
    front = (corners[..., 3] > 0).all(axis=1)
    xy = corners[front, :, :2] / corners[front, :, 3:]
    xy = (np.clip(xy, -1.0, 1.0) + 1.0) * 0.5 * np.array([w, h])  # pixels, clipped to frame
    e1, e2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    fragments = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    textured = any(m.material.texture is not None for m in scene.meshes)
    per_pixel = FLOPS_PER_SHADED_PIXEL + FLOPS_PER_LIGHT * len(scene.lights) + (
        FLOPS_PER_TEXTURE if textured else 0)
    return (FLOPS_PER_VERTEX * len(flat.positions) + FLOPS_PER_TRIANGLE * len(flat.faces)
            + FLOPS_PER_FRAGMENT * fragments + per_pixel * shaded_pixels)


def frame_bytes(scene: Scene, resolution: tuple[int, int]) -> int:
    """The least a frame must move: its outputs written (colour float4, depth, id) and,
    read once, the scene's vertices (position and normal, float32), faces and texels."""
    h, w = resolution
    vertices = sum(len(m.data.vertices) for m in scene.meshes)
    faces = sum(len(m.data.faces) for m in scene.meshes)
    texels = sum(16 * m.material.texture.texel_count for m in scene.meshes
                 if m.material.texture is not None)
    return h * w * (16 + 4 + 4) + vertices * 24 + faces * 12 + texels


def fixed_cost(ctx, runs: int, resolution: tuple[int, int] = (270, 480)) -> dict:
    """What a frame costs whatever it draws (Python, launches, the wait, read-back): the
    frame time of one sub-pixel triangle, median with min and max."""
    from ..scene.meshes import MeshData
    from ..scene.model import Mesh

    tiny = MeshData(np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]]),
                    np.array([[0, 1, 2]]))
    scene = Scene((Mesh(tiny),))
    render(ctx, scene, resolution=resolution)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        frame = render(ctx, scene, resolution=resolution)
        times.append(time.perf_counter() - start)
    return {"resolution": [resolution[1], resolution[0]],
            "median_ms": 1e3 * statistics.median(times), "min_ms": 1e3 * min(times),
            "max_ms": 1e3 * max(times), "runs": runs,
            "stages_ms": {k: 1e3 * v for k, v in frame.timings.items()}}


def _peer_render_options(ps: dict, resolution: tuple[int, int]) -> dict:
    """render()'s options for a peer scene of the config at `resolution` (H, W)."""
    return {"resolution": resolution, "shading": ps.get("shading", "phong"),
            **({"filter": ps["filter"]} if "filter" in ps else {})}


def _peer_section(ctx, gl, settings: Settings, progress_bars: bool, bandwidth: float,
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
            ours, theirs, stages = [], [], []
            with tqdm(total=settings.peer_runs, desc=f"peer: {ps['name']} {w}x{h}",
                      disable=not progress_bars, file=sys.stderr) as bar:
                for _ in range(settings.peer_runs):
                    start = time.perf_counter()
                    frame = render(ctx, scene, **kwargs)
                    ours.append(time.perf_counter() - start)
                    stages.append(frame.timings)
                    if renderer is not None:
                        start = time.perf_counter()
                        renderer.render()
                        theirs.append(time.perf_counter() - start)
                    bar.update(1)
            memory = frame_bytes(scene, (h, w)) / bandwidth
            arithmetic = frame_flops(scene, (h, w), int((frame.tri_id >= 0).sum())) / flops
            limit = max(memory, arithmetic)
            row = {"scene": ps["name"], "resolution": [w, h], "triangles": int(
                       sum(len(m.data.faces) for m in scene.meshes)),
                   "ours_ms": 1e3 * statistics.median(ours), "ours_min_ms": 1e3 * min(ours),
                   "ours_max_ms": 1e3 * max(ours), "memory_ms": 1e3 * memory,
                   "arithmetic_ms": 1e3 * arithmetic, "limit_ms": 1e3 * limit,
                   "of_limit": statistics.median(ours) / limit,
                   "stages_ms": {k: 1e3 * statistics.median(s[k] for s in stages)
                                 for k in stages[0]}}
            if theirs:
                row.update(llvmpipe_ms=1e3 * statistics.median(theirs),
                           llvmpipe_min_ms=1e3 * min(theirs),
                           llvmpipe_max_ms=1e3 * max(theirs),
                           ratio=statistics.median(theirs) / statistics.median(ours))
                renderer.release()
            rows.append(row)
    return rows


# The kernel forms the "Vector and scalar kernels" section times: DevicePolicy fields
# beside the defaults (a CPU's stamp raster and vector shading).
KERNEL_FORMS = {
    "default": {},
    "scalar shading": {"vector_width": 1},
    "per-pixel raster": {"stamp_lanes": 0},
}


def _kernel_forms_section(ctx, settings: Settings, progress_bars: bool) -> list[dict]:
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
            timed = _time_frames({name: (form, scene, kwargs)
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


def _scaling_section(ctx, gl, settings: Settings, out: Path, progress_bars: bool) -> dict:
    """Frame time and throughput against triangles, resolution and tile size."""
    from tqdm import tqdm

    from ..scene import meshes
    from ..scene.model import Mesh
    from .peer import LlvmpipeRenderer

    sc = settings.scaling
    base = load_scene((settings.config_dir / sc["scene"]).resolve())
    runs = max(2, settings.runs // 2)

    def measure(scene, resolution, tile_size=16):
        render(ctx, scene, resolution=resolution, tile_size=tile_size)
        ours = []
        for _ in range(runs):
            start = time.perf_counter()
            render(ctx, scene, resolution=resolution, tile_size=tile_size)
            ours.append(time.perf_counter() - start)
        theirs = None
        if gl is not None and tile_size == 16:
            renderer = LlvmpipeRenderer(gl, scene, resolution=resolution, shading="phong")
            theirs = _time_peer(renderer, runs, _NullBar())["median_s"]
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
            ours, _ = measure(base, (1080, 1920), tile)
            result["tile_size"].append({"tile_size": tile, "ours_ms": 1e3 * ours})
            bar.update(1)
    result["chart"] = _scaling_chart(out, result)
    return result


def _batch_section(ctx, gl, settings: Settings) -> dict:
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
    for _ in range(int(b.get("runs", 3))):
        for name, draw in renderers.items():
            start = time.perf_counter()
            draw()
            times[name].append(time.perf_counter() - start)
    if peer is not None:
        peer.release()
    views = len(cameras)
    return {"scene": Path(b["scene"]).stem, "views": views, "resolution": [w, h],
            "outputs": list(outputs), "triangles": sum(len(m.data.faces) for m in base.meshes),
            "rows": [{"renderer": name, "median_s": statistics.median(t), "min_s": min(t),
                      "max_s": max(t), "fps": views / statistics.median(t)}
                     for name, t in times.items()]}


def _polygon_section(ctx, out: Path) -> dict:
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
            "mach": mach, "chart": _polygon_chart(out, rolls, values)}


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


def _polygon_chart(out: Path, rolls: list[int], values: dict[str, list[float]]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {"perspective": "triangles (the quad split in two)",
             "scanline": "scanline over the quad (Gouraud's method)",
             "mean_value": "mean value coordinates over the quad"}
    fig, ax = plt.subplots(figsize=(7, 4))
    for mode, v in values.items():
        ax.plot(rolls, v, "o-", ms=3, label=names[mode])
    ax.set(xlabel="roll of the view (degrees)", ylabel="colour at a fixed point of the quad",
           title="one point of a quad as the view rolls")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "polygon-roll.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


class _NullBar:
    def update(self, n: int) -> None:
        pass


# ---------------------------------------------------------------------------------
# Charts and the report

def _error_chart(out: Path, name: str, rows: list[dict], peer: dict | None) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scored = [r for r in rows if not r["speed_only"] and r["rmse"] > 0]
    fig, ax = plt.subplots(figsize=(7.5, 5))
    points = [(r["median_ms"], r["rmse"]) for r in scored]
    groups = sorted({r["group"] for r in scored})
    for g in groups:
        sel = [r for r in scored if r["group"] == g]
        ax.scatter([r["median_ms"] for r in sel], [r["rmse"] for r in sel], label=g, s=28)
    ax.set_xscale("log")
    ax.set_yscale("log")
    _place_labels(ax, points, [r["variant"] for r in scored])
    front = pareto_front(points)
    ax.plot([points[i][0] for i in front], [points[i][1] for i in front], "k--", lw=1,
            label="Pareto front")
    if peer is not None:
        ax.scatter([peer["median_ms"]], [peer["rmse"]], marker="x", color="red", s=60,
                   label="llvmpipe (phong)")
    ax.set_xlabel("median frame time (ms), log")
    ax.set_ylabel("RMSE against the reference (linear), log")
    ax.set_title(f"{name}: error against time")
    _plain_log_labels(ax)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path = out / f"{name}-error-vs-time.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    for i, r in enumerate(scored):
        r["pareto"] = i in front
    return path.name


def _plain_log_labels(ax) -> None:
    """Log axes labelled at 1, 2 and 5 times powers of ten, as plain numbers: matplotlib's
    own minor labels overlap when an axis spans less than a decade."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log" and axis.get_major_locator().__class__.__name__ != "FixedLocator":
            axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(NullFormatter())


# Label offsets (points) tried in turn, so that the names of nearby points do not overlap.
LABEL_OFFSETS = [(4, 2), (4, -9), (4, 10), (4, -17), (4, 18), (-4, 2), (-4, -9), (-4, 10),
                 (4, -25), (4, 26), (-4, -17), (-4, 18)]


def _place_labels(ax, points: list[tuple[float, float]], names: list[str],
                  fontsize: float = 6) -> None:
    """Each point's name at the first offset whose box misses the boxes placed so far."""
    ax.autoscale_view()
    to_px = ax.transData.transform
    scale = ax.figure.dpi / 72  # points to pixels
    placed: list[tuple[float, float, float, float]] = []
    for (x, y), name in sorted(zip(points, names)):
        px, py = to_px((x, y))
        width, height = 0.6 * fontsize * len(name) * scale, fontsize * scale
        for dx, dy in LABEL_OFFSETS:
            left = px + dx * scale - (width if dx < 0 else 0)
            box = (left, py + dy * scale, left + width, py + dy * scale + height)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                       for b in placed):
                break
        placed.append(box)
        ax.annotate(name, (x, y), fontsize=fontsize, xytext=(dx, dy),
                    textcoords="offset points", ha="right" if dx < 0 else "left",
                    arrowprops={"arrowstyle": "-", "lw": 0.3, "alpha": 0.5}
                    if abs(dy) > 10 else None)


def _scaling_chart(out: Path, result: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    tri, res, tiles = result["triangles"], result["resolution"], result["tile_size"]
    n = [r["triangles"] for r in tri]
    px = [r["resolution"][0] * r["resolution"][1] for r in res]
    panels = [
        (axes[0, 0], n, tri, "ms", "triangles (icosphere), 1280x720", "frame time (ms)",
         "time against triangles"),
        (axes[1, 0], n, tri, "mtris", "triangles (icosphere), 1280x720", "Mtriangles/s",
         "throughput against triangles"),
        (axes[0, 1], px, res, "ms", f"pixels ({result['scene']})", "frame time (ms)",
         "time against resolution"),
        (axes[1, 1], px, res, "mpix", f"pixels ({result['scene']})", "Mpixels/s",
         "throughput against resolution"),
    ]
    for ax, x, rows, quantity, xlabel, ylabel, title in panels:
        ax.plot(x, [r[f"ours_{quantity}"] for r in rows], "o-", label="clraster")
        if rows and rows[0][f"llvmpipe_{quantity}"]:
            ax.plot(x, [r[f"llvmpipe_{quantity}"] for r in rows], "s-", label="llvmpipe")
        ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel=ylabel, title=title)
    ax = axes[0, 2]
    sizes = [r["tile_size"] for r in tiles]
    ax.plot(sizes, [r["ours_ms"] for r in tiles], "o-", label="clraster")
    ax.set(xscale="log", xlabel=f"tile size (px), {result['scene']} 1920x1080",
           ylabel="frame time (ms)", title="time against tile size")
    ax.set_xscale("log", base=2)
    ax.set_xticks(sizes, [str(t) for t in sizes])
    axes[1, 2].axis("off")
    for ax in axes.flat[:5]:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        _plain_log_labels(ax)
    fig.tight_layout()
    path = out / "scaling.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


def _fmt(x: float | None, digits: int = 2) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not np.isfinite(x):
        return "inf"
    return f"{x:.{digits}f}"


def _md_header(report: dict) -> list[str]:
    """The machine, the settings, the peer, how to read the report."""
    m = report["machine"]
    s = report["settings"]
    h, w = s["resolution"]
    lines = [
        "# clraster benchmark report", "",
        f"Command: `{report['command']}`" + (" (quick: a smoke test, not for judging)"
                                            if report["quick"] else ""), "",
        f"Machine: {m['processor']} ({m['machine']}, {m['cpu_count']} cores), {m['system']}; "
        f"Python {m['python']}, pyopencl {m['pyopencl']}.", "",
        f"OpenCL device: {m['device']} ({m['compute_units']} compute units). Threads given to "
        f"PoCL and llvmpipe: {s['threads']}.", "",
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
              "that lists the other names after `=`. `*` marks the Pareto front. Each scene's "
              "folder holds every variant's image (`NAME.png`, `NAME.exr`), its difference "
              "from the reference (`NAME-diff.png`, x4) and the references themselves "
              "(`reference-1.png`, and `reference-2.png` ... where a variant changes the "
              "picture itself, as a mapping's surface does, not only how it is rendered).",
              ""]
    return lines


def _md_scenes(report: dict) -> list[str]:
    """One table and chart per scene."""
    lines: list[str] = []
    for entry in report["scenes"]:
        lines += [f"## {entry['scene']}", "", f"![error against time]({entry['chart']})", "",
                  "| variant | group | median ms | min-max ms | build ms | RMSE | PSNR dB | FLIP "
                  "| stages (ms) | images |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---|---|"]
        for r in entry["rows"]:
            stages = ", ".join(f"{k} {v:.1f}" for k, v in r["stages_ms"].items())
            img = r["images"]
            links = f"[png]({img['png']}) [exr]({img['exr']})" + (
                f" [diff]({img['diff']})" if "diff" in img else "")
            mark = "*" if r.get("pareto") else ""
            also = f" (= {', '.join(r['aliases'])})" if r.get("aliases") else ""
            lines.append(
                f"| {r['variant']}{mark}{also} | {r['group']} | {_fmt(r['median_ms'])} | "
                f"{_fmt(r['min_ms'])}-{_fmt(r['max_ms'])} | {_fmt(r['build_ms'], 0)} | "
                f"{_fmt(r.get('rmse'), 5)} | {_fmt(r.get('psnr'), 1)} | "
                f"{_fmt(r.get('flip'), 4)} | {stages} | {links} |")
        if "llvmpipe" in entry:
            p = entry["llvmpipe"]
            lines += ["", f"llvmpipe (Phong, the scene's own texture filter, per-vertex "
                      f"coordinates for per-pixel mappings): {_fmt(p['median_ms'])} ms "
                      f"({_fmt(p['min_ms'])}-{_fmt(p['max_ms'])}), RMSE {_fmt(p['rmse'], 5)}, "
                      f"PSNR {_fmt(p['psnr'], 1)} dB; llvmpipe / clraster default frame time: "
                      f"**{_fmt(p['ratio'])}** ([png]({p['images']['png']}))."]
        lines.append("")
    return lines


def _md_ubershader(report: dict) -> list[str]:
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
        lines.append(f"| {u['scene']} | {_fmt(u['specialized_ms'])} | {_fmt(u['ubershader_ms'])} "
                     f"| {_fmt(u['speedup'])} | {_fmt(u['specialized_build_ms'], 0)} | "
                     f"{_fmt(u['ubershader_build_ms'], 0)} | {u['same_ids']} | "
                     f"{u['max_color_difference']:.1e} |")
    lines += ["", f"Distinct programs built in this run: {report['programs_built']}.", ""]
    return lines


def _md_peer(report: dict) -> list[str]:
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
                  "how far each scene is from twice llvmpipe's speed.", "",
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
                  f"kernel measures on the device ({_fmt(bw, 1)} GB/s). Arithmetic: the "
                  f"floating-point operations it cannot do without, estimated from "
                  f"operation counts (per vertex {FLOPS_PER_VERTEX}, per triangle "
                  f"{FLOPS_PER_TRIANGLE}, per fragment tested {FLOPS_PER_FRAGMENT} (the "
                  f"triangles' summed screen area, hidden ones too), per visible pixel "
                  f"{FLOPS_PER_SHADED_PIXEL}, {FLOPS_PER_LIGHT} a light, "
                  f"{FLOPS_PER_TEXTURE} for a trilinear lookup; anisotropic filtering's "
                  f"extra probes not counted, so a lower bound), over the rate a kernel of "
                  f"independent multiply-adds measures ({_fmt(peer.get('peak_gflops'), 0)} "
                  f"GFLOP/s). `x limit` is clraster's time over the larger.", "",
                  "| scene | resolution | triangles | clraster ms | llvmpipe ms | ratio | of 2x "
                  "| memory ms | arithmetic ms | x limit | largest stage | clraster stages (ms) |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|"]
        for r in rows:
            stages = ", ".join(f"{k} {v:.1f}" for k, v in r["stages_ms"].items())
            top = max(r["stages_ms"], key=r["stages_ms"].get)
            share = r["stages_ms"][top] / max(sum(r["stages_ms"].values()), 1e-9)
            ratio = r.get("ratio")
            theirs = (f"{_fmt(r['llvmpipe_ms'])} ({_fmt(r['llvmpipe_min_ms'])}-"
                      f"{_fmt(r['llvmpipe_max_ms'])})" if ratio else "not measured")
            lines.append(f"| {r['scene']} | {r['resolution'][0]}x{r['resolution'][1]} | "
                         f"{r['triangles']} | {_fmt(r['ours_ms'])} ({_fmt(r['ours_min_ms'])}-"
                         f"{_fmt(r['ours_max_ms'])}) | {theirs} | {_fmt(ratio)} | "
                         f"{_fmt(ratio / 2 if ratio else None)} | {_fmt(r['memory_ms'])} | "
                         f"{_fmt(r['arithmetic_ms'])} | {_fmt(r['of_limit'], 1)} | "
                         f"{top} ({share:.0%}) | {stages} |")
        lines.append("")
    return lines


def _md_kernel_forms(report: dict) -> list[str]:
    """The vector kernels against their scalar forms."""
    rows = report.get("kernel_forms")
    if not rows:
        return []
    w, h = rows[0]["resolution"]
    lines = ["## Vector and scalar kernels", "",
             f"Each peer scene at {w}x{h} with the CPU's kernels (the stamp raster, shading "
             f"{rows[0]['vector_width']} pixels a work-item) against the scalar forms kept "
             "for GPUs: shading one pixel a work-item (`Context.vector_width = 1`), and the "
             "raster's one work-item a pixel (`Context.stamp_raster = False`); frames "
             "interleaved, medians; whether the triangle ids equal the default's and the "
             "largest colour difference from it (the raster forms must agree exactly; the "
             "shading forms round differently, by about 1e-5, more where a pixel's level "
             "of detail sits on a mip level's boundary).", "",
             "| scene | kernels | frame ms | raster ms | shade ms | same ids | "
             "colour difference |",
             "|---|---|---:|---:|---:|---|---:|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['form']} | {_fmt(r['median_ms'])} | "
                     f"{_fmt(r['raster_ms'])} | {_fmt(r['shade_ms'])} | {r['same_ids']} | "
                     f"{r['max_color_difference']:.1e} |")
    return lines + [""]


def _md_fixed_cost(report: dict) -> list[str]:
    """The fixed cost of a frame."""
    lines: list[str] = []
    fixed = report.get("fixed_cost")
    if fixed:
        w, h = fixed["resolution"]
        stages = ", ".join(f"{k} {v:.2f}" for k, v in fixed["stages_ms"].items())
        lines += ["## The fixed cost of a frame", "",
                  f"One sub-pixel triangle at {w}x{h}, {fixed['runs']} frames: "
                  f"{_fmt(fixed['median_ms'])} ms ({_fmt(fixed['min_ms'])}-"
                  f"{_fmt(fixed['max_ms'])}); what every frame pays whatever it draws "
                  f"(Python, kernel launches, the one wait, read-back). Stages of the last "
                  f"frame (ms): {stages}.", ""]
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


def _md_scaling(report: dict) -> list[str]:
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
            lines.append(f"| {r['triangles']} | {_fmt(r['ours_ms'])} | {_fmt(r['llvmpipe_ms'])} "
                         f"| {_fmt(r['ours_mtris'])} | {_fmt(r['llvmpipe_mtris'])} |")
        lines += ["", f"Against resolution: {sc['scene']}.", "",
                  "| resolution | clraster ms | llvmpipe ms | clraster Mpix/s | "
                  "llvmpipe Mpix/s |", "|---|---:|---:|---:|---:|"]
        for r in sc["resolution"]:
            lines.append(f"| {r['resolution'][0]}x{r['resolution'][1]} | {_fmt(r['ours_ms'])} | "
                         f"{_fmt(r['llvmpipe_ms'])} | {_fmt(r['ours_mpix'])} | "
                         f"{_fmt(r['llvmpipe_mpix'])} |")
        lines += ["", f"Against tile size: {sc['scene']} at 1920x1080 (clraster only).", "",
                  "| tile size | clraster ms |", "|---:|---:|"]
        for r in sc["tile_size"]:
            lines.append(f"| {r['tile_size']} | {_fmt(r['ours_ms'])} |")
        lines.append("")
    return lines


def _md_batch(report: dict) -> list[str]:
    """Many views of one scene."""
    b = report.get("batch")
    if not b:
        return []
    lines = ["## Batches of views", "",
             f"{b['views']} views of {b['scene']} ({b['triangles']} triangles) orbiting its "
             f"target, {b['resolution'][0]}x{b['resolution'][1]}, outputs "
             f"{', '.join(b['outputs'])}, Phong shading; each renderer times the whole "
             "batch, the renderers alternating, medians (min-max) of the runs. The loop "
             "keeps each frame's arrays as render() returns them (mapped device buffers); "
             "render_batch copies each view into stacked (N, H, W, ...) arrays, as the "
             "loop followed by np.stack does. llvmpipe draws the same views with the "
             "program of the peer section (normals from a second colour target) and "
             "reads every target back.", "",
             "| renderer | batch s | min-max s | frames/s |", "|---|---:|---:|---:|"]
    for r in b["rows"]:
        lines.append(f"| {r['renderer']} | {_fmt(r['median_s'], 3)} | {_fmt(r['min_s'], 3)}-"
                     f"{_fmt(r['max_s'], 3)} | {_fmt(r['fps'], 1)} |")
    lines.append("")
    return lines


def _md_polygons(report: dict) -> list[str]:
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
        lines.append(f"| {mode} | {_fmt(min(v), 4)} | {_fmt(max(v), 4)} | "
                     f"{_fmt(max(v) - min(v), 4)} |")
    lines += ["", "Mach bands: on a 12-sided cylinder, 256x256, the mean jump of the "
              "intensity's slope along rows where three pixels cross a triangle edge, over "
              "the same inside a triangle (Gouraud's slope is discontinuous at edges):", "",
              "| shading | at edges | inside faces | ratio |", "|---|---:|---:|---:|"]
    for shading, m in p["mach"].items():
        lines.append(f"| {shading} | {_fmt(m['at_edges'], 5)} | {_fmt(m['inside'], 5)} | "
                     f"{_fmt(m['ratio'], 1)} |")
    lines.append("")
    return lines


def markdown(report: dict) -> str:
    lines = []
    for section in (_md_header, _md_scenes, _md_ubershader, _md_peer, _md_kernel_forms,
                    _md_fixed_cost,
                     _md_batch, _md_polygons, _md_stability, _md_conformance, _md_scaling):
        lines += section(report)
    return "\n".join(lines)
