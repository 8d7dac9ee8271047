"""Scene files: a TOML document read into the scene model.

Every error names the file and the key path as written in it (`meshes[0].material.
base_color`), what was given and what is allowed. Value types are checked here,
before any model is built, against the type hints of the model's classes and of the
primitive and pattern functions, so the file's grammar is the model's own.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import tomllib
import types
import typing
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from .. import validate
from .gltf import load_gltf
from .mapping import PROJECTIONS, Mapping
from .meshes import PRIMITIVES, load_mesh
from .model import Camera, Light, Material, Mesh, Scene
from .textures import PATTERNS, Texture

Vec3 = tuple[float, float, float]
# Keys that are not fields of a model class: their TOML types.
DOCUMENT_KEYS = {"camera": dict, "lights": list[dict], "meshes": list[dict],
                 "background": tuple[float, float, float, float]}
MESH_KEYS = {"file": str, "primitive": str, "params": dict, "transform": dict,
             "material": dict, "normal_weighting": str, "crease_angle": float | None,
             "name": str, "cull": str}
TRANSFORM_KEYS = {"scale": float | Vec3,
                  "rotate": tuple[float, float, float, float]
                  | list[tuple[float, float, float, float]],
                  "translate": Vec3}
Vec4 = tuple[float, float, float, float]
INTRINSICS_KEYS = {"K": tuple[Vec3, Vec3, Vec3], "width": int, "height": int}
TEXTURE_KEYS = {"file": str, "pattern": str, "params": dict, "wrap": str | tuple[str, str],
                "mip_filter": str, "colorspace": str}


def _noun(hint: Any, plural: bool = False) -> str | None:
    """What a type hint asks for, in TOML's words; None for hints checked elsewhere."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        nouns = [_noun(a, plural) for a in args]
        return None if None in nouns else " or ".join(nouns)  # type: ignore[arg-type]
    if origin is tuple and Ellipsis not in args:
        inner = _noun(args[0], True) if len(set(args)) == 1 else None
        if inner is None:
            return None
        return f"arrays of {len(args)} {inner}" if plural else f"an array of {len(args)} {inner}"
    if origin is list:
        inner = _noun(args[0], True)
        return None if inner is None else ("arrays of " if plural else "an array of ") + inner
    names = {bool: ("true or false", "booleans"), int: ("an integer", "integers"),
             float: ("a number", "numbers"), str: ("a string", "strings"),
             dict: ("a table", "tables")}
    return names[hint][plural] if hint in names else None


def _matches(value: object, hint: Any) -> bool:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        return any(_matches(value, a) for a in args if a is not type(None))
    if origin is tuple:
        return isinstance(value, list) and len(value) == len(args) and all(
            _matches(v, a) for v, a in zip(value, args))
    if origin is list:
        return isinstance(value, list) and all(_matches(v, args[0]) for v in value)
    if hint is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint) if hint in (bool, str, dict) else True


def _shown(value: object) -> str:
    """A value as the file wrote it, with its TOML type."""
    kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)
    try:
        text = json.dumps(value, ensure_ascii=False, default=str)
    except ValueError:  # nan and inf inside a structure
        text = repr(value)
    text = {"NaN": "nan", "Infinity": "inf", "-Infinity": "-inf"}.get(text, text)
    return f"{text if len(text) <= 60 else text[:57] + '...'} ({kind})"


