"""Benchmark configuration: the variants and their groups, configs/bench.toml read into
Settings."""

from __future__ import annotations

import dataclasses
import json
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import validate
from ..options import RenderOptions
from ..scene.mapping import Mapping
from ..scene.model import Scene
from ..scene.textures import Texture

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
                              source=texture.source, source_bits=texture.source_bits)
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
    resolution: tuple[int, int]          # (H, W); each of `scenes` has its own "resolution"
    reference_spp: int
    runs: int
    threads: int
    scenes: tuple[dict, ...]
    groups: dict[str, tuple[Variant, ...]]
    peer_resolutions: tuple[tuple[int, int], ...]
    peer_scenes: tuple[dict, ...]
    peer_runs: int
    peer_msaa: int                       # also both with multisampling at this count (1: not)
    scaling: dict
    config_dir: Path
    # the peer's frames alternate at least this long a scene (past peer_runs pairs), and
    # the fixed cost's frames run as long
    peer_seconds: float = 0.0
    batch: dict = field(default_factory=dict)
    # the cube fit of clraster.torch against PyTorch3D and plain PyTorch ([torch]: size,
    # steps, rounds, pytorch3d_steps)
    torch: dict = field(default_factory=dict)
    # the glass scene against llvmpipe's back-to-front ([transparency]: scene,
    # resolution, reference_spp, layers, runs)
    transparency: dict = field(default_factory=dict)
    # cases and seed of the harness run ([conformance]; 0 cases: the section is not run)
    conformance: dict = field(default_factory=dict)


def _hw(value: Any, name: str) -> tuple[int, int]:
    """A config's [W, H] as (H, W), checked."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(f"{name}: expected [width, height], got {value!r}")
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
    resolution = _hw(q.get("resolution", s.get("resolution", [480, 270])), "resolution")
    scenes = [sc for sc in doc.get("scenes", []) if not q or sc["name"] in q.get("scenes", [])]
    for sc in scenes:
        # a scene's own size (W x H) where the table's question needs one (antialiasing
        # at 1920x1080), as (H, W); else [settings]'
        sc["resolution"] = (_hw(sc["resolution"], f"scenes.{sc['name']}.resolution")
                            if "resolution" in sc else resolution)
        sc.setdefault("exr", True)  # EXR images beside the PNGs (bench/scenes.py)
        if not isinstance(sc["exr"], bool):
            raise ValueError(f"scenes.{sc['name']}.exr: expected true or false, got "
                             f"{sc['exr']!r}")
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
        resolution=resolution,
        reference_spp=int(q.get("reference_spp", s.get("reference_spp", 64))),
        runs=int(q.get("runs", s.get("runs", 5))),
        threads=int(s.get("threads", os.cpu_count() or 1)),
        scenes=tuple(scenes), groups=groups,
        peer_resolutions=tuple(_hw(r, "peer.resolutions") for r in q.get(
            "peer_resolutions", peer.get("resolutions", [[1920, 1080], [480, 270]]))),
        peer_scenes=tuple(peer_scenes),
        peer_runs=int(q.get("runs", peer.get("runs", s.get("runs", 5)))),
        peer_msaa=int(peer.get("msaa", 1)),
        peer_seconds=float(q.get("peer_seconds", peer.get("seconds", 0.0))),
        scaling=scaling, config_dir=path.parent, batch=_batch_settings(doc, q),
        torch=_torch_settings(doc, q), transparency=_transparency_settings(doc, q),
        conformance={"cases": int(q.get("conformance_cases", doc.get("conformance", {}).get(
            "cases", 0))), "seed": int(doc.get("conformance", {}).get("seed", 21))})


def _torch_settings(doc: dict, quick: dict) -> dict:
    """[torch]: the cube fit (quick: torch_size, torch_steps, one round, one PyTorch3D
    step)."""
    fit = dict(doc.get("torch", {}))
    if fit:
        fit.setdefault("pytorch3d_steps", 3)
    if fit and quick:
        fit.update(size=quick.get("torch_size", 64), steps=quick.get("torch_steps", 4),
                   rounds=1, pytorch3d_steps=1)
    return fit


def _transparency_settings(doc: dict, quick: dict) -> dict:
    """[transparency]: the glass scene (quick: transparency_resolution, 2 runs)."""
    section = dict(doc.get("transparency", {}))
    if section and quick:
        section.update(resolution=quick.get("transparency_resolution", [160, 90]),
                       reference_spp=quick.get("reference_spp", 4), runs=2)
    return section


def _batch_settings(doc: dict, quick: dict) -> dict:
    """[batch]: many views of one scene (quick: batch_views, batch_resolution)."""
    batch = dict(doc.get("batch", {}))
    if batch and quick:
        batch.update(views=quick.get("batch_views", 4),
                     resolution=quick.get("batch_resolution", [128, 128]), runs=1)
    return batch
