"""Scene files: a TOML document read into the scene model, errors naming file and key."""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from .. import validate
from .mapping import PROJECTIONS, Mapping
from .meshes import PRIMITIVES, load_mesh
from .model import Camera, Light, Material, Mesh, Scene
from .textures import PATTERNS, Texture


def _transform(table: dict[str, Any], where: str) -> np.ndarray:
    """scale (number or 3), rotate ([axis x, y, z, degrees], or a list of them), translate."""
    _check_keys(table, {"scale", "rotate", "translate"}, where)
    matrix = np.eye(4)
    if "scale" in table:
        s = table["scale"]
        scale = validate.vector(f"{where}.scale", [s] * 3 if isinstance(s, int | float) else s, 3)
        matrix = np.diag([*scale, 1.0]) @ matrix
    if "rotate" in table:
        rotations = table["rotate"]
        if rotations and not isinstance(rotations[0], list):
            rotations = [rotations]
        for r in rotations:
            axis_angle = validate.vector(f"{where}.rotate", r, 4)
            rotation = np.eye(4)
            rotation[:3, :3] = _rotation(np.array(axis_angle[:3]), np.radians(axis_angle[3]),
                                         where)
            matrix = rotation @ matrix
    if "translate" in table:
        matrix[:3, 3] += validate.vector(f"{where}.translate", table["translate"], 3)
    return matrix


def _rotation(axis: np.ndarray, angle: float, where: str) -> np.ndarray:
    norm = np.linalg.norm(axis)
    if norm == 0:
        raise ValueError(f"{where}.rotate: the axis must not be zero")
    x, y, z = axis / norm
    c, s = np.cos(angle), np.sin(angle)
    return np.array([
        [c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
        [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
        [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)],
    ])


def _check_keys(table: object, allowed: set[str], where: str) -> None:
    if not isinstance(table, dict):
        raise ValueError(f"{where}: expected a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key '{unknown[0]}' "
                         f"(allowed: {', '.join(sorted(allowed))})")


def _build(cls, table: dict[str, Any], where: str, rename: dict[str, str] | None = None):
    """A dataclass from a TOML table whose keys are its field names."""
    rename = rename or {}
    allowed = {f.name for f in fields(cls)} | set(rename)
    _check_keys(table, allowed, where)
    kwargs = {rename.get(k, k): v for k, v in table.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def _texture(tex: dict[str, Any], where: str, base: Path) -> Texture:
    """A texture table: a `file`, or a procedural `pattern` with its `params`."""
    _check_keys(tex, {"file", "pattern", "params", "wrap", "mip_filter", "colorspace"}, where)
    if ("file" in tex) == ("pattern" in tex):
        raise ValueError(f"{where}: give exactly one of 'file' or 'pattern'")
    options = {"wrap": tex.get("wrap", "repeat"), "mip_filter": tex.get("mip_filter", "box")}
    try:
        if "file" in tex:
            if "params" in tex:
                raise ValueError("'params' goes with 'pattern', not 'file'")
            path = (base / tex["file"]).resolve()
            if not path.is_file():
                raise FileNotFoundError(f"{where}.file: texture file not found: {path}")
            return Texture.from_file(path, colorspace=tex.get("colorspace"), **options)
        kind = validate.choice("pattern", tex["pattern"], PATTERNS)
        image = PATTERNS[kind](**tex.get("params", {}))
        return Texture(image, colorspace=tex.get("colorspace", "linear"), **options)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def _material(table: dict[str, Any], where: str, base: Path) -> Material:
    """A material table; `texture` and `mapping` are sub-tables."""
    _check_keys(table, {f.name for f in fields(Material)}, where)
    table = dict(table)
    if "texture" in table:
        table["texture"] = _texture(table["texture"], f"{where}.texture", base)
    if "mapping" in table:
        mapping = dict(table["mapping"]) if isinstance(table["mapping"], dict) else table["mapping"]
        _check_keys(mapping, {f.name for f in fields(Mapping)} | {"projection"},
                    f"{where}.mapping")
        if "projection" in mapping:
            kind = validate.choice(f"{where}.mapping.projection", mapping.pop("projection"),
                                   PROJECTIONS)
            if "surface" in mapping or "ray" in mapping:
                raise ValueError(f"{where}.mapping: 'projection' replaces 'surface' and 'ray'")
            mapping["surface"], mapping["ray"] = PROJECTIONS[kind], "surface_normal"
        table["mapping"] = _build(Mapping, mapping, f"{where}.mapping")
    try:
        return Material(**table)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def load_scene(path: str | Path) -> Scene:
    """A scene from a TOML file; relative mesh paths are relative to the file.

    Unknown keys, wrong types and missing files are errors naming the key or path.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scene file not found: {path}")
    try:
        doc = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from exc
    _check_keys(doc, {"camera", "lights", "meshes", "background"}, str(path))

    camera = _build(Camera, doc.get("camera", {}), f"{path}: camera")
    lights = tuple(_build(Light, t, f"{path}: lights[{i}]", {"type": "kind"})
                   for i, t in enumerate(doc.get("lights", [])))
    meshes = []
    for i, table in enumerate(doc.get("meshes", [])):
        where = f"{path}: meshes[{i}]"
        _check_keys(table, {"file", "primitive", "params", "transform", "material",
                            "normal_weighting", "crease_angle", "name"}, where)
        if ("file" in table) == ("primitive" in table):
            raise ValueError(f"{where}: give exactly one of 'file' or 'primitive'")
        if "file" in table:
            mesh_path = (path.parent / table["file"]).resolve()
            if not mesh_path.is_file():
                raise FileNotFoundError(f"{where}.file: mesh file not found: {mesh_path}")
            data = load_mesh(mesh_path)
            if "params" in table:
                raise ValueError(f"{where}: 'params' goes with 'primitive', not 'file'")
        else:
            kind = validate.choice(f"{where}.primitive", table["primitive"], PRIMITIVES)
            try:
                data = PRIMITIVES[kind](**table.get("params", {}))
            except TypeError as exc:
                raise ValueError(f"{where}.params: {exc}") from exc
        transform = (_transform(table["transform"], f"{where}.transform")
                     if "transform" in table else np.eye(4))
        material = _material(table.get("material", {}), f"{where}.material", path.parent)
        try:
            meshes.append(Mesh(data, material,
                               normal_weighting=table.get("normal_weighting", "area"),
                               crease_angle=table.get("crease_angle"),
                               name=table.get("name", f"mesh{i}"), transform=transform))
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from exc
    kwargs: dict[str, Any] = {"meshes": tuple(meshes), "camera": camera}
    if "lights" in doc:
        kwargs["lights"] = lights
    if "background" in doc:
        kwargs["background"] = doc["background"]
    try:
        return Scene(**kwargs)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
