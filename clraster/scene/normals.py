"""Vertex normals averaged from adjacent faces, and T-junctions found and mended."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from .polygons import Polygons, corner_angles, newell_normals

WEIGHTINGS = ("mean", "area", "angle")
# Where even the face normal is undefined (a zero-area face), shade as facing +z.
FALLBACK_NORMAL = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class VertexNormals:
    """Unit vertex normals, with vertices split where one vertex needs several.

    normals: (K, 3) float64 unit normals of the output vertices.
    faces: (M, 3) int32 faces indexing the output vertices.
    source: (K,) int32 input vertex each output vertex copies (positions, UVs, ...).
    Without splits K equals the input vertex count and source is arange(K).
    corners: with polygons, the output vertex of each polygon corner (Polygons order).
    """

    normals: np.ndarray
    faces: np.ndarray
    source: np.ndarray
    corners: np.ndarray | None = None  # (K,) output vertex of each polygon corner, if any


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalized face normals (M, 3): length twice the area, counter-clockwise out."""
    p = vertices[faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def unit_vectors(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """v (..., 3) scaled to unit length, and where that was possible (finite, non-zero)."""
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = (length > 0) & np.isfinite(length)
    return np.where(ok, v / np.where(ok, length, 1.0), 0.0), ok[..., 0]


def check_crease_angle(value: object) -> float | None:
    """None, or an angle from 0 to 180 degrees."""
    if value is not None and not 0 <= validate.finite("crease_angle", value) <= 180:
        raise ValueError(f"crease_angle: {value!r} must be from 0 to 180 degrees")
    return None if value is None else float(value)


def vertex_normals(vertices: object, faces: object, weighting: str = "mean",
                   crease_angle: float | None = None, polygons: Polygons | None = None
                   ) -> VertexNormals:
    """Vertex normals averaged from the adjacent faces, or polygons.

    weighting: "mean" is the plain average of the unit normals of the adjacent
        faces; "area" weights each by its area, "angle" by the face's corner angle at
        the vertex.
    crease_angle: in degrees; a vertex is split so that each of its corners
        averages only the adjacent faces whose normals lie within this angle of its
        own face's normal (the remedy for corrugated surfaces; docs/shading-methods.md,
        section 2).
    polygons: the polygons the triangles came from (MeshData.polygons): then each
        polygon counts once, with its Newell normal, its area and its corner angles,
        so a quad's average does not depend on the diagonal it was split along.
    Where an average is zero or not finite the corner takes its face's normal.
    """
    vertices = validate.float_array("vertices", vertices, (None, 3), dtype=np.float64)
    faces = validate.index_array("faces", faces, (None, 3), vertices.shape[0])
    validate.choice("weighting", weighting, WEIGHTINGS)
    crease_angle = check_crease_angle(crease_angle)
    if polygons is None:
        polygons = Polygons.of_triangles(faces)
    n_vert = vertices.shape[0]
    fn = newell_normals(vertices, polygons)
    unit_fn, face_ok = unit_vectors(fn)
    unit_fn[~face_ok] = FALLBACK_NORMAL
    owner = polygons.polygon_of_corner
    if weighting == "mean":
        corner_weight = unit_fn[owner]
    elif weighting == "area":
        corner_weight = np.where(face_ok[:, None], fn, 0.0)[owner]
    else:
        corner_weight = corner_angles(vertices, polygons)[:, None] * unit_fn[owner]
    corner_weight = np.where(face_ok[owner, None], corner_weight, 0.0)  # no area: nothing

    corner_vertex = polygons.corners
    if crease_angle is None:
        vertex_sum = _scatter_sum(corner_vertex, corner_weight, n_vert)
        corner_sum = vertex_sum[corner_vertex]
    else:
        corner_sum = _crease_sums(corner_vertex, corner_weight, unit_fn[owner], n_vert,
                                  np.cos(np.radians(float(crease_angle))))
    corner_normal, ok = unit_vectors(corner_sum)
    fallback = ~ok
    corner_normal[fallback] = unit_fn[owner][fallback]

    if crease_angle is None and not fallback.any():
        normals, _ = unit_vectors(vertex_sum)
        normals[np.bincount(corner_vertex, minlength=n_vert) == 0] = FALLBACK_NORMAL
        return VertexNormals(normals=normals, faces=faces,
                             source=np.arange(n_vert, dtype=np.int32),
                             corners=polygons.corners)
    # Corners of one vertex with the same normal become one output vertex.
    keys = np.concatenate([corner_vertex[:, None].astype(np.float64), corner_normal], axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    corners = inverse.reshape(-1).astype(np.int32)
    return VertexNormals(normals=unique[:, 1:], faces=corners[polygons.face_corners],
                         source=unique[:, 0].astype(np.int32), corners=corners)


def _scatter_sum(index: np.ndarray, values: np.ndarray, size: int) -> np.ndarray:
    return np.stack([np.bincount(index, weights=values[:, i], minlength=size)
                     for i in range(values.shape[1])], axis=1)


def _crease_sums(corner_vertex, corner_weight, corner_face_normal, n_vert, cos_limit):
    """For each corner, the sum of weights of the corners at the same vertex whose
    face normal lies within the crease angle of this corner's face normal."""
    order = np.argsort(corner_vertex, kind="stable")
    degree = np.bincount(corner_vertex, minlength=n_vert)
    start = np.cumsum(degree) - degree
    deg_of = degree[corner_vertex[order]]
    # Pairs (corner, partner) over every two corners that share a vertex.
    this = np.repeat(order, deg_of)
    first = np.repeat(start[corner_vertex[order]], deg_of)
    step = np.arange(this.size) - np.repeat(np.cumsum(deg_of) - deg_of, deg_of)
    partner = order[first + step]
    close = (corner_face_normal[this] * corner_face_normal[partner]).sum(axis=1) >= cos_limit
    return _scatter_sum(this[close], corner_weight[partner[close]], corner_vertex.size)


def find_t_junctions(vertices: object, faces: object, tolerance: float = 1e-9) -> np.ndarray:
    """T-junctions (docs/shading-methods.md, section 7): a vertex lying inside an edge of a face it
    does not belong to. Such an edge is used by one face only, and neighbours that
    interpolate along it differently leave cracks.

    Returns (K, 3) int rows (vertex, edge start, edge end); `tolerance` is relative to
    the edge's length. Only boundary edges and vertices are compared, so closed meshes
    cost almost nothing.
    """
    vertices = validate.float_array("vertices", vertices, (None, 3), dtype=np.float64)
    faces = validate.index_array("faces", faces, (None, 3), vertices.shape[0])
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1]
    candidates = np.unique(boundary)
    rows = []
    for start in range(0, len(boundary), 256):  # bounded memory: 256 edges at a time
        e = boundary[start:start + 256]
        a, b = vertices[e[:, 0]], vertices[e[:, 1]]
        p = vertices[candidates]
        ab = b - a
        length2 = (ab * ab).sum(axis=1)
        t = ((p[None] - a[:, None]) @ ab[:, :, None])[..., 0] / np.maximum(length2, 1e-300)[:, None]
        closest = a[:, None] + t[..., None] * ab[:, None]
        dist2 = ((p[None] - closest) ** 2).sum(axis=2)
        on_edge = (t > 1e-9) & (t < 1 - 1e-9) & (dist2 <= (tolerance**2) * length2[:, None])
        ei, vi = np.nonzero(on_edge)
        rows.append(np.column_stack([candidates[vi], e[ei, 0], e[ei, 1]]))
    return np.concatenate(rows) if rows else np.zeros((0, 3), np.int64)


def split_t_junctions(vertices: object, faces: object, tolerance: float = 1e-9) -> np.ndarray:
    """Faces with every T-junction removed: a face whose edge holds another face's
    vertex is split at that vertex, so both sides share it (the remedy for Fig. 6)."""
    vertices = validate.float_array("vertices", vertices, (None, 3), dtype=np.float64)
    faces = [list(f) for f in validate.index_array("faces", faces, (None, 3),
                                                   vertices.shape[0])]
    for _ in range(64):  # each pass splits one junction per face; few are needed
        junctions = find_t_junctions(vertices, np.array(faces), tolerance)
        if not len(junctions):
            break
        done = set()
        for v, a, b in junctions:
            for i, f in enumerate(faces):
                if i in done or v in f:
                    continue
                for k in range(3):
                    if {f[k], f[(k + 1) % 3]} == {a, b}:
                        c = f[(k + 2) % 3]
                        faces[i] = [f[k], v, c]
                        faces.append([v, f[(k + 1) % 3], c])
                        done.add(i)
                        break
    return np.array(faces, dtype=np.int32)
