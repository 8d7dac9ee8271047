"""glTF / GLB files with their materials, as Meshes (one per primitive).

trimesh reads the geometry (accessors, the node graph, texture coordinates, vertex
colours); the rest is read from the file's JSON here: each primitive's material, its
textures (decoded by OpenImageIO through Texture.from_file / from_bytes, the one image
path of every loader, so palette, grey, grey + alpha, 16-bit and CMYK images arrive as
their colours), samplers, KHR_texture_transform and TANGENT.

What the Phong model honours: baseColorFactor and baseColorTexture (sRGB) with its
sampler's wrap and filters; alphaMode OPAQUE (alpha ignored), MASK with alphaCutoff and
BLEND (transparency), alpha the factor's times the texture's times COLOR_0's;
normalTexture with its scale (tangent space, the file's TANGENT or tangents made from
the UVs); emissiveFactor, emissiveTexture and KHR_materials_emissive_strength;
doubleSided (single-sided materials cull their back faces); vertex colours;
KHR_texture_transform. What it cannot show (metallic-roughness, occlusion maps, other
extensions, texture coordinate sets other than the first) is
reported once per file, as a warning naming the materials. A buffer or image the file
names that is missing or unreadable is an error naming it.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import mimetypes
import struct
import urllib.parse
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from .meshes import from_trimesh
from .model import Material, Mesh
from .textures import Texture

WRAPS = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
# glTF minification filter -> the nearest clraster filter (magnification decides the
# no-mip cases).
MIN_FILTERS = {9728: "nearest", 9729: "bilinear", 9984: "nearest_mip", 9985: "bilinear_mip",
               9986: "trilinear", 9987: "trilinear"}
HONOURED_EXTENSIONS = {"KHR_texture_transform", "KHR_materials_emissive_strength"}
IMAGE_SUFFIXES = {"image/png": ".png", "image/jpeg": ".jpg", "image/webp": ".webp",
                  "image/ktx2": ".ktx2"}


@dataclass
class GltfFile:
    """A glTF file's JSON and its binary data, read on demand: buffers (the GLB's own
    chunk, data: URIs or files beside it) and the textures its materials name."""

    path: Path
    doc: dict[str, Any]
    binary: bytes | None = None
    _buffers: dict[int, bytes] = field(default_factory=dict)
    _textures: dict[tuple, Texture] = field(default_factory=dict)

    @classmethod
    def read(cls, path: Path) -> GltfFile:
        data = path.read_bytes()
        if data[:4] != b"glTF":
            return cls(path, json.loads(data))
        # GLB: a 12-byte header, then chunks (length, type, data); JSON first, BIN next
        chunks, at = {}, 12
        while at + 8 <= len(data):
            length, kind = struct.unpack_from("<I4s", data, at)
            chunks.setdefault(kind, data[at + 8:at + 8 + length])
            at += 8 + length
        if b"JSON" not in chunks:
            raise ValueError(f"{path}: a GLB without a JSON chunk")
        return cls(path, json.loads(chunks[b"JSON"]), chunks.get(b"BIN\x00"))

    def _file(self, uri: str) -> Path:
        return self.path.parent / urllib.parse.unquote(uri)

    def check_files(self) -> None:
        """Every buffer and image file the document names exists (trimesh would read
        a missing image as no texture, and a missing buffer as a parse error)."""
        for kind in ("buffers", "images"):
            for i, item in enumerate(self.doc.get(kind, [])):
                uri = item.get("uri")
                if uri and not uri.startswith("data:") and not self._file(uri).is_file():
                    raise FileNotFoundError(f"{self.path}: {kind}[{i}] names "
                                            f"{self._file(uri)}, which is missing")

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            uri = self.doc["buffers"][index].get("uri")
            if uri is None:
                if self.binary is None:
                    raise ValueError(f"{self.path}: buffers[{index}] has no uri and the "
                                     "file no binary chunk")
                self._buffers[index] = self.binary
            else:
                self._buffers[index] = _uri_bytes(uri) if uri.startswith("data:") \
                    else self._file(uri).read_bytes()
        return self._buffers[index]

    def view(self, index: int) -> tuple[bytes, int, int | None]:
        """A bufferView's buffer, its byte offset and its stride (None: packed)."""
        view = self.doc["bufferViews"][index]
        return self.buffer(view["buffer"]), view.get("byteOffset", 0), view.get("byteStride")

    def float_accessor(self, index: int, width: int) -> np.ndarray | None:
        """A float32 accessor of `width` components as (count, width) float64; None
        for the forms this does not read (sparse, or another component type)."""
        acc = self.doc["accessors"][index]
        types = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
        if (acc.get("componentType") != 5126 or types.get(acc.get("type")) != width
                or "sparse" in acc or "bufferView" not in acc):
            return None
        data, offset, stride = self.view(acc["bufferView"])
        count = acc["count"]
        stride = stride or 4 * width
        start = offset + acc.get("byteOffset", 0)
        if count and start + stride * (count - 1) + 4 * width > len(data):
            raise ValueError(f"{self.path}: accessors[{index}] runs past its buffer")
        array = np.ndarray((count, width), np.dtype("<f4"), data, start, (stride, 4))
        return array.astype(np.float64)

    def sampler(self, info: dict[str, Any]) -> dict[str, Any]:
        """The sampler of the texture a textureInfo names ({} for glTF's defaults)."""
        texture = self.doc.get("textures", [])[info["index"]]
        return self.doc.get("samplers", [])[texture["sampler"]] if "sampler" in texture \
            else {}

    def texture(self, info: dict[str, Any], colorspace: str) -> Texture:
        """The Texture a textureInfo names (its image decoded once per sampler and
        colour space), with its sampler's wrap modes."""
        texture = self.doc.get("textures", [])[info["index"]]
        sampler = self.sampler(info)
        wrap = (WRAPS.get(sampler.get("wrapS", 10497), "repeat"),
                WRAPS.get(sampler.get("wrapT", 10497), "repeat"))
        source = texture.get("source")
        if source is None:
            raise ValueError(f"{self.path}: textures[{info['index']}] has no image source "
                             f"(extensions: {sorted(texture.get('extensions', {}))})")
        key = (source, wrap, colorspace)
        if key not in self._textures:
            image = self.doc["images"][source]
            uri = image.get("uri")
            name = f"{self.path} images[{source}]"
            if uri and not uri.startswith("data:"):
                made = Texture.from_file(self._file(uri), wrap=wrap, colorspace=colorspace)
            else:
                if uri:
                    data, mime = _uri_bytes(uri), uri[5:].split(";")[0].split(",")[0]
                else:
                    buffer, offset, _ = self.view(image["bufferView"])
                    length = self.doc["bufferViews"][image["bufferView"]]["byteLength"]
                    data, mime = buffer[offset:offset + length], image.get("mimeType", "")
                suffix = IMAGE_SUFFIXES.get(mime) or mimetypes.guess_extension(mime) or ".png"
                made = Texture.from_bytes(data, suffix, name=name, wrap=wrap,
                                          colorspace=colorspace)
            self._textures[key] = made
        return self._textures[key]


