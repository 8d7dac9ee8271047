"""A scene's meshes joined into world-space arrays: what the scene means, in numpy.

This is the one place that places meshes in the world (normals by the inverse
transpose, the winding flipped by a mirror), splits vertices for normals and
per-vertex mappings, and derives the per-face centroid and normal flat shading
lights. The renderer (frame/assemble.py adds the kernels' tables), the float64
reference and the benchmark's peer all start from it, so they render one scene.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .mapping import apply_st, vertex_uv
from .meshes import moved_tangents, place
from .model import Mesh, Scene
from .normals import face_normals, unit_vectors, vertex_tangents
from .polygons import Polygons, mirror_order, mirrored


def surface_centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The area-weighted centroid of a surface (its vertices' mean if it has no area)."""
    p = vertices[faces]
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    if area.sum() <= 0:
        return vertices.mean(axis=0) if len(vertices) else np.zeros(3)
    return (p.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()


def first_use_order(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """The n_vertices vertex indices in the order `faces` first name them, then those no
    face names, in their own order: a renumbering that keeps the corners of neighbouring
    faces near each other in memory, as meshoptimizer's optimizeVertexFetch does (setup
    and shading load every face's corners: the icosphere primitive's setup kernel at
    480x270 22.7-28.4 -> 19.7-20.9 ms). Linear time: each vertex's first corner, then
    those corners' order."""
    corners = faces.reshape(-1)
    first = np.full(n_vertices, len(corners), np.int64)
    np.minimum.at(first, corners, np.arange(len(corners)))
    named = first < len(corners)
    by_corner = np.full(len(corners), -1, np.int64)
    by_corner[first[named]] = np.flatnonzero(named)
    return np.concatenate([by_corner[by_corner >= 0], np.flatnonzero(~named)])


def mapping_needs_normals(mesh: Mesh) -> bool:
    """Whether the mesh's texture mapping casts rays along its normals."""
    mapping = mesh.material.mapping
    return (mapping is not None and mesh.material.textured
            and mapping.ray in ("normal", "reflected"))


@dataclass(frozen=True)
class FlatScene:
    """Every mesh of a scene in one set of float64 arrays, meshes in order.

    positions: (N, 3) world space. normals: (N, 3) unit world-space normals, or None
        when not asked for.
    faces: (M, 3) int32, counter-clockwise outward in world space.
    face_mesh, vertex_mesh: (M,), (N,) int32 index of the mesh in scene.meshes.
    uv: (N, 2) texture coordinates (a textured mesh's from its UVs or a per-vertex
        mapping, an untextured one's own, else 0), or None when not asked for.
    colors: (N, 3) linear vertex colours (1 on meshes without), or None when no mesh
        has any. alpha: (N,) vertex alpha (1 on meshes without), or None when no mesh
        has any.
    polygon_offsets (P + 1,), polygon_corners (K,) (vertices, in order around each
        polygon), face_polygon (M,): the polygons the faces triangulate (a triangle of
        a mesh without polygons is one), or None when not asked for.
    obj_positions, obj_normals: (N, 3) object space (for per-pixel mappings), or None.
    centroids: (meshes, 3) each mesh's area-weighted centroid in object space (the
        start of its "centroid" mapping rays), or None when uv is.
    view_dependent: the arrays depend on the camera (a per-vertex reflected mapping).
    tangents: (N, 4) world-space tangent frames of normal-mapped meshes (the file's, or
        made from the UVs; 0 on the other meshes), or None when not asked for.
    """

    positions: np.ndarray
    normals: np.ndarray | None
    faces: np.ndarray
    face_mesh: np.ndarray
    vertex_mesh: np.ndarray
    uv: np.ndarray | None
    obj_positions: np.ndarray | None
    obj_normals: np.ndarray | None
    centroids: np.ndarray | None
    view_dependent: bool
    colors: np.ndarray | None = None
    polygon_offsets: np.ndarray | None = None
    polygon_corners: np.ndarray | None = None
    face_polygon: np.ndarray | None = None
    tangents: np.ndarray | None = None
    alpha: np.ndarray | None = None

    @cached_property
    def face_centroids(self) -> np.ndarray:
        """(M, 3) world-space centroid of each face: where flat shading lights it."""
        return self.positions[self.faces].mean(axis=1)

    @cached_property
    def face_colors(self) -> np.ndarray | None:
        """(M, 3) each face's mean vertex colour (flat shading's), or None."""
        return None if self.colors is None else self.colors[self.faces].mean(axis=1)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(M, 3) unit world-space face normals (0 for zero-area faces)."""
        return unit_vectors(face_normals(self.positions, self.faces))[0]


def flatten(scene: Scene, *, normals: bool, uv: bool, object_space: bool = False,
            polygons: bool = False, tangents: bool = False) -> FlatScene:
    """The scene's meshes as one FlatScene.

    normals: make vertex normals (also made where a mapping casts rays along them).
    uv: make texture coordinates: a textured mesh's as its material makes them (none
        for per-pixel mappings), an untextured one's own (0 where it has none).
    object_space: keep object-space positions and normals (per-pixel mappings).
    polygons: keep the polygons (the polygon interpolation modes; with per-vertex
        texture coordinates they are not kept: those split vertices per face).
    tangents: make the tangent frames of normal-mapped meshes (with normals and uv).
    """
    with_normals = normals or any(mapping_needs_normals(m) for m in scene.meshes)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in (
        "positions", "normals", "faces", "face_mesh", "vertex_mesh", "uv", "obj_p", "obj_n",
        "colors", "alpha", "poly_sizes", "poly_corners", "face_polygon", "tangents")}
    n_polygons = 0
    colored = any(m.data.colors is not None for m in scene.meshes)
    alpha = any(m.data.alpha is not None for m in scene.meshes)
    centroids = []
    offset = 0
    for i, mesh in enumerate(scene.meshes):
        obj_p, faces, obj_n, source, corners = _split_for_normals(mesh, with_normals)
        mesh_uv = None
        material = mesh.material
        mapping = material.mapping
        if uv and material.textured:
            if mapping is None:
                mesh_uv = mesh.data.uv[source]
            elif not mapping.in_kernel:
                split = vertex_uv(mapping, obj_p, obj_n if obj_n is not None else
                                  np.zeros_like(obj_p), faces,
                                  eye=mesh.to_object(scene.camera.eye),
                                  centroid=surface_centroid(obj_p, faces))
                obj_p, faces, mesh_uv = obj_p[split.source], split.faces, split.uv
                obj_n = obj_n[split.source] if obj_n is not None else None
                source = source[split.source]
            if mesh_uv is not None and material.uv_transformed:
                mesh_uv = apply_st(material.uv_matrix(), mesh_uv)
        elif uv and mesh.data.uv is not None:  # untextured: the mesh's own, for outputs
            mesh_uv = mesh.data.uv[source]
        # the mesh's vertices numbered by first use (polygon corners are renumbered
        # where they are appended)
        order = first_use_order(faces, len(obj_p))
        renumbered = np.empty(len(order), np.int32)
        renumbered[order] = np.arange(len(order), dtype=np.int32)
        obj_p, faces, source = obj_p[order], renumbered[faces], source[order]
        obj_n = obj_n[order] if obj_n is not None else None
        mesh_uv = mesh_uv[order] if mesh_uv is not None else None
        if tangents:
            frames = np.zeros((len(obj_p), 4))
            if material.normal_texture is not None:
                frames = mesh.data.tangents[source] if mesh.data.tangents is not None \
                    else vertex_tangents(obj_p, faces, obj_n, mesh_uv)
            parts["tangents"].append(moved_tangents(mesh.transform, frames))
        if uv:  # only mappings start rays there (a large mesh's centroid costs)
            centroids.append(surface_centroid(obj_p, faces))
        if polygons:
            record = mesh.data.polygons or Polygons.of_triangles(mesh.data.faces)
            if np.linalg.det(mesh.transform[:3, :3]) < 0:  # as place() flips the faces
                record = mirrored(record)
                corners = None if corners is None else corners[mirror_order(record)]
            parts["poly_sizes"].append(np.diff(record.offsets))
            parts["poly_corners"].append(
                renumbered[record.corners if corners is None else corners] + offset)
            parts["face_polygon"].append(record.face_polygon + n_polygons)
            n_polygons += len(record.offsets) - 1
        world_p, world_faces, world_n = place(mesh.transform, obj_p, faces, obj_n)
        parts["positions"].append(world_p)
        if with_normals:
            parts["normals"].append(world_n)
        parts["faces"].append(world_faces + offset)
        parts["face_mesh"].append(np.full(len(faces), i, np.int32))
        parts["vertex_mesh"].append(np.full(len(obj_p), i, np.int32))
        if uv:
            parts["uv"].append(mesh_uv if mesh_uv is not None else np.zeros((len(obj_p), 2)))
        if colored:
            parts["colors"].append(np.ones((len(obj_p), 3)) if mesh.data.colors is None
                                   else mesh.data.colors[source])
        if alpha:
            parts["alpha"].append(np.ones(len(obj_p)) if mesh.data.alpha is None
                                  else mesh.data.alpha[source])
        if object_space:
            parts["obj_p"].append(obj_p)
            parts["obj_n"].append(obj_n if obj_n is not None else np.zeros_like(obj_p))
        offset += len(obj_p)

    def join(name: str, width: int, dtype: type) -> np.ndarray:
        shape = (0, width) if width else (0,)
        return np.concatenate(parts[name]).astype(dtype) if parts[name] else np.zeros(shape, dtype)

    return FlatScene(
        positions=join("positions", 3, np.float64),
        normals=join("normals", 3, np.float64) if with_normals else None,
        faces=join("faces", 3, np.int32),
        face_mesh=join("face_mesh", 0, np.int32),
        vertex_mesh=join("vertex_mesh", 0, np.int32),
        uv=join("uv", 2, np.float64) if uv else None,
        obj_positions=join("obj_p", 3, np.float64) if object_space else None,
        obj_normals=join("obj_n", 3, np.float64) if object_space else None,
        centroids=np.array(centroids).reshape(-1, 3) if uv else None,
        colors=join("colors", 3, np.float64) if colored else None,
        alpha=join("alpha", 0, np.float64) if alpha else None,
        polygon_offsets=np.concatenate([[0], np.cumsum(join("poly_sizes", 0, np.int64))]
                                       ).astype(np.int32) if polygons else None,
        polygon_corners=join("poly_corners", 0, np.int32) if polygons else None,
        face_polygon=join("face_polygon", 0, np.int32) if polygons else None,
        tangents=join("tangents", 4, np.float64) if tangents else None,
        view_dependent=uv and any(
            m.material.textured and m.material.mapping is not None
            and not m.material.mapping.per_pixel and m.material.mapping.ray == "reflected"
            for m in scene.meshes))


def _split_for_normals(mesh: Mesh, with_normals: bool):
    """Object-space vertices, faces, normals (or None), the source vertex of each, and
    the output vertex of each polygon corner (None: the polygons' own vertices), with
    vertices split where the normals ask for it."""
    data = mesh.data
    if not with_normals:
        return data.vertices, data.faces, None, np.arange(len(data.vertices)), None
    vn = mesh.normals()
    corners = vn.corners
    if corners is None and data.polygons is None:  # triangles, split or not
        corners = vn.faces.reshape(-1)
    return data.vertices[vn.source], vn.faces, vn.normals, vn.source, corners