def check_table(table: object, hints: dict[str, Any], where: str) -> dict[str, Any]:
    """`table` as a dict whose keys are among `hints` and whose values have their types."""
    if not isinstance(table, dict):
        raise ValueError(f"{where}: expected a table, got {_shown(table)}")
    unknown = sorted(set(table) - set(hints))
    if unknown:
        raise ValueError(f"{where}: unknown key '{unknown[0]}' "
                         f"(allowed: {', '.join(sorted(hints))})")
    for key, value in table.items():
        hint, name = hints[key], _join(where, key)
        if typing.get_origin(hint) is list and isinstance(value, list):
            # an array of the wrong things: name the first wrong item, `lights[1]`
            hint, name, value = next(((typing.get_args(hint)[0], f"{name}[{i}]", item)
                                      for i, item in enumerate(value)
                                      if not _matches(item, typing.get_args(hint)[0])),
                                     (hint, name, value))
        noun = _noun(hint)
        if noun is not None and not _matches(value, hint):
            raise ValueError(f"{name}: expected {noun}, got {_shown(value)}")
    return table


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _relocated(exc: Exception, where: str, owner: str, keys: dict[str, str]) -> ValueError:
    """A model error named by the file's key path: the model says `material.shininess:
    ...`, the file reader `meshes[0].material.shininess: ...`. `keys` maps the model's
    field names to the file's keys."""
    head, sep, rest = str(exc).partition(": ")
    field_name = head.removeprefix(f"{owner}.")
    if sep and field_name.split("[")[0] in keys:
        name, _, index = field_name.partition("[")
        return ValueError(f"{_join(where, keys[name])}{'[' + index if index else ''}: {rest}")
    message = rest if sep and head == owner else str(exc)
    return ValueError(f"{where}: {message}" if where else message)


def _hints(target: type | Callable[..., Any]) -> dict[str, Any]:
    """The type hints of a dataclass's fields or of a function's parameters."""
    hints = typing.get_type_hints(target)
    names = ([f.name for f in fields(target)] if inspect.isclass(target)  # type: ignore[arg-type]
             else list(inspect.signature(target).parameters))
    return {n: hints.get(n, object) for n in names}


def _call(target: Callable[..., Any], table: dict[str, Any], where: str, owner: str = "",
          rename: dict[str, str] | None = None, hints: dict[str, Any] | None = None) -> Any:
    """`target(**table)` with the table's keys and types checked and its errors located.

    rename maps file keys to the target's parameter names (`type` -> `kind`)."""
    rename = rename or {}
    back = {v: k for k, v in rename.items()}
    hints = hints if hints is not None else _hints(target)
    file_hints = {back.get(k, k): h for k, h in hints.items()}
    check_table(table, file_hints, where)
    try:
        return target(**{rename.get(k, k): v for k, v in table.items()})
    except (TypeError, ValueError) as exc:
        raise _relocated(exc, where, owner, {k: back.get(k, k) for k in hints}) from exc


def _transform(table: dict[str, Any], where: str) -> np.ndarray:
    """scale (number or 3), rotate ([axis x, y, z, degrees], or a list of them), translate."""
    check_table(table, TRANSFORM_KEYS, where)
    matrix = np.eye(4)
    if "scale" in table:
        s = table["scale"]
        scale = np.array([s] * 3 if isinstance(s, int | float) else s, dtype=np.float64)
        if not (np.isfinite(scale).all() and scale.all()):
            raise ValueError(f"{where}.scale: every factor must be finite and non-zero "
                             f"(a zero flattens the mesh), got {_shown(s)}")
        matrix = np.diag([*scale, 1.0]) @ matrix
    if "rotate" in table:
        rotations = table["rotate"]
        for r in rotations if rotations and isinstance(rotations[0], list) else [rotations]:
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


def _texture(table: dict[str, Any], where: str, base: Path,
             file_colorspace: str | None = None) -> Texture:
    """A texture table: a `file`, or a procedural `pattern` with its `params`.
    `file_colorspace`: a file's colour space unless the table names one (None: by its
    type, Texture.from_file)."""
    check_table(table, TEXTURE_KEYS, where)
    if ("file" in table) == ("pattern" in table):
        raise ValueError(f"{where}: give exactly one of 'file' or 'pattern'")
    if "file" in table and "params" in table:
        raise ValueError(f"{where}: 'params' goes with 'pattern', not 'file'")
    options = {k: table[k] for k in ("wrap", "mip_filter") if k in table}
    if "file" in table:
        path = (base / table["file"]).resolve()
        if not path.is_file():
            raise FileNotFoundError(f"{where}.file: texture file not found: {path}")
        load = Texture.from_file
        source: object = path
        if "colorspace" in table or file_colorspace:
            options["colorspace"] = table.get("colorspace", file_colorspace)
    else:
        kind = validate.choice(f"{where}.pattern", table["pattern"], PATTERNS)
        source = _call(PATTERNS[kind], table.get("params", {}), f"{where}.params")
        load = Texture
        options["colorspace"] = table.get("colorspace", "linear")
    try:
        return load(source, **options)
    except (TypeError, ValueError) as exc:
        raise _relocated(exc, where, "texture", {k: k for k in TEXTURE_KEYS}) from exc


