"""The float64 references of the variants, cached on disk under a key of everything that
produced them (and rendered on a dask cluster when one is given)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .. import io, reference
from ..scene.model import Scene
from ..scene.toml import load_scene, scene_files
from .config import BASELINE, REFERENCE_SOURCES, Settings, Variant, apply_variant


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

    wanted: dict[Path, tuple[Path, Variant, tuple[int, int]]] = {}
    for sc in settings.scenes:
        scene_path = (settings.config_dir / sc["file"]).resolve()
        for v in [BASELINE] + [v for g in sc["groups"] for v in settings.groups[g]]:
            path = _reference_path(scene_path, v, sc["resolution"], settings.reference_spp,
                                   cache_dir)
            if not path.is_file():
                wanted.setdefault(path, (scene_path, v, sc["resolution"]))
    futures = {client.submit(render_reference, scene_path, v, size,
                             settings.reference_spp, pure=False): path
               for path, (scene_path, v, size) in wanted.items()}
    cache_dir.mkdir(parents=True, exist_ok=True)
    for future in as_completed(futures):
        io.write_image(futures[future], future.result())
    return len(futures)
