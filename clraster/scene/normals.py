"""Vertex normals averaged from adjacent faces, tangent frames for normal maps, and
T-junctions found and mended."""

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
    p0 = vertices[faces[:, 0]]
    e1 = vertices[faces[:, 1]] - p0
    e2 = vertices[faces[:, 2]] - p0
    del p0
    # the cross product column by column: np.cross's temporaries cost a mesh of 20M
    # faces seconds and gigabytes
    n = np.empty_like(e1)
    for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(e1[:, j], e2[:, k], out=n[:, i])
        n[:, i] -= e1[:, k] * e2[:, j]
    return n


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
    if polygons is None and crease_angle is None:
        direct = _triangle_vertex_normals(vertices, faces, weighting)
        if direct is not None:
            return direct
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


def vertex_tangents(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
                    uv: np.ndarray) -> np.ndarray:
    """(N, 4) tangents for a normal map, made as MikkTSpace makes them: each face's
    direction of increasing s (and of the texture's up, decreasing t) from its UV
    gradients, summed at its corners weighted by the corner's angle, made orthogonal to
    the vertex normal; w = +1 or -1 where the texture is mirrored (bitangent =
    w * normal x tangent). A vertex whose faces have no UV area takes any direction
    orthogonal to its normal. MikkTSpace also splits vertices where the tangent frames
    of adjacent faces disagree; this keeps the mesh's vertices, so the frames there are
    averaged (the difference shows only on a normal map baked against MikkTSpace
    itself, at such seams)."""
    p, t = vertices[faces], uv[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=det != 0)[:, None]
    along_s = (e1 * d2[:, 1:] - e2 * d1[:, 1:]) * inv
    along_up = -(e2 * d1[:, :1] - e1 * d2[:, :1]) * inv  # up: decreasing t
    weight = corner_angles(vertices, Polygons.of_triangles(faces)).reshape(-1, 1)
    corner = faces.reshape(-1)
    n = len(vertices)
    s_sum = _scatter_sum(corner, np.repeat(along_s, 3, axis=0) * weight, n)
    up_sum = _scatter_sum(corner, np.repeat(along_up, 3, axis=0) * weight, n)
    tangent = s_sum - normals * (s_sum * normals).sum(axis=1, keepdims=True)
    tangent, ok = unit_vectors(tangent)
    # no UV gradient: any direction in the tangent plane (the map is flat there)
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    spare, _ = unit_vectors(np.cross(normals, helper))
    tangent = np.where(ok[:, None], tangent, spare)
    handed = np.where((np.cross(normals, tangent) * up_sum).sum(axis=1) < 0, -1.0, 1.0)
    return np.column_stack([tangent, handed])