def _material(table: dict[str, Any], where: str, base: Path) -> Material:
    """A material table; `texture` and `mapping` are sub-tables."""
    hints = _hints(Material) | {"texture": dict, "mapping": dict, "normal_texture": dict,
                                "emissive_texture": dict}
    table = dict(check_table(table, hints, where))
    for name in ("texture", "normal_texture", "emissive_texture"):
        if name in table:
            # a normal map holds vectors, not colours: its file is linear unless told
            table[name] = _texture(table[name], f"{where}.{name}", base,
                                   "linear" if name == "normal_texture" else None)
    if "mapping" in table:
        table["mapping"] = _mapping(table["mapping"], f"{where}.mapping")
    return _call(Material, table, where, "material", hints=_hints(Material))


def _mapping(table: dict[str, Any], where: str) -> Mapping:
    """A mapping table: `surface` and `ray`, or a plain `projection` in their place."""
    table = dict(check_table(table, _hints(Mapping) | {"projection": str}, where))
    if "projection" in table:
        kind = validate.choice(f"{where}.projection", table.pop("projection"), PROJECTIONS)
        if "surface" in table or "ray" in table:
            raise ValueError(f"{where}: 'projection' replaces 'surface' and 'ray'")
        table["surface"], table["ray"] = PROJECTIONS[kind], "surface_normal"
    return _call(Mapping, table, where, "mapping")


def _mesh(table: dict[str, Any], index: int, base: Path) -> tuple[Mesh, ...]:
    """A mesh table: a `file` or a `primitive` with its `params`, placed and dressed. A
    glTF file without a `material` table brings its own materials: one Mesh per
    primitive (scene/gltf.py)."""
    where = f"meshes[{index}]"
    check_table(table, MESH_KEYS, where)
    if ("file" in table) == ("primitive" in table):
        raise ValueError(f"{where}: give exactly one of 'file' or 'primitive'")
    if "file" in table:
        if "params" in table:
            raise ValueError(f"{where}: 'params' goes with 'primitive', not 'file'")
        mesh_path = (base / table["file"]).resolve()
        if not mesh_path.is_file():
            raise FileNotFoundError(f"{where}.file: mesh file not found: {mesh_path}")
        if mesh_path.suffix.lower() in (".glb", ".gltf") and "material" not in table:
            return _gltf_meshes(table, mesh_path, where)
        data = load_mesh(mesh_path)
    else:
        kind = validate.choice(f"{where}.primitive", table["primitive"], PRIMITIVES)
        data = _call(PRIMITIVES[kind], table.get("params", {}), f"{where}.params")
    options = {k: table[k] for k in ("normal_weighting", "crease_angle", "name", "cull")
               if k in table}
    options.setdefault("name", f"mesh{index}")
    if "transform" in table:
        options["transform"] = _transform(table["transform"], f"{where}.transform")
    material = _material(table.get("material", {}), f"{where}.material", base)
    try:
        return (Mesh(data, material, **options),)
    except ValueError as exc:
        raise _relocated(exc, where, "mesh", {k: k for k in MESH_KEYS}) from exc


