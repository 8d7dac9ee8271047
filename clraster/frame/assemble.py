"""Assemble: a scene in the forms the kernels read, kept on the device between frames.

The scene's meshes are flattened (scene/flatten.py) with only what the variant key
asks for (no normals for plain flat shading, no texture coordinates or texture tables
without a texture, no object-space copies without a per-pixel mapping), then joined
with the kernels' tables: material rows, the texture atlas, mapping rows.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context
from ..modes import (
    ALPHA_MODES,
    CULL_MODES,
    EYE_ROW,
    FACE_DROPPED,
    FILTERS,
    MAPPING_ROWS,
    MATERIAL_FIELDS,
    RAYS,
    SURFACES,
    TEXEL_UNORM_MAX,
    UV_ROWS,
    WRAP_MODES,
)
from ..scene.flatten import FlatScene, flatten
from ..scene.mapping import Mapping, compose
from ..scene.meshes import edge_opposites
from ..scene.model import Material, Scene
from ..scene.textures import Texture, as_rgba
from .clip import box_corners
from .variant import VariantKey


@dataclass(frozen=True)
class TextureAtlas:
    """Every level of every texture in one device buffer.

    texels: (T, 4) float32 RGBA (missing channels: 0, alpha 1).
    textures: (n, 4) int32 rows (first level row, level count, wrap s, wrap t).
    levels: (L, 4) int32 rows (first texel, width, height, 0).
    """

    texels: np.ndarray
    textures: np.ndarray
    levels: np.ndarray


def pack(textures: list[Texture]) -> TextureAtlas:
    texel_rows, tex_rows, level_rows = [], [], []
    offset = 0
    for tex in textures:
        tex_rows.append([len(level_rows), len(tex.levels),
                         WRAP_MODES.index(tex.wrap[0]), WRAP_MODES.index(tex.wrap[1])])
        for lv in tex.levels:
            rgba = as_rgba(lv.reshape(-1, lv.shape[2]))
            texel_rows.append(rgba)
            level_rows.append([offset, lv.shape[1], lv.shape[0], 0])
            offset += rgba.shape[0]
    return TextureAtlas(
        texels=np.concatenate(texel_rows) if texel_rows else np.zeros((1, 4), np.float32),
        textures=np.array(tex_rows or [[0, 0, 0, 0]], np.int32),
        levels=np.array(level_rows or [[0, 1, 1, 0]], np.int32))


def mapping_rows(mapping: Mapping, *, centroid: np.ndarray | None = None,
                 eye: np.ndarray | None = None, uv_matrix: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' form of a mapping (kernels/mapping.h): (MAPPING_ROWS, 4) float32
    rows and the int4 (surface, ray, 0, 0). `uv_matrix` (2, 3): the material's texture
    transform, applied after the mapping's own ranges."""
    third, axis, reference = mapping.frame()
    start = mapping.centroid if mapping.centroid is not None else centroid
    rows = np.zeros((MAPPING_ROWS, 4), np.float32)
    rows[0] = [*mapping.center, mapping.radius]
    rows[1] = [*third, mapping.height]
    rows[2, :3] = axis
    rows[3, :3] = reference
    rows[4, :3] = mapping.size
    rows[5, :3] = start if start is not None else mapping.center
    rows[EYE_ROW, :3] = eye if eye is not None else mapping.center
    st_map = mapping.st_matrix() if uv_matrix is None else compose(uv_matrix,
                                                                    mapping.st_matrix())
    rows[list(UV_ROWS), :3] = st_map
    kind = np.array([SURFACES.index(mapping.surface), RAYS.index(mapping.ray), 0, 0], np.int32)
    return rows, kind


def material_row(material: Material) -> list[float]:
    """A material as the kernels' float8 (modes.MATERIAL_FIELDS). The alpha test's
    cutoff is over the opacity (the texture's alpha times the vertex alpha is tested
    against it; inf where the opacity is 0), and -1 (always seen) unless masked."""
    cutoff = -1.0
    if material.alpha_mode == "mask":
        cutoff = 0.0 if material.alpha_cutoff == 0 else (
            material.alpha_cutoff / material.opacity if material.opacity else np.inf)
    values = {"base_r": material.base_color[0], "base_g": material.base_color[1],
              "base_b": material.base_color[2], "alpha_cutoff": cutoff}
    return [values[f] if f in values else getattr(material, f) for f in MATERIAL_FIELDS]


