"""glTF files made in the tests, byte by byte as the specification lays them out, so
that no downloaded asset is needed and every case (a missing file, a palette image, a
TANGENT attribute) is exactly the one a test names."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np


class GltfBuilder:
    """Meshes, materials, textures and images into one glTF document and its binary
    buffer; `write` makes a .glb (one file) or a .gltf with its .bin beside it."""

    def __init__(self) -> None:
        self.doc: dict[str, Any] = {"asset": {"version": "2.0"}, "scene": 0,
                                    "scenes": [{"nodes": []}], "nodes": [], "meshes": [],
                                    "accessors": [], "bufferViews": []}
        self.blob = bytearray()

    def _view(self, data: bytes) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob),
                                        "byteLength": len(data)})
        self.blob += data
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array: np.ndarray) -> int:
        array = np.asarray(array)
        if array.dtype.kind in "iu":  # indices
            data, component, kind = array.astype("<u4").reshape(-1), 5125, "SCALAR"
        else:
            data = array.astype("<f4")
            component = 5126
            kind = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}[data.shape[1]]
        acc = {"bufferView": self._view(data.tobytes()), "componentType": component,
               "count": len(data), "type": kind}
        if kind == "VEC3" and data.shape[0]:
            acc.update(min=data.min(axis=0).tolist(), max=data.max(axis=0).tolist())
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def image(self, data: bytes | None = None, mime: str = "image/png",
              uri: str | None = None) -> int:
        """An image held in the buffer, or (`uri`) a file beside the glTF."""
        item = {"uri": uri} if uri else {"bufferView": self._view(data), "mimeType": mime}
        self.doc.setdefault("images", []).append(item)
        return len(self.doc["images"]) - 1

    def texture(self, image: int, sampler: dict[str, int] | None = None) -> int:
        texture: dict[str, int] = {"source": image}
        if sampler is not None:
            self.doc.setdefault("samplers", []).append(sampler)
            texture["sampler"] = len(self.doc["samplers"]) - 1
        self.doc.setdefault("textures", []).append(texture)
        return len(self.doc["textures"]) - 1

    def material(self, **spec: Any) -> int:
        self.doc.setdefault("materials", []).append(spec)
        return len(self.doc["materials"]) - 1

    def primitive(self, vertices: np.ndarray, faces: np.ndarray, *,
                  uv: np.ndarray | None = None, normals: np.ndarray | None = None,
                  tangents: np.ndarray | None = None, colors: np.ndarray | None = None,
                  material: int | None = None) -> dict[str, Any]:
        """A primitive for `mesh`; `uv` in glTF's own convention (v down from the
        image's top row); `colors` COLOR_0 (float RGB or RGBA)."""
        attributes = {"POSITION": self.accessor(vertices)}
        for key, value in (("TEXCOORD_0", uv), ("NORMAL", normals), ("TANGENT", tangents),
                           ("COLOR_0", colors)):
            if value is not None:
                attributes[key] = self.accessor(value)
        primitive: dict[str, Any] = {"attributes": attributes,
                                     "indices": self.accessor(np.asarray(faces, np.uint32))}
        if material is not None:
            primitive["material"] = material
        return primitive

    def mesh(self, *primitives: dict[str, Any], name: str | None = None) -> int:
        """A mesh of these primitives and a node showing it."""
        mesh: dict[str, Any] = {"primitives": list(primitives)}
        if name:
            mesh["name"] = name
        self.doc["meshes"].append(mesh)
        self.doc["nodes"].append({"mesh": len(self.doc["meshes"]) - 1})
        self.doc["scenes"][0]["nodes"].append(len(self.doc["nodes"]) - 1)
        return len(self.doc["meshes"]) - 1

    def write(self, path: Path) -> Path:
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        doc = json.loads(json.dumps(self.doc))
        if path.suffix == ".glb":
            doc["buffers"] = [{"byteLength": len(blob)}]
            text = json.dumps(doc).encode()
            text += b" " * (-len(text) % 4)
            body = struct.pack("<I4s", len(text), b"JSON") + text + \
                struct.pack("<I4s", len(blob), b"BIN\0") + blob
            path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
        else:
            (path.parent / f"{path.stem}.bin").write_bytes(blob)
            doc["buffers"] = [{"byteLength": len(blob), "uri": f"{path.stem}.bin"}]
            path.write_text(json.dumps(doc))
        return path


# A unit quad in the xy plane facing +z, its texture upright seen from +z: glTF's uv
# (0, 0) is the image's top-left corner.
QUAD_VERTICES = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64)
QUAD_FACES = np.array([[0, 1, 2], [0, 2, 3]])
QUAD_UV = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float64)