def _gltf_meshes(table: dict[str, Any], path: Path, where: str) -> tuple[Mesh, ...]:
    """A glTF file's primitives with their own materials, the table's transform and
    options applied to each."""
    placement = _transform(table["transform"], f"{where}.transform") \
        if "transform" in table else np.eye(4)
    options = {k: table[k] for k in ("normal_weighting", "crease_angle", "cull") if k in table}
    try:
        return tuple(dataclasses.replace(
            mesh, transform=placement @ mesh.transform,
            name=f"{table.get('name', mesh.name)}[{i}]", **options)
            for i, mesh in enumerate(load_gltf(path)))
    except ValueError as exc:
        raise _relocated(exc, where, "mesh", {k: k for k in MESH_KEYS}) from exc


def camera_from_table(table: object, where: str = "camera") -> Camera:
    """A camera table (as in scene files, at key path `where`): look-at and a field of
    view, or OpenCV's `intrinsics` (K and the image size it is for) with an optional
    `world_to_camera` 4x4."""
    hints = {k: h for k, h in _hints(Camera).items()
             if k not in ("intrinsics", "intrinsics_size")}
    hints |= {"intrinsics": dict, "world_to_camera": tuple[Vec4, Vec4, Vec4, Vec4]}
    table = dict(check_table(table, hints, where))
    if "world_to_camera" in table and "intrinsics" not in table:
        raise ValueError(f"{where}.world_to_camera: goes with 'intrinsics'")
    if "intrinsics" not in table:
        return _call(Camera, table, where, "camera")
    both = sorted(set(table) & {"eye", "target", "up", "fov_y", "projection", "ortho_height"})
    if both:
        raise ValueError(f"{where}: '{both[0]}' does not go with 'intrinsics' (the intrinsics "
                         "and world_to_camera place and shape the view)")
    intrinsics = check_table(table["intrinsics"], INTRINSICS_KEYS, f"{where}.intrinsics")
    missing = sorted(set(INTRINSICS_KEYS) - set(intrinsics))
    if missing:
        raise ValueError(f"{where}.intrinsics: missing '{missing[0]}' (give K, width, height)")
    options = {k: table[k] for k in ("near", "far") if k in table}
    try:
        return Camera.from_intrinsics(
            intrinsics["K"], resolution=(intrinsics["height"], intrinsics["width"]),
            world_to_camera=table.get("world_to_camera"), **options)
    except (TypeError, ValueError) as exc:
        raise _relocated(exc, where, "camera", {"K": "intrinsics.K", "near": "near",
                                                "far": "far",
                                                "world_to_camera": "world_to_camera",
                                                "resolution": "intrinsics"}) from exc


def scene_files(path: str | Path) -> list[Path]:
    """A scene file and every file it names (meshes, textures): what decides its
    pictures besides the render options."""
    path = Path(path)
    found = [path]

    def walk(node: object) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "file" and isinstance(v, str):
                    found.append((path.parent / v).resolve())
                else:
                    walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
    walk(tomllib.loads(path.read_text()))
    return found


def _scene(doc: dict[str, Any], base: Path) -> Scene:
    check_table(doc, DOCUMENT_KEYS, "")
    kwargs: dict[str, Any] = {
        "camera": camera_from_table(doc.get("camera", {})),
        "meshes": tuple(m for i, t in enumerate(doc.get("meshes", []))
                        for m in _mesh(t, i, base))}
    if "lights" in doc:
        kwargs["lights"] = tuple(_call(Light, t, f"lights[{i}]", "light", {"type": "kind"})
                                 for i, t in enumerate(doc["lights"]))
    if "background" in doc:
        kwargs["background"] = doc["background"]
    try:
        return Scene(**kwargs)
    except ValueError as exc:
        raise _relocated(exc, "", "scene", {"background": "background"}) from exc


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """A TOML file's document; a missing file or bad TOML is an error naming the file."""
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from exc


def load_scene(path: str | Path) -> Scene:
    """A scene from a TOML file; relative mesh and texture paths are relative to the file.

    Unknown keys, wrong types, bad values and missing files are errors that name the
    file, the key path (`meshes[0].material.base_color`), the value and what is allowed.
    """
    path = Path(path)
    doc = read_toml(path, "scene file")
    try:
        return _scene(doc, path.parent)
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{path}: {exc}") from exc
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from exc
