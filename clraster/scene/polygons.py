"""Polygons as the shading methods define them, kept beside their triangles.

A mesh read from a file with faces of four or more vertices keeps them: normals are
averaged per polygon (each once, its normal by Newell's method), and the triangles
the rasterizer draws come from a triangulation that is right for convex, concave and
slightly non-planar polygons (ear clipping, through mapbox_earcut, in the polygon's
best-fit plane).
"""

from __future__ import annotations

from dataclasses import dataclass

import mapbox_earcut
import numpy as np


@dataclass(frozen=True)
class Polygons:
    """P polygons of K corners in all.

    corners: (K,) int32 the vertex of each corner, polygon after polygon, in order.
    offsets: (P + 1,) int32 polygon p's corners are corners[offsets[p]:offsets[p + 1]].
    face_corners: (M, 3) int32 each triangle's vertices as corners of its polygon
        (corners[face_corners] are the mesh's faces).
    """

    corners: np.ndarray
    offsets: np.ndarray
    face_corners: np.ndarray

    @classmethod
    def of_triangles(cls, faces: np.ndarray) -> Polygons:
        """Each triangle a polygon of its own."""
        m = len(faces)
        return cls(corners=np.ascontiguousarray(faces, np.int32).reshape(-1),
                   offsets=np.arange(0, 3 * m + 1, 3, dtype=np.int32),
                   face_corners=np.arange(3 * m, dtype=np.int32).reshape(m, 3))

    @property
    def face_polygon(self) -> np.ndarray:
        """(M,) the polygon each triangle belongs to."""
        return (np.searchsorted(self.offsets, self.face_corners[:, 0], side="right") - 1
                ).astype(np.int32)

    @property
    def polygon_of_corner(self) -> np.ndarray:
        """(K,) the polygon each corner belongs to."""
        return np.repeat(np.arange(len(self.offsets) - 1), np.diff(self.offsets))

    def neighbours(self) -> tuple[np.ndarray, np.ndarray]:
        """(K,) each corner's next and previous corner around its polygon."""
        k = np.arange(len(self.corners))
        start = np.repeat(self.offsets[:-1], np.diff(self.offsets))
        size = np.repeat(np.diff(self.offsets), np.diff(self.offsets))
        local = k - start
        return start + (local + 1) % size, start + (local - 1) % size


def newell_normals(vertices: np.ndarray, polygons: Polygons) -> np.ndarray:
    """(P, 3) each polygon's Newell normal: the sum of p_i x p_(i+1) over its corners,
    twice its (projected) area long, pointing along its counter-clockwise winding."""
    nxt, _ = polygons.neighbours()
    p = vertices[polygons.corners]
    terms = np.cross(p, vertices[polygons.corners[nxt]])
    owner = polygons.polygon_of_corner
    return np.stack([np.bincount(owner, weights=terms[:, i],
                                 minlength=len(polygons.offsets) - 1) for i in range(3)], 1)


def triangulate(vertices: np.ndarray, polygons: list[list[int]], where: str = "polygons"
                ) -> tuple[np.ndarray, Polygons]:
    """Triangles (M, 3) of polygons given as lists of vertex indices, and the Polygons
    record. Quads are split vectorized (at the reflex corner if concave); larger
    polygons go through ear clipping in their best-fit plane. A polygon that cannot be
    triangulated (self-intersecting, or degenerate: no area) is an error naming it."""
    sizes = np.array([len(p) for p in polygons], np.int64)
    corners = np.fromiter((v for p in polygons for v in p), np.int32, count=int(sizes.sum()))
    return triangulate_corners(vertices, corners, sizes, where)


