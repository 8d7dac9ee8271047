"""A scene flattened into the arrays one frame needs, and the variant key it needs.

Only what the key asks for is made: no normals for plain flat shading, no texture
coordinates or texture tables without a texture, no object-space copies without a
per-pixel mapping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geometry
from .mapping import device_rows, vertex_uv
from .scene import Mesh, Scene
from .textures import FILTERS, Texture, TextureAtlas, pack
from .variant import VariantKey


def variant_for(scene: Scene, *, shading: str, interpolation: str, specular_model: str,
                cull: str, tile_size: int, spp: int, filter: str | None = None) -> VariantKey:
    """The kernel variant for this scene and these options (`filter` overrides every
    textured material's filter)."""
    lights = scene.lights
    specular_used = any(m.material.specular > 0 for m in scene.meshes) and any(
        light.intensity > 0 for light in lights)
    textured = [m.material for m in scene.meshes if m.material.texture is not None]
    pixel_maps = sorted({(m.mapping.surface, m.mapping.ray) for m in textured
                         if m.mapping is not None and m.mapping.per_pixel})
    return VariantKey(
        shading=shading, interpolation=interpolation,
        specular=specular_model if specular_used else "none",
        point_lights=sum(light.kind == "point" for light in lights),
        directional_lights=sum(light.kind == "directional" for light in lights),
        lit_sides={"none": 3, "back": 1, "front": 2}[cull],
        tile_size=tile_size, spp=spp,
        filters=tuple(sorted({filter or m.filter for m in textured}, key=FILTERS.index)),
        vertex_uv=any(m.mapping is None or not m.mapping.per_pixel for m in textured),
        pixel_mappings=tuple(pixel_maps))


def light_rows(scene: Scene) -> np.ndarray:
    """Two float4 per light, point lights first (kernels/lighting.h)."""
    rows = []
    for kind in ("point", "directional"):
        for light in scene.lights:
            if light.kind != kind:
                continue
            if kind == "point":
                vec = np.asarray(light.position)
            else:
                vec = -np.asarray(light.direction) / np.linalg.norm(light.direction)
            rows.append([*vec, 0.0])
            rows.append([*(np.asarray(light.color) * light.intensity), 0.0])
    return np.array(rows or [[0.0] * 4], np.float32)


@dataclass(frozen=True)
class FrameArrays:
    """The scene's meshes joined into one set of arrays for one frame.

    positions: (N, 3) float64 world space. normals: (N, 3) float64 unit world-space
        normals, or None when the variant needs none.
    faces: (M, 3) int32, counter-clockwise outward in world space.
    face_material, vertex_material: (M,), (N,) int32 indices into materials (one
        material per mesh, in mesh order).
    materials: (K, 8) float32 rows base rgb, ambient, diffuse, specular, shininess, 0.
    Texturing (None without a texture):
    uv: (N, 2) float32 interpolated texture coordinates (mesh UVs or per-vertex mapping).
    obj_positions, obj_normals: (N, 3) object space, for per-pixel mappings.
    atlas: every texture's levels. material_texture: (K, 4) int32 rows (texture index
        or -1, filter, mapping row or -1 for interpolated uv, 0); material_sampling:
        (K, 4) float32 rows (max_aniso, lod_bias, 0, 0).
    mappings: (K * 7, 4) float32 and mapping_kinds (K, 4) int32 (mapping.device_rows),
        with the eye row (6) for the camera of the frame they were assembled for.
    view_dependent: the arrays depend on the camera (a per-vertex reflected mapping),
        so they cannot be reused for another frame.
    """

    positions: np.ndarray
    normals: np.ndarray | None
    faces: np.ndarray
    face_material: np.ndarray
    vertex_material: np.ndarray
    materials: np.ndarray
    uv: np.ndarray | None = None
    obj_positions: np.ndarray | None = None
    obj_normals: np.ndarray | None = None
    atlas: TextureAtlas | None = None
    material_texture: np.ndarray | None = None
    material_sampling: np.ndarray | None = None
    mappings: np.ndarray | None = None
    mapping_kinds: np.ndarray | None = None
    view_dependent: bool = False


def _mapping_needs_normals(mesh: Mesh) -> bool:
    mapping = mesh.material.mapping
    return (mapping is not None and mesh.material.texture is not None
            and mapping.ray in ("normal", "reflected"))


def surface_centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The area-weighted centroid of a surface (its vertices' mean if it has no area)."""
    p = vertices[faces]
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    if area.sum() <= 0:
        return vertices.mean(axis=0) if len(vertices) else np.zeros(3)
    return (p.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()


def assemble(scene: Scene, key: VariantKey, filter: str | None = None) -> FrameArrays:
    textured = key.textured
    with_normals = key.needs_normals or any(_mapping_needs_normals(m) for m in scene.meshes)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in (
        "positions", "normals", "faces", "face_mat", "vert_mat", "uv", "obj_p", "obj_n")}
    materials, mat_tex, mat_samp, map_rows, map_kinds = [], [], [], [], []
    textures: list[Texture] = []
    eye = np.asarray(scene.camera.eye)
    offset = 0
    for i, mesh in enumerate(scene.meshes):
        data, material = mesh.data, mesh.material
        obj_p, faces = data.vertices, data.faces
        obj_n = None
        if with_normals:
            vn = mesh.normals()
            obj_p, faces, obj_n = data.vertices[vn.source], vn.faces, vn.normals
            source = vn.source
        else:
            source = np.arange(len(obj_p))
        matrix = mesh.transform
        inv = np.linalg.inv(matrix)
        eye_obj = inv[:3, :3] @ eye + inv[:3, 3]
        uv = None
        mapping = material.mapping
        if textured and material.texture is not None:
            if mapping is None:
                uv = data.uv[source]
            elif not mapping.per_pixel:
                normals_for_map = obj_n if obj_n is not None else np.zeros_like(obj_p)
                split = vertex_uv(mapping, obj_p, normals_for_map, faces, eye=eye_obj,
                                  centroid=surface_centroid(obj_p, faces))
                obj_p, faces, uv = obj_p[split.source], split.faces, split.uv
                obj_n = obj_n[split.source] if obj_n is not None else None
        world_p = obj_p @ matrix[:3, :3].T + matrix[:3, 3]
        if np.linalg.det(matrix[:3, :3]) < 0:  # a mirror flips the winding
            faces = faces[:, [0, 2, 1]]
        parts["positions"].append(world_p)
        if with_normals:
            world_n, _ = geometry.unit_vectors(obj_n @ inv[:3, :3])
            parts["normals"].append(world_n)
        parts["faces"].append(faces + offset)
        parts["face_mat"].append(np.full(len(faces), i, np.int32))
        parts["vert_mat"].append(np.full(len(obj_p), i, np.int32))
        materials.append([*material.base_color, material.ambient, material.diffuse,
                          material.specular, material.shininess, 0.0])
        if textured:
            parts["uv"].append(uv if uv is not None else np.zeros((len(obj_p), 2)))
            if key.pixel_mappings:
                parts["obj_p"].append(obj_p)
                parts["obj_n"].append(obj_n if obj_n is not None else np.zeros_like(obj_p))
            tex_index = map_index = -1
            if material.texture is not None:
                textures.append(material.texture)
                tex_index = len(textures) - 1
                if mapping is not None and mapping.per_pixel:
                    map_index = i
            rows, kind = device_rows(mapping, centroid=surface_centroid(obj_p, faces),
                                     eye=eye_obj) if mapping is not None else (
                np.zeros((7, 4), np.float32), np.zeros(4, np.int32))
            map_rows.append(rows)
            map_kinds.append(kind)
            mat_tex.append([tex_index, FILTERS.index(filter or material.filter), map_index, 0])
            mat_samp.append([material.max_aniso, material.lod_bias, 0.0, 0.0])
        offset += len(obj_p)

    def join(name, shape, dtype):
        return np.concatenate(parts[name]).astype(dtype) if parts[name] else np.zeros(shape, dtype)

    texture_arrays = {}
    if textured:
        texture_arrays = dict(
            uv=join("uv", (0, 2), np.float32),
            obj_positions=join("obj_p", (0, 3), np.float32) if key.pixel_mappings else None,
            obj_normals=join("obj_n", (0, 3), np.float32) if key.pixel_mappings else None,
            atlas=pack(textures),
            material_texture=np.array(mat_tex, np.int32),
            material_sampling=np.array(mat_samp, np.float32),
            mappings=np.concatenate(map_rows).astype(np.float32),
            mapping_kinds=np.array(map_kinds, np.int32))
    view_dependent = any(m.material.texture is not None and m.material.mapping is not None
                         and not m.material.mapping.per_pixel
                         and m.material.mapping.ray == "reflected" for m in scene.meshes)
    return FrameArrays(
        view_dependent=view_dependent,
        positions=join("positions", (0, 3), np.float64),
        normals=join("normals", (0, 3), np.float64) if with_normals else None,
        faces=join("faces", (0, 3), np.int32),
        face_material=join("face_mat", (0,), np.int32),
        vertex_material=join("vert_mat", (0,), np.int32),
        materials=np.array(materials or [[0.0] * 8], np.float32),
        **texture_arrays)



def mapping_rows_for_eye(scene: Scene, arrays: FrameArrays) -> np.ndarray:
    """arrays.mappings with each mesh's eye row (object space) set for scene.camera."""
    rows = arrays.mappings.copy()
    eye = np.asarray(scene.camera.eye)
    for i, mesh in enumerate(scene.meshes):
        inv = np.linalg.inv(mesh.transform)
        rows[7 * i + 6, :3] = inv[:3, :3] @ eye + inv[:3, 3]
    return rows


def static_key(scene: Scene, key: VariantKey, filter: str | None) -> tuple:
    """What assemble()'s result depends on besides the meshes themselves."""
    return (key.needs_normals, key.textured, bool(key.pixel_mappings), filter,
            tuple(_mapping_needs_normals(m) for m in scene.meshes))