def _uri_bytes(uri: str) -> bytes:
    """The bytes of a data: URI (base64, as glTF writes them)."""
    header, _, payload = uri.partition(",")
    return base64.b64decode(payload) if header.endswith(";base64") else \
        urllib.parse.unquote_to_bytes(payload)


def load_gltf(path: str | Path) -> tuple[Mesh, ...]:
    """Every primitive of a glTF or GLB file as a Mesh with its material, placed by the
    file's node transforms (`Mesh.transform`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    try:
        gltf = GltfFile.read(path)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot be read as glTF ({exc})") from exc
    gltf.check_files()
    try:
        loaded = trimesh.load(path, process=False, force="scene")
    except Exception as exc:  # trimesh raises many kinds
        raise ValueError(f"{path}: cannot be read as glTF ({exc})") from exc
    primitives = _primitives(gltf, loaded)
    ignored: dict[str, set[str]] = {}
    materials: dict[int | None, tuple[Material, str]] = {}
    meshes = []
    for node in loaded.graph.nodes_geometry:
        matrix, name = loaded.graph[node]
        geometry = loaded.geometry[name]
        if not isinstance(geometry, trimesh.Trimesh):
            continue
        primitive = primitives[name]
        data = from_trimesh(geometry, path)
        index = primitive.get("material")
        spec = gltf.doc["materials"][index] if index is not None else {}
        if data.uv is not None and "TANGENT" in primitive.get("attributes", {}) \
                and "normalTexture" in spec:
            tangents = gltf.float_accessor(primitive["attributes"]["TANGENT"], 4)
            if tangents is not None and len(tangents) == len(data.vertices):
                # glTF's TANGENT is along +u; u is clraster's s, so it stands as it is
                data = dataclasses.replace(data, tangents=tangents)
        if index not in materials:
            materials[index] = _material(spec, gltf, index, ignored)
        material, cull = materials[index]
        if material.textured and data.uv is None:
            ignored.setdefault("textures on primitives without TEXCOORD_0", set()).add(
                spec.get("name") or f"materials[{index}]")
            material = Material(base_color=material.base_color, emissive=material.emissive,
                                alpha_mode="blend" if material.alpha_mode == "blend"
                                else "opaque", opacity=material.opacity)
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


def _primitives(gltf: GltfFile, loaded: trimesh.Scene) -> dict[str, dict[str, Any]]:
    """The glTF primitive each of trimesh's geometries came from: trimesh makes one
    geometry per primitive, meshes and primitives in the file's order (checked here
    by their vertex counts)."""
    flat = [p for mesh in gltf.doc.get("meshes", []) for p in mesh.get("primitives", [])]
    names = list(loaded.geometry)
    counts_match = len(names) == len(flat) and all(
        not isinstance(loaded.geometry[n], trimesh.Trimesh)
        or len(loaded.geometry[n].vertices) == gltf.doc["accessors"][
            p["attributes"]["POSITION"]]["count"]
        for n, p in zip(names, flat))
    if not counts_match:
        raise ValueError(f"{gltf.path}: trimesh's {len(names)} geometries do not match the "
                         f"file's {len(flat)} primitives (a form of glTF this loader does "
                         "not follow)")
    return dict(zip(names, flat))


def _material(spec: dict[str, Any], gltf: GltfFile, index: int | None,
              ignored: dict[str, set[str]]) -> tuple[Material, str]:
    """A glTF material as a Material and its own cull mode."""
    name = spec.get("name") or ("default" if index is None else f"materials[{index}]")
    metal = spec.get("pbrMetallicRoughness", {})
    factor = np.asarray(metal.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), np.float64)
    options: dict[str, Any] = {"base_color": tuple(factor[:3])}
    try:
        info = metal.get("baseColorTexture")
        if info is not None:
            options.update(texture=gltf.texture(info, "srgb"),
                           filter=_filter(gltf, info), **_transform(info))
        normal = spec.get("normalTexture")
        if normal is not None:
            options.update(normal_texture=gltf.texture(normal, "linear"),
                           normal_scale=float(normal.get("scale", 1.0)))
        strength = spec.get("extensions", {}).get("KHR_materials_emissive_strength", {})
        emissive = np.asarray(spec.get("emissiveFactor", [0.0, 0.0, 0.0]), np.float64) * \
            float(strength.get("emissiveStrength", 1.0))
        options["emissive"] = tuple(emissive)
        emissive_info = spec.get("emissiveTexture")
        if emissive_info is not None and emissive.any():
            options["emissive_texture"] = gltf.texture(emissive_info, "srgb")
    except (FileNotFoundError, ValueError) as exc:
        message = str(exc)
        raise type(exc)(message if str(gltf.path) in message
                        else f"{gltf.path}: material '{name}': {message}") from None
    if "filter" not in options and (normal is not None or "emissive_texture" in options):
        options["filter"] = _filter(gltf, normal or emissive_info)
    mode = spec.get("alphaMode", "OPAQUE")
    if mode in ("MASK", "BLEND"):  # alpha = the factor's times the texture's (and COLOR_0's)
        options.update(alpha_mode=mode.lower(), opacity=min(max(float(factor[3]), 0.0), 1.0))
    if mode == "MASK":
        options["alpha_cutoff"] = min(max(float(spec.get("alphaCutoff", 0.5)), 0.0), 1.0)
    maps = [i for i in (info, normal, emissive_info) if i is not None]
    for feature, present in (
            ("metallic-roughness", any(k in metal for k in (
                "metallicFactor", "roughnessFactor", "metallicRoughnessTexture"))),
            ("occlusion maps", "occlusionTexture" in spec),
            ("texture coordinate sets other than TEXCOORD_0",
             any(i.get("texCoord", 0) != 0 for i in maps)),
            ("normal and emissive maps' own KHR_texture_transform (read at the base "
             "colour's coordinates)", any("KHR_texture_transform" in i.get("extensions", {})
                                          for i in (normal, emissive_info) if i)),
            *((f"extension {e}", True) for e in spec.get("extensions", {})
              if e not in HONOURED_EXTENSIONS)):
        if present:
            ignored.setdefault(feature, set()).add(name)
    try:
        return Material(**options), "none" if spec.get("doubleSided", False) else "back"
    except ValueError as exc:
        raise ValueError(f"{gltf.path}: material '{name}': {exc}") from exc


def _filter(gltf: GltfFile, info: dict[str, Any]) -> str:
    """The clraster filter of a textureInfo's sampler."""
    sampler = gltf.sampler(info)
    minify = MIN_FILTERS.get(sampler.get("minFilter"), "trilinear")
    if minify == "nearest" and sampler.get("magFilter") == 9729:
        minify = "bilinear"
    return minify


def _transform(info: dict[str, Any]) -> dict[str, Any]:
    """A textureInfo's KHR_texture_transform as Material's uv fields."""
    transform = info.get("extensions", {}).get("KHR_texture_transform")
    if not transform:
        return {}
    return {"uv_offset": tuple(transform.get("offset", (0.0, 0.0))),
            "uv_rotation": float(np.degrees(transform.get("rotation", 0.0))),
            "uv_scale": tuple(transform.get("scale", (1.0, 1.0)))}