def _triangle_vertex_normals(vertices: np.ndarray, faces: np.ndarray, weighting: str
                             ) -> VertexNormals | None:
    """vertex_normals of plain triangles without creases, summed face by face into the
    vertices (no per-corner arrays: a mesh of 20M faces in a few of its own sizes of
    memory); None where some vertex's sum vanishes (its corners then need their faces'
    normals: the general path)."""
    n_vert = vertices.shape[0]
    fn = face_normals(vertices, faces)
    unit, ok = unit_vectors(fn)
    weight = np.where(ok[:, None], fn if weighting == "area" else unit, 0.0)
    angles = corner_angles(vertices, Polygons.of_triangles(faces)).reshape(-1, 3) \
        if weighting == "angle" else None
    total = np.zeros((n_vert, 3))
    for k in range(3):
        w = weight if angles is None else weight * angles[:, k:k + 1]
        for axis in range(3):
            total[:, axis] += np.bincount(faces[:, k], weights=w[:, axis], minlength=n_vert)
    normals, found = unit_vectors(total)
    used = np.bincount(faces.reshape(-1), minlength=n_vert) > 0
    if not found[used].all():
        return None
    normals[~used] = FALLBACK_NORMAL
    return VertexNormals(normals=normals, faces=faces,
                         source=np.arange(n_vert, dtype=np.int32), corners=faces.reshape(-1))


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

    Returns (K, 3) int rows (vertex, edge start, edge end), sorted; `tolerance` is
    relative to the edge's length. Vertices at one position are one point here (copies
    along UV seams, a triangle soup's, leave no crack), so only the edges of the mesh so
    joined that one face uses are compared, with the points at their ends: closed
    meshes cost almost nothing. Those meet through a uniform grid (each edge only the
    points in the cells along it): O(n log n) where edges are of like lengths.
    """
    vertices = validate.float_array("vertices", vertices, (None, 3), dtype=np.float64)
    faces = validate.index_array("faces", faces, (None, 3), vertices.shape[0])
    tolerance = validate.non_negative("tolerance", tolerance)
    positions, weld = np.unique(vertices, axis=0, return_inverse=True)
    weld = weld.reshape(-1)
    face_edges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    joined = np.sort(weld[face_edges], axis=1)
    proper = joined[:, 0] != joined[:, 1]
    unique, first, counts = np.unique(joined[proper], axis=0, return_index=True,
                                      return_counts=True)
    boundary = unique[counts == 1]             # as positions
    edge_ids = np.sort(face_edges[proper][first[counts == 1]], axis=1)  # the face's own
    if not len(boundary):
        return np.zeros((0, 3), np.int64)
    candidates = np.unique(boundary)
    points = positions[candidates]
    ends = positions[boundary]
    length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    reach = tolerance * length.max()  # how far off its edge a vertex may lie
    low = points.min(axis=0)
    span = float((points.max(axis=0) - low).max())
    # Cells about as large as an edge (at most 2**20 a side, so keys fit in int64) and at
    # least four times the reach: then a point near an edge lies in a cell met by a box
    # of side h / 2 + 2 reach around one of the edge's samples, h / 2 apart (below).
    h = max(float(np.median(length)), 4 * reach, span * 2.0 ** -20, 1e-300)
    dims = np.floor(span / h).astype(np.int64) + 2

    def keys(cells: np.ndarray) -> np.ndarray:
        return (cells[..., 0] * dims + cells[..., 1]) * dims + cells[..., 2]

    point_keys = keys(np.floor((points - low) / h).astype(np.int64))
    order = np.argsort(point_keys, kind="stable")
    sorted_keys = point_keys[order]
    corners = 2 * np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]) - 1
    rows = []
    step = 1 << 16  # edges at a time: bounded memory
    for start in range(0, len(boundary), step):
        a, b = ends[start:start + step, 0], ends[start:start + step, 1]
        n = np.ceil(2 * length[start:start + step] / h).astype(np.int64) + 1
        edge = np.repeat(np.arange(len(a)), n)
        t = (np.arange(edge.size) - np.repeat(np.cumsum(n) - n, n)) / np.maximum(n - 1, 1)[edge]
        sample = a[edge] + t[:, None] * (b - a)[edge] - low
        # the box of half-side h / 4 + reach around a sample spans at most two cells an
        # axis: its 8 corners' cells hold every point near that stretch of the edge
        cells = np.floor((sample[:, None, :] + corners * (h / 4 + reach)) / h).astype(np.int64)
        probe, probe_edge = keys(cells).reshape(-1), np.repeat(edge, 8)
        # each cell once per edge (neighbouring samples share most of theirs)
        by_cell = np.lexsort((probe, probe_edge))
        probe, probe_edge = probe[by_cell], probe_edge[by_cell]
        new = np.ones(probe.size, bool)
        new[1:] = (probe[1:] != probe[:-1]) | (probe_edge[1:] != probe_edge[:-1])
        probe, probe_edge = probe[new], probe_edge[new]
        lo = np.searchsorted(sorted_keys, probe, "left")
        hits = np.searchsorted(sorted_keys, probe, "right") - lo
        pair_edge = np.repeat(probe_edge, hits)
        pair_point = order[np.repeat(lo, hits) + np.arange(hits.sum())
                           - np.repeat(np.cumsum(hits) - hits, hits)]
        pa = a[pair_edge]
        ab = b[pair_edge] - pa
        length2 = (ab * ab).sum(axis=1)
        p = points[pair_point]
        s = ((p - pa) * ab).sum(axis=1) / np.maximum(length2, 1e-300)
        dist2 = ((p - pa - s[:, None] * ab) ** 2).sum(axis=1)
        on_edge = (s > 1e-9) & (s < 1 - 1e-9) & (dist2 <= tolerance ** 2 * length2)
        rows.append(np.column_stack([candidates[pair_point[on_edge]],
                                     start + pair_edge[on_edge]]))
    found = np.concatenate(rows)
    # each point found back as every vertex at it
    by_position = np.argsort(weld, kind="stable")
    lo = np.searchsorted(weld[by_position], found[:, 0], "left")
    copies = np.searchsorted(weld[by_position], found[:, 0], "right") - lo
    vertex = by_position[np.repeat(lo, copies) + np.arange(copies.sum())
                         - np.repeat(np.cumsum(copies) - copies, copies)]
    found = np.column_stack([vertex, edge_ids[np.repeat(found[:, 1], copies)]])
    return np.unique(found, axis=0) if len(found) else np.zeros((0, 3), np.int64)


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
