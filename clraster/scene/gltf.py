"""glTF / GLB files with their materials, as Meshes (one per primitive).

trimesh reads the geometry, the texture coordinates, the vertex colours and the PBR
material of each primitive; what trimesh does not keep (the texture's sampler,
KHR_texture_transform) is read from the file's JSON. What the Phong model honours:
baseColorFactor and baseColorTexture (sRGB) with its sampler's wrap and filters and
KHR_texture_transform, alphaMode MASK with alphaCutoff, doubleSided (single-sided
materials cull their back faces), vertex colours. What it cannot show (metallic-
roughness, emissive, normal and occlusion maps, BLEND transparency, other
extensions) is reported once per file, as a warning naming the materials.
"""

from __future__ import annotations

import json
import struct
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from .meshes import MeshData, from_trimesh
from .model import Material, Mesh
from .textures import Texture

WRAPS = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
# glTF minification filter -> the nearest clraster filter (magnification decides the
# no-mip cases).
MIN_FILTERS = {9728: "nearest", 9729: "bilinear", 9984: "nearest_mip", 9985: "bilinear_mip",
               9986: "trilinear", 9987: "trilinear"}
HONOURED_EXTENSIONS = {"KHR_texture_transform"}


def gltf_json(path: Path) -> dict[str, Any]:
    """The JSON document of a .gltf or .glb file."""
    data = path.read_bytes()
    if data[:4] == b"glTF":  # GLB: a 12-byte header, then chunks; the first is the JSON
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            raise ValueError(f"{path}: a GLB whose first chunk is not JSON")
        return json.loads(data[20:20 + length])
    return json.loads(data)


def load_gltf(path: str | Path) -> tuple[Mesh, ...]:
    """Every primitive of a glTF or GLB file as a Mesh with its material, placed by the
    file's node transforms (`Mesh.transform`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    try:
        loaded = trimesh.load(path, process=False, force="scene")
        doc = gltf_json(path)
    except Exception as exc:  # trimesh and json raise many kinds
        raise ValueError(f"{path}: cannot be read as glTF ({exc})") from exc
    materials = doc.get("materials", [])
    by_name = {m.get("name"): m for m in materials if m.get("name")}
    ignored: dict[str, set[str]] = {}
    meshes = []
    for node in loaded.graph.nodes_geometry:
        matrix, name = loaded.graph[node]
        geometry = loaded.geometry[name]
        if not isinstance(geometry, trimesh.Trimesh):
            continue
        data = from_trimesh(geometry, path)
        pbr = getattr(geometry.visual, "material", None)
        spec = by_name.get(getattr(pbr, "name", None)) or (
            materials[0] if len(materials) == 1 else {})
        material, cull = _material(pbr, spec, doc, data, path, ignored)
        meshes.append(Mesh(data, material, name=f"{path.stem}/{node}", transform=matrix,
                           cull=cull))
    if not meshes:
        raise ValueError(f"{path}: holds no triangle mesh")
    if ignored:
        listing = "; ".join(f"{feature} ({', '.join(sorted(names))})"
                            for feature, names in sorted(ignored.items()))
        warnings.warn(f"{path}: ignored what the Phong model cannot show: {listing}",
                      stacklevel=2)
    return tuple(meshes)


def _material(pbr: object, spec: dict[str, Any], doc: dict[str, Any], data: MeshData,
              path: Path, ignored: dict[str, set[str]]) -> tuple[Material, str]:
    """A primitive's Material and its own cull mode."""
    name = spec.get("name") or getattr(pbr, "name", None) or "unnamed"
    metal = spec.get("pbrMetallicRoughness", {})
    factor = np.asarray(metal.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), np.float64)
    options: dict[str, Any] = {"base_color": tuple(factor[:3])}
    info = metal.get("baseColorTexture")
    image = getattr(pbr, "baseColorTexture", None)
    if info is not None and image is not None and data.uv is not None:
        options.update(_texture(np.asarray(image), info, doc))
    mode = spec.get("alphaMode", "OPAQUE")
    if mode == "MASK" and "texture" in options:
        # alpha = texture alpha x factor alpha >= cutoff, as a cutoff on the texture's
        options.update(alpha_mode="mask", alpha_cutoff=min(
            float(spec.get("alphaCutoff", 0.5)) / max(factor[3], 1e-6), 1.0))
    for feature, present in (
            ("metallic-roughness", any(k in metal for k in (
                "metallicFactor", "roughnessFactor", "metallicRoughnessTexture"))),
            ("emissive", "emissiveTexture" in spec or any(spec.get("emissiveFactor", [0]))),
            ("normal maps", "normalTexture" in spec),
            ("occlusion maps", "occlusionTexture" in spec),
            ("BLEND transparency", mode == "BLEND"),
            *((f"extension {e}", True) for e in spec.get("extensions", {})
              if e not in HONOURED_EXTENSIONS)):
        if present:
            ignored.setdefault(feature, set()).add(name)
    try:
        return Material(**options), "none" if spec.get("doubleSided", False) else "back"
    except ValueError as exc:
        raise ValueError(f"{path}: material '{name}': {exc}") from exc


def _texture(image: np.ndarray, info: dict[str, Any], doc: dict[str, Any]) -> dict[str, Any]:
    """A baseColorTexture's Texture with its sampler, and its KHR_texture_transform."""
    texture = doc.get("textures", [])[info["index"]] if "index" in info else {}
    sampler = doc.get("samplers", [])[texture["sampler"]] if "sampler" in texture else {}
    wrap = (WRAPS.get(sampler.get("wrapS", 10497), "repeat"),
            WRAPS.get(sampler.get("wrapT", 10497), "repeat"))
    minify = MIN_FILTERS.get(sampler.get("minFilter"), "trilinear")
    if minify == "nearest" and sampler.get("magFilter") == 9729:
        minify = "bilinear"
    if image.ndim == 3 and image.shape[2] > 4:
        image = image[..., :4]
    options: dict[str, Any] = {
        "texture": Texture(image, wrap=wrap, colorspace="srgb" if image.dtype.kind in "ui"
                           else "linear"), "filter": minify}
    transform = info.get("extensions", {}).get("KHR_texture_transform")
    if transform:
        options.update(uv_offset=tuple(transform.get("offset", (0.0, 0.0))),
                       uv_rotation=float(np.degrees(transform.get("rotation", 0.0))),
                       uv_scale=tuple(transform.get("scale", (1.0, 1.0))))
    return options