def triangulate_corners(vertices: np.ndarray, corners: np.ndarray, sizes: np.ndarray,
                        where: str = "polygons") -> tuple[np.ndarray, Polygons]:
    """triangulate() of polygons given as their corners' vertices one after another
    (`corners`, int32) and each polygon's corner count (`sizes`)."""
    if (sizes < 3).any():
        bad = int(np.argmax(sizes < 3))
        raise ValueError(f"{where}: polygon {bad} has {sizes[bad]} vertices; at least 3 needed")
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32)
    record = Polygons(corners, offsets, np.zeros((0, 3), np.int32))
    normals = newell_normals(vertices, record)
    length = np.linalg.norm(normals, axis=1)
    scale = np.maximum(np.abs(vertices).max(initial=0.0), 1e-300) ** 2
    flat = length <= 1e-12 * scale
    if flat.any():
        bad = int(np.argmax(flat))
        raise ValueError(f"{where}: polygon {bad} is degenerate (no area) and cannot be "
                         "triangulated")
    unit = normals / length[:, None]
    pieces = [np.zeros((0, 3), np.int64)]
    triangles = sizes == 3
    pieces.append(offsets[:-1][triangles, None] + np.arange(3))
    pieces.append(_quads(vertices, corners, offsets, unit, sizes == 4))
    for p in np.flatnonzero(sizes > 4):
        pieces.append(offsets[p] + _ear_clip(vertices[corners[offsets[p]:offsets[p + 1]]],
                                             unit[p], p, where))
    face_corners = np.concatenate(pieces).astype(np.int32)
    # the triangles in polygon order (the file's face order)
    owner = np.searchsorted(offsets, face_corners[:, 0], side="right")
    face_corners = face_corners[np.argsort(owner, kind="stable")]
    return corners[face_corners], Polygons(corners, offsets, face_corners)


def _quads(vertices, corners, offsets, unit, chosen) -> np.ndarray:
    """Quads split along the diagonal from a reflex corner (a concave quad has one);
    a convex quad from corner 0."""
    q = offsets[:-1][chosen]
    if not q.size:
        return np.zeros((0, 3), np.int64)
    idx = q[:, None] + np.arange(4)
    p = vertices[corners[idx]]                               # (Q, 4, 3)
    turn = np.cross(p - np.roll(p, 1, axis=1), np.roll(p, -1, axis=1) - p)
    reflex = (turn * unit[chosen][:, None, :]).sum(axis=2) < 0
    start = np.where(reflex.any(axis=1), np.argmax(reflex, axis=1), 0)
    local = (start[:, None] + np.array([[0, 1, 2], [0, 2, 3]]).reshape(1, 6)) % 4
    return (q[:, None] + local).reshape(-1, 3)


def _ear_clip(points: np.ndarray, normal: np.ndarray, index: int, where: str) -> np.ndarray:
    """Triangles (n - 2, 3) of one polygon, as its local corner numbers, wound as the
    polygon is: ear clipping in the plane across its Newell normal."""
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    flat = np.column_stack([points @ u, points @ v])
    tris = np.asarray(mapbox_earcut.triangulate_float64(flat, np.array([len(points)],
                                                                       np.uint32)))
    tris = tris.reshape(-1, 3)
    if len(tris) != len(points) - 2:
        raise ValueError(f"{where}: polygon {index} is self-intersecting and cannot be "
                         "triangulated")
    a, b, c = (flat[tris[:, i]] for i in range(3))
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    return np.where(area[:, None] < 0, tris[:, [0, 2, 1]], tris)  # counter-clockwise


def corner_angles(vertices: np.ndarray, polygons: Polygons) -> np.ndarray:
    """(K,) each corner's interior angle between its two polygon edges."""
    nxt, prev = polygons.neighbours()
    p = vertices[polygons.corners]
    e1 = vertices[polygons.corners[nxt]] - p
    e2 = vertices[polygons.corners[prev]] - p
    cos = (e1 * e2).sum(axis=1) / np.maximum(
        np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1), 1e-300)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def mirror_order(polygons: Polygons) -> np.ndarray:
    """(K,) where each corner goes when every polygon is wound the other way (c0,
    c_n-1, ..., c1): corner i of a polygon becomes corner n - i. The map is its own
    inverse, so it also says which corner each new one was."""
    sizes = np.diff(polygons.offsets)
    start = np.repeat(polygons.offsets[:-1], sizes)
    size = np.repeat(sizes, sizes)
    return start + (size - (np.arange(len(polygons.corners)) - start)) % size


def mirrored(polygons: Polygons) -> Polygons:
    """Polygons wound the other way, as `place` flips a mirrored mesh's triangles."""
    moved = mirror_order(polygons)
    return Polygons(corners=polygons.corners[moved], offsets=polygons.offsets,
                    face_corners=moved[polygons.face_corners][:, [0, 2, 1]].astype(np.int32))