@dataclass(frozen=True)
class FrameArrays:
    """A scene in the kernels' forms.

    flat: the meshes in world space (scene/flatten.py); face_mesh indexes materials.
    materials: (K, 8) float32 rows, one per mesh (material_row).
    face_cull: (M,) uint8 each face's own cull mode (modes.CULL_MODES), or None when
        no mesh culls its own faces.
    face_blend: (M,) bool the faces of blended materials (alpha_mode "blend"), or None
        without transparency; material_opacity (K,) float32 each mesh's opacity.
    vertex_alpha: (N,) float32 each vertex's alpha (1 on meshes without), or None where
        no blended or cutting mesh has any (VariantKey.vertex_alpha, cutout_vertex_alpha).
    Texturing (None without a texture):
    uv: (N, 2) float32 interpolated texture coordinates (mesh UVs or per-vertex mapping).
    obj_positions, obj_normals: (N, 3) float32 object space, for per-pixel mappings.
    atlas: every texture's levels. material_texture: (K, 4) int32 rows (texture index
        or -1, filter, mapping row or -1 for interpolated uv, 0); material_sampling:
        (K, 4) float32 rows (max_aniso, lod_bias, 0, 0).
    mappings: (K * MAPPING_ROWS, 4) float32 and mapping_kinds (K, 4) int32
        (mapping_rows), with the eye row of the camera they were assembled for.
    material_maps: (K, 4) int32 rows (normal map's texture index or -1, emissive
        texture's or -1, 0, 0), or None without a texture.
    material_emission: (K, 4) float32 rows (emissive rgb, normal_scale).
    """

    flat: FlatScene
    materials: np.ndarray
    face_cull: np.ndarray | None = None
    face_blend: np.ndarray | None = None
    material_opacity: np.ndarray | None = None
    vertex_alpha: np.ndarray | None = None
    uv: np.ndarray | None = None
    obj_positions: np.ndarray | None = None
    obj_normals: np.ndarray | None = None
    atlas: TextureAtlas | None = None
    material_texture: np.ndarray | None = None
    material_sampling: np.ndarray | None = None
    mappings: np.ndarray | None = None
    mapping_kinds: np.ndarray | None = None
    material_maps: np.ndarray | None = None
    material_emission: np.ndarray | None = None

    @functools.cached_property
    def box_corners(self) -> np.ndarray:
        """(8, 4) the corners of the vertices' bounding box in world space (clip.box_corners;
        made once: the arrays stay on the device between frames)."""
        positions = self.flat.positions
        if not len(positions):
            return box_corners(np.zeros((2, 3)))
        return box_corners(np.stack([positions.min(axis=0), positions.max(axis=0)]))

    @functools.cached_property
    def box_reach(self) -> float:
        """The largest magnitude of box_corners' coordinates (clip.box_screen's reach)."""
        return float(np.abs(self.box_corners).max())


def emission_rows(scene: Scene) -> np.ndarray:
    """(K, 4) float32 per mesh: its material's emissive rgb and normal_scale."""
    return np.array([[*m.material.emissive, m.material.normal_scale] for m in scene.meshes]
                    or [[0.0] * 4], np.float32)


