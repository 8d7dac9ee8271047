"""Scene description: meshes with materials, lights and a camera; from Python or TOML."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from . import geometry, validate
from .mapping import PROJECTIONS, Mapping
from .meshes import PRIMITIVES, MeshData, load_mesh
from .textures import FILTERS, PATTERNS, Texture


def _vec(name: str, value: object, n: int) -> tuple[float, ...]:
    arr = validate.float_array(name, value, (n,), dtype=np.float64)
    return tuple(float(v) for v in arr)


def _nonneg(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value) \
            or value < 0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Material:
    """Phong material: colour = albedo * (ambient + sum over lights of
    light * diffuse * max(N.L, 0)) + sum over lights of light * specular * s ** shininess,
    with albedo = base_color times the texture's colour where there is a texture.

    texture: a Texture, or None. mapping: where its coordinates come from (a
    Mapping), or None for the mesh's own UVs. filter: the texture lookup (one of
    textures.FILTERS); max_aniso: the most probes of "aniso" (1 to 64); lod_bias:
    added to the level of detail.
    """

    base_color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    ambient: float = 0.1
    diffuse: float = 0.8
    specular: float = 0.3
    shininess: float = 32.0
    texture: Texture | None = None
    mapping: Mapping | None = None
    filter: str = "trilinear"
    max_aniso: float = 16.0
    lod_bias: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "base_color", _vec("material.base_color", self.base_color, 3))
        for name in ("ambient", "diffuse", "specular", "shininess"):
            object.__setattr__(self, name, _nonneg(f"material.{name}", getattr(self, name)))
        if self.texture is not None and not isinstance(self.texture, Texture):
            raise TypeError(f"material.texture: expected a clraster.Texture, "
                            f"got {type(self.texture).__name__}")
        if self.mapping is not None and not isinstance(self.mapping, Mapping):
            raise TypeError(f"material.mapping: expected a clraster.Mapping, "
                            f"got {type(self.mapping).__name__}")
        validate.choice("material.filter", self.filter, FILTERS)
        aniso = _nonneg("material.max_aniso", self.max_aniso)
        if not 1 <= aniso <= 64:
            raise ValueError(f"material.max_aniso: {aniso} must be from 1 to 64")
        object.__setattr__(self, "max_aniso", aniso)
        bias = self.lod_bias
        if isinstance(bias, bool) or not isinstance(bias, int | float) or not np.isfinite(bias):
            raise ValueError(f"material.lod_bias: expected a finite number, got {bias!r}")
        object.__setattr__(self, "lod_bias", float(bias))


LIGHT_KINDS = ("point", "directional")


@dataclass(frozen=True)
class Light:
    """A point light at `position`, or a directional light shining along `direction`.

    Its radiance is color * intensity, with no fall-off over distance.
    """

    kind: str = "directional"
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0

    def __post_init__(self) -> None:
        validate.choice("light.kind", self.kind, LIGHT_KINDS)
        object.__setattr__(self, "position", _vec("light.position", self.position, 3))
        direction = _vec("light.direction", self.direction, 3)
        if not any(direction):
            raise ValueError("light.direction: must not be the zero vector")
        object.__setattr__(self, "direction", direction)
        object.__setattr__(self, "color", _vec("light.color", self.color, 3))
        object.__setattr__(self, "intensity", _nonneg("light.intensity", self.intensity))


@dataclass(frozen=True)
class Camera:
    """A perspective camera: look-at, vertical field of view in degrees, near and far."""

    eye: tuple[float, float, float] = (0.0, 0.0, 5.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_y: float = 45.0
    near: float = 0.1
    far: float = 100.0

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            object.__setattr__(self, name, _vec(f"camera.{name}", getattr(self, name), 3))
        if not 0 < float(self.fov_y) < 180:
            raise ValueError(f"camera.fov_y: {self.fov_y!r} must lie strictly between 0 and 180")
        if not 0 < float(self.near) < float(self.far) or not np.isfinite(self.far):
            raise ValueError(f"camera: need 0 < near < far (finite), got near={self.near!r}, "
                             f"far={self.far!r}")
        geometry.look_at(self.eye, self.target, self.up)  # raises on a degenerate frame

    def view_proj(self, aspect: float) -> np.ndarray:
        """World to clip space (4, 4) for an image of width / height = aspect."""
        return (geometry.perspective(self.fov_y, aspect, self.near, self.far)
                @ geometry.look_at(self.eye, self.target, self.up))


@dataclass(frozen=True)
class Mesh:
    """A mesh placed in the world by `transform` (4x4 affine, object to world), with
    its material and how its normals are made. Mappings work in object space."""

    data: MeshData
    material: Material = field(default_factory=Material)
    normal_weighting: str = "area"
    crease_angle: float | None = None
    name: str = ""
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        validate.choice("normal_weighting", self.normal_weighting, geometry.WEIGHTINGS)
        matrix = validate.float_array("mesh.transform", self.transform, (4, 4), dtype=np.float64)
        if not np.allclose(matrix[3], [0, 0, 0, 1]) or abs(np.linalg.det(matrix[:3, :3])) < 1e-300:
            raise ValueError("mesh.transform: must be an invertible affine matrix "
                             "(last row 0, 0, 0, 1)")
        object.__setattr__(self, "transform", matrix)
        material = self.material
        if material.texture is not None and material.mapping is None and self.data.uv is None:
            raise ValueError(f"mesh '{self.name}': its material has a texture but the mesh has "
                             "no texture coordinates; give the material a mapping")

    def normals(self) -> geometry.VertexNormals:
        """The file's normals if it had usable ones, else averaged ones.

        File normals are used only when every one is finite and non-zero and no crease
        angle is asked for; otherwise all are recomputed from the faces. Memoized on
        the MeshData, so copies of a Mesh (other materials, say) share them.
        """
        cache = self.data.__dict__.setdefault("_normals", {})
        key = (self.normal_weighting, self.crease_angle)
        cached = cache.get(key)
        if cached is None:
            file_normals = self.data.normals
            usable = file_normals is not None and self.crease_angle is None
            if usable:
                unit, ok = geometry.unit_vectors(np.nan_to_num(file_normals, nan=0.0))
                usable = bool(ok.all())
            if usable:
                cached = geometry.VertexNormals(
                    unit, self.data.faces, np.arange(len(unit), dtype=np.int32))
            else:
                cached = geometry.vertex_normals(self.data.vertices, self.data.faces,
                                                 self.normal_weighting, self.crease_angle)
            cache[key] = cached
        return cached


@dataclass(frozen=True)
class Scene:
    meshes: tuple[Mesh, ...]
    camera: Camera = field(default_factory=Camera)
    lights: tuple[Light, ...] = (Light(direction=(-0.4, -0.5, -1.0)),)
    background: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "meshes", tuple(self.meshes))
        object.__setattr__(self, "lights", tuple(self.lights))
        for m in self.meshes:
            if not isinstance(m, Mesh):
                raise TypeError(f"scene.meshes: expected Mesh objects, got {type(m).__name__}")
        object.__setattr__(self, "background", _vec("scene.background", self.background, 4))


# ---------------------------------------------------------------------------
# TOML scenes

def _transform(table: dict[str, Any], where: str) -> np.ndarray:
    """scale (number or 3), rotate ([axis x, y, z, degrees], or a list of them), translate."""
    _check_keys(table, {"scale", "rotate", "translate"}, where)
    matrix = np.eye(4)
    if "scale" in table:
        s = table["scale"]
        scale = _vec(f"{where}.scale", [s] * 3 if isinstance(s, int | float) else s, 3)
        matrix = np.diag([*scale, 1.0]) @ matrix
    if "rotate" in table:
        rotations = table["rotate"]
        if rotations and not isinstance(rotations[0], list):
            rotations = [rotations]
        for r in rotations:
            axis_angle = _vec(f"{where}.rotate", r, 4)
            rotation = np.eye(4)
            rotation[:3, :3] = _rotation(np.array(axis_angle[:3]), np.radians(axis_angle[3]),
                                         where)
            matrix = rotation @ matrix
    if "translate" in table:
        matrix[:3, 3] += _vec(f"{where}.translate", table["translate"], 3)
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