def assemble(scene: Scene, key: VariantKey) -> FrameArrays:
    flat = flatten(scene, normals=key.needs_normals, uv=key.needs_uv,
                   object_space=key.textured and bool(key.pixel_mappings),
                   polygons=key.polygon_weights, tangents=key.normal_maps)
    materials = np.array([material_row(m.material) for m in scene.meshes] or [[0.0] * 8],
                         np.float32)
    face_cull = None
    if key.face_cull:
        own = np.array([CULL_MODES.index(m.cull) for m in scene.meshes], np.uint8)
        face_cull = own[flat.face_mesh]
    blend = {}
    if key.layers:
        blend = dict(face_blend=np.array([m.material.alpha_mode == "blend"
                                          for m in scene.meshes])[flat.face_mesh],
                     material_opacity=np.array([m.material.opacity for m in scene.meshes],
                                               np.float32))
    if key.vertex_alpha or key.cutout_vertex_alpha:
        blend["vertex_alpha"] = flat.alpha.astype(np.float32)
    if not key.textured:  # the "uv" output alone needs the interpolated coordinates
        return FrameArrays(flat=flat, materials=materials, face_cull=face_cull, **blend,
                           uv=None if flat.uv is None else flat.uv.astype(np.float32),
                           material_emission=emission_rows(scene))
    textures: list[Texture] = []

    def index_of(texture: Texture | None) -> int:
        """The texture's row in the atlas (each texture packed once), -1 for None."""
        if texture is None:
            return -1
        for k, known in enumerate(textures):
            if known is texture:
                return k
        textures.append(texture)
        return len(textures) - 1

    mat_tex, mat_samp, map_rows, map_kinds, mat_maps = [], [], [], [], []
    for i, mesh in enumerate(scene.meshes):
        material, mapping = mesh.material, mesh.material.mapping
        tex_index = index_of(material.sampled_texture)
        map_index = i if tex_index >= 0 and mapping is not None and mapping.in_kernel else -1
        mat_maps.append([index_of(material.normal_texture) if key.normal_maps else -1,
                         index_of(material.emissive_texture) if material.emits else -1, 0, 0])
        rows, kind = mapping_rows(mapping, centroid=flat.centroids[i],
                                  eye=mesh.to_object(scene.camera.eye),
                                  uv_matrix=material.uv_matrix()) \
            if mapping is not None else (np.zeros((MAPPING_ROWS, 4), np.float32),
                                         np.zeros(4, np.int32))
        map_rows.append(rows)
        map_kinds.append(kind)
        used = key.filter_override or material.filter
        mat_tex.append([tex_index, FILTERS.index(used), map_index,
                        ALPHA_MODES.index(material.alpha_mode)])
        mat_samp.append([material.max_aniso, material.lod_bias, 0.0, 0.0])

    def f32(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a.astype(np.float32)

    return FrameArrays(
        flat=flat, materials=materials, face_cull=face_cull, **blend, uv=f32(flat.uv),
        obj_positions=f32(flat.obj_positions), obj_normals=f32(flat.obj_normals),
        atlas=pack(textures), material_texture=np.array(mat_tex, np.int32),
        material_sampling=np.array(mat_samp, np.float32),
        mappings=np.concatenate(map_rows).astype(np.float32),
        mapping_kinds=np.array(map_kinds, np.int32),
        material_maps=np.array(mat_maps, np.int32), material_emission=emission_rows(scene))


def _f32x4(array: np.ndarray) -> np.ndarray:
    """(N, 3) as (N, 4) float32, the fourth column 0."""
    out = np.zeros((len(array), 4), np.float32)
    out[:, :3] = array
    return out


def _f32(array: np.ndarray) -> np.ndarray:
    return array.astype(np.float32)


# Each named device buffer a SceneBuffers can make, from the assembled arrays: the one
# place that says what a name holds (the stages ask by name; the copy is made once).
DEVICE_ARRAYS: dict[str, Callable[[FrameArrays], np.ndarray]] = {
    "faces": lambda a: a.flat.faces,
    "edge_opposites": lambda a: edge_opposites(a.flat.faces, a.flat.positions),
    "face_mesh": lambda a: a.flat.face_mesh,
    "vertex_mesh": lambda a: a.flat.vertex_mesh,
    "positions_f32": lambda a: _f32(a.flat.positions),
    # The vector shading kernel loads each lane's vertex as one float4.
    "positions_f32x4": lambda a: _f32x4(a.flat.positions),
    "normals_f32x4": lambda a: _f32x4(a.flat.normals),
    "tangents_f32x4": lambda a: _f32(a.flat.tangents),
    "positions_f64": lambda a: a.flat.positions.astype(np.float64, copy=False),
    "normals_f32": lambda a: _f32(a.flat.normals),
    "face_centroids": lambda a: _f32(a.flat.face_centroids),
    "face_normals": lambda a: _f32(a.flat.face_normals),
    "face_polygon": lambda a: a.flat.face_polygon,
    "polygon_offsets": lambda a: a.flat.polygon_offsets,
    "polygon_corners": lambda a: a.flat.polygon_corners,
    "materials": lambda a: a.materials,
    "face_cull": lambda a: a.face_cull,
    # transparency's passes: the opaque one drops the blended faces, the layers the others
    "face_cull_opaque": lambda a: np.where(a.face_blend, FACE_DROPPED, a.face_cull).astype(
        np.uint8),
    "face_cull_blend": lambda a: np.where(a.face_blend, a.face_cull, FACE_DROPPED).astype(
        np.uint8),
    "material_opacity": lambda a: a.material_opacity,
    "vertex_alpha": lambda a: a.vertex_alpha,
    "uv": lambda a: a.uv,
    "obj_positions": lambda a: a.obj_positions,
    "obj_normals": lambda a: a.obj_normals,
    "material_texture": lambda a: a.material_texture,
    "material_sampling": lambda a: a.material_sampling,
    "material_maps": lambda a: a.material_maps,
    "material_emission": lambda a: a.material_emission,
    "mapping_kinds": lambda a: a.mapping_kinds,
    "texels": lambda a: a.atlas.texels,
    # as 16-bit unorm (VariantKey.unorm_texels: every texture from at most 8 bits a
    # channel, every value in [0, 1]), red lowest
    "texels_unorm16": lambda a: np.rint(
        np.clip(a.atlas.texels, 0.0, 1.0) * TEXEL_UNORM_MAX).astype(np.uint16),
    "levels": lambda a: a.atlas.levels,
    "textures": lambda a: a.atlas.textures,
}


class SceneBuffers:
    """A scene's assembled arrays and their device copies, kept between frames.

    Rendering the same meshes again (another camera, other lights) reuses both:
    only the clip-space positions, the lights, the eye and the tile lists travel.
    The meshes are taken as immutable: a Mesh whose arrays are changed in place
    after a render must be replaced by a new Mesh to be seen.
    """

    def __init__(self, ctx: Context, meshes: tuple, arrays: FrameArrays) -> None:
        self.ctx = ctx
        self.meshes = meshes      # holds them, so their identities stay valid
        self.arrays = arrays
        self._device: dict[str, cl.Buffer] = {}
        self.uploads: list[str] = []

    def named(self, name: str) -> cl.Buffer:
        """The device copy of the array DEVICE_ARRAYS names."""
        return self.device(name, lambda: DEVICE_ARRAYS[name](self.arrays))

    def device(self, name: str, make: Callable[[], np.ndarray]) -> cl.Buffer:
        """The device copy of what `make()` returns, cached under `name` (make runs
        only the first time: derived arrays cost nothing later)."""
        buf = self._device.get(name)
        if buf is None:
            buf = self.ctx.upload(np.ascontiguousarray(make()))
            self._device[name] = buf
            self.uploads.append(name)
        return buf


# Scenes whose buffers are kept per context, least recently used dropped first, and
# at most this many bytes of host arrays among them.
_CACHE_SCENES = 32
_CACHE_BYTES = 2 * 2**30


def _nbytes(arrays: FrameArrays) -> int:
    total = 0
    for record in (arrays, arrays.flat, arrays.atlas):
        if record is None:
            continue
        for f in dataclasses.fields(record):
            value = getattr(record, f.name)
            if isinstance(value, np.ndarray):
                total += value.nbytes
    return total


def scene_buffers(ctx: Context, scene: Scene, key: VariantKey) -> tuple[SceneBuffers, bool]:
    """The cached SceneBuffers of these meshes for this variant, or new ones; and
    whether they came from the cache."""
    cache = ctx.caches.setdefault("scenes", {})
    # the meshes by identity: frozen, each with its material and mapping
    ident = (tuple(id(m) for m in scene.meshes), key.assembly)
    entry = cache.get(ident)
    if entry is not None and all(a is b for a, b in zip(entry.meshes, scene.meshes)):
        cache[ident] = cache.pop(ident)  # most recently used last
        return entry, True
    entry = SceneBuffers(ctx, scene.meshes, assemble(scene, key))
    if not entry.arrays.flat.view_dependent:
        cache[ident] = entry
        while len(cache) > _CACHE_SCENES or (
                len(cache) > 1 and sum(_nbytes(e.arrays) for e in cache.values()) > _CACHE_BYTES):
            cache.pop(next(iter(cache)))
    return entry, False
