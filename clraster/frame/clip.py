"""Clip stage: snap vertices to fixed point, drop faces wholly outside the view, and
clip those crossing the near plane, w > 0 or the guard band, in homogeneous space.

The guard band keeps every projected vertex within GUARD_BAND_PX pixels of the
screen centre, which bounds the fixed-point coordinates the integer edge functions
see. Clipping is vectorized over all the
triangles that need it: each is a polygon of at most 3 + len(planes) vertices.

A vertex made by clipping carries its barycentric weights with respect to the
original triangle, so attributes are interpolated from the original vertices and
neighbours stay consistent. An edge crossing a plane is always cut from its inside
end towards its outside end, so two triangles sharing that edge compute bit-identical
new vertices and the mesh stays watertight.

Fixed point: screen coordinates carry modes.SUBPIXEL_BITS = 8 fractional bits. The
guard band keeps every snapped coordinate below 2**17 pixels, i.e. 2**25 fixed-point
units (int32), so an edge coefficient a = Yj - Yk is below 2**26 (int32) and an edge
constant c = Xj Yk - Xk Yj below 2**51; with pixel centres below 2**22 units (16384
pixels), a x + b y + c stays below 2**53: int64 never overflows.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import pyopencl as cl

from ..modes import DEPTH_CAP, SCREEN_VERTEX_DTYPE, SUBPIXEL

GUARD_BAND_PX = 2**16
# Points must stay strictly in front of the eye; this is far below any near plane.
MIN_W = 1e-20
# Above this magnitude a float64 cut point loses more than a fixed-point unit to
# cancellation (a + t (b - a) with |a| huge and the result small): such triangles
# are clipped in exact rational arithmetic instead.
EXACT_ABOVE = 2.0**30


def guard_band(height: int, width: int) -> tuple[float, float]:
    """(gx, gy): a clip-space point lies within the guard band where |x| <= gx w and
    |y| <= gy w."""
    return GUARD_BAND_PX * 2.0 / width, GUARD_BAND_PX * 2.0 / height


def clip_planes(height: int, width: int) -> np.ndarray:
    """(6, 5) rows (a, b, c, d, e): a point is inside where a x + b y + c z + d w + e >= 0."""
    gx, gy = guard_band(height, width)
    return np.array([
        [0.0, 0.0, 1.0, 1.0, 0.0],     # near: z >= -w
        [0.0, 0.0, 0.0, 1.0, -MIN_W],  # in front of the eye
        [-1.0, 0.0, 0.0, gx, 0.0],     # guard band, right
        [1.0, 0.0, 0.0, gx, 0.0],      # left
        [0.0, -1.0, 0.0, gy, 0.0],     # bottom of NDC (top of the image)
        [0.0, 1.0, 0.0, gy, 0.0],      # top of NDC
    ])


def plane_distances(pos: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Signed distances (..., P) of clip-space points (..., 4) to `planes` (P, 5)."""
    return pos @ planes[:, :4].T + planes[:, 4]


@dataclass(frozen=True)
class ClippedPieces:
    """Triangles cut out of the clipped polygons.

    pos: (P, 3, 4) float64 clip-space vertices of each piece, all inside every plane.
    weights: (P, 3, 3) float64, row k: barycentric weights of piece vertex k with
        respect to the vertices of the source triangle.
    source: (P,) int64 index of the source triangle in the input to `clip_triangles`.
    """

    pos: np.ndarray
    weights: np.ndarray
    source: np.ndarray


def clip_triangles(tri_pos: np.ndarray, planes: np.ndarray) -> ClippedPieces:
    """Clip triangles (M, 3, 4) against every plane and fan-triangulate what is left."""
    huge = np.abs(tri_pos).max(axis=(1, 2)) > EXACT_ABOVE
    if huge.any():
        fast = _clip_float(tri_pos[~huge], planes)
        exact = [_clip_exact(t, planes) for t in tri_pos[huge]]
        source = np.concatenate([np.flatnonzero(~huge)[fast.source]]
                                + [np.full(len(e[0]) // 3, i) for i, e in
                                   zip(np.flatnonzero(huge), exact)]).astype(np.int64)
        pos = np.concatenate([fast.pos] + [e[0].reshape(-1, 3, 4) for e in exact])
        weights = np.concatenate([fast.weights] + [e[1].reshape(-1, 3, 3) for e in exact])
        order = np.argsort(source, kind="stable")
        return ClippedPieces(pos=pos[order], weights=weights[order], source=source[order])
    return _clip_float(tri_pos, planes)


def _clip_exact(tri: np.ndarray, planes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One triangle clipped in rationals (float64 values convert exactly); the fan's
    vertices and weights come back rounded once to float64."""
    poly = [([Fraction(float(c)) for c in v], [Fraction(int(i == k)) for i in range(3)])
            for k, v in enumerate(tri)]
    for plane in planes:
        coef = [Fraction(float(c)) for c in plane]
        dist = [sum((c * x for c, x in zip(coef[:4], p)), coef[4]) for p, _ in poly]
        out = []
        for i, (p, w) in enumerate(poly):
            j = (i + 1) % len(poly)
            if dist[i] >= 0:
                out.append((p, w))
            if (dist[i] >= 0) != (dist[j] >= 0):
                (a, aw, da), (b, bw, db) = sorted(
                    [(p, w, dist[i]), (poly[j][0], poly[j][1], dist[j])],
                    key=lambda e: e[2] < 0)  # from the inside end
                t = da / (da - db)
                out.append(([x + t * (y - x) for x, y in zip(a, b)],
                            [x + t * (y - x) for x, y in zip(aw, bw)]))
        poly = out
        if not poly:
            break
    fans = [(poly[0], poly[k], poly[k + 1]) for k in range(1, len(poly) - 1)]
    pos = np.array([[[float(c) for c in v[0]] for v in f] for f in fans]).reshape(-1, 4)
    weights = np.array([[[float(c) for c in v[1]] for v in f] for f in fans]).reshape(-1, 3)
    return pos, weights


def _clip_float(tri_pos: np.ndarray, planes: np.ndarray) -> ClippedPieces:
    m = tri_pos.shape[0]
    cap = 3 + planes.shape[0]
    pos = np.zeros((m, cap, 4))
    wts = np.zeros((m, cap, 3))
    pos[:, :3] = tri_pos
    wts[:, :3] = np.eye(3)
    count = np.full(m, 3, dtype=np.int64)
    slot = np.arange(cap)
    for plane in planes:
        pos, wts, count = _clip_polygons(pos, wts, count, plane, slot)

    # Fan (0, k, k + 1) for k = 1 .. count - 2.
    fans = np.maximum(count - 2, 0)
    source = np.repeat(np.arange(m), fans)
    first = np.cumsum(fans) - fans
    k = np.arange(fans.sum()) - np.repeat(first, fans) + 1
    corners = np.stack([np.zeros_like(k), k, k + 1], axis=1)
    return ClippedPieces(pos=pos[source[:, None], corners],
                         weights=wts[source[:, None], corners],
                         source=source)


def _clip_polygons(pos, wts, count, plane, slot):
    """One Sutherland-Hodgman pass of every polygon against one plane."""
    m, cap = pos.shape[:2]
    valid = slot[None, :] < count[:, None]
    dist = plane_distances(pos, plane[None, :])[..., 0]
    nxt = (slot[None, :] + 1) % np.maximum(count[:, None], 1)
    pos_n = np.take_along_axis(pos, nxt[..., None], axis=1)
    wts_n = np.take_along_axis(wts, nxt[..., None], axis=1)
    dist_n = np.take_along_axis(dist, nxt, axis=1)
    inside, inside_n = dist >= 0, dist_n >= 0

    # Cut from the inside end towards the outside end (see the module docstring).
    from_cur = inside[..., None]
    a_pos, b_pos = np.where(from_cur, pos, pos_n), np.where(from_cur, pos_n, pos)
    a_w, b_w = np.where(from_cur, wts, wts_n), np.where(from_cur, wts_n, wts)
    d_in, d_out = np.where(inside, dist, dist_n), np.where(inside, dist_n, dist)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(d_in / (d_in - d_out), 0.0, 1.0)[..., None]
    cut_pos = a_pos + t * (b_pos - a_pos)
    cut_w = a_w + t * (b_w - a_w)

    keep = valid & inside
    cut = valid & (inside != inside_n)
    # Two candidate outputs per input vertex: itself, then the cut on its outgoing edge.
    out_pos = np.stack([pos, cut_pos], axis=2).reshape(m, 2 * cap, 4)
    out_w = np.stack([wts, cut_w], axis=2).reshape(m, 2 * cap, 3)
    out_ok = np.stack([keep, cut], axis=2).reshape(m, 2 * cap)
    order = np.argsort(~out_ok, axis=1, kind="stable")[:, :cap]
    new_count = out_ok.sum(axis=1)
    return (np.take_along_axis(out_pos, order[..., None], axis=1),
            np.take_along_axis(out_w, order[..., None], axis=1),
            new_count)


# Planes used only to discard triangles wholly outside the view (never to cut).
_VIEW_PLANES = np.array([
    [0.0, 0.0, -1.0, 1.0, 0.0],   # far: z <= w
    [-1.0, 0.0, 0.0, 1.0, 0.0],   # x <= w
    [1.0, 0.0, 0.0, 1.0, 0.0],    # x >= -w
    [0.0, -1.0, 0.0, 1.0, 0.0],   # y <= w
    [0.0, 1.0, 0.0, 1.0, 0.0],    # y >= -w
])


@dataclass(frozen=True)
class ScreenGeometry:
    """Snapped vertices and the faces the device setup turns into triangles.

    vertices: (V,) modes.SCREEN_VERTEX_DTYPE records of the N input vertices, then of
        the 3 vertices of each clipped piece: fixed-point screen x, y (y down, 8
        fractional bits), NDC z mapped to [0, 1] (at most modes.DEPTH_CAP) as a float64
        split in two float32 (depth_hi + depth_lo, so depth differences keep float64
        accuracy), and 1 / w. An input vertex outside a clip plane holds the point
        (0, 0, 0, 1) projected, the screen's centre: no face that setup keeps uses it.
        (A device buffer of the same records where the device projected the
        vertices: vertex.project_on_device.)
    faces: (T, 3) int32: the M input faces, then one per clipped piece.
    skip: (M,) uint8 where setup must drop an input face (wholly outside a plane, or
        replaced by its pieces), or None when it drops none.
    piece_orig: (P,) int32 input face of each piece; clip_weights: (P, 3, 3) float32,
        row k the weights of piece vertex k with respect to that input face.
    """

    vertices: np.ndarray | cl.Buffer
    faces: np.ndarray
    skip: np.ndarray | None
    piece_orig: np.ndarray
    clip_weights: np.ndarray
    # Pixel rows [first, end) holding every vertex, where the device holds them and the
    # box they came from says (vertex.project_on_device); None: see pixel_rows.
    rows: tuple[int, int] | None = None

    @classmethod
    def unclipped(cls, vertices: np.ndarray | cl.Buffer, faces: np.ndarray,
                  skip: np.ndarray | None = None, rows: tuple[int, int] | None = None
                  ) -> ScreenGeometry:
        """The geometry of a frame with nothing cut into pieces."""
        return cls(vertices, faces, skip, np.zeros(0, np.int32),
                   np.zeros((0, 3, 3), np.float32), rows)

    @property
    def n_input_faces(self) -> int:
        return self.faces.shape[0] - self.piece_orig.shape[0]

    def pixel_rows(self, height: int) -> tuple[int, int]:
        """Rows [first, end) of a `height`-row raster outside which no triangle covers a
        pixel centre, known without the device: `rows`, else the snapped vertices' rows
        where they are on the host, else every row."""
        if self.rows is not None:
            return self.rows
        if not isinstance(self.vertices, np.ndarray):
            return 0, height
        if not self.vertices.size:
            return 0, 0
        y = self.vertices["y"]
        return _row_span(float(y.min()) / SUBPIXEL, float(y.max()) / SUBPIXEL, height)


def _row_span(top: float, bottom: float, height: int) -> tuple[int, int]:
    """The rows [first, end) whose pixel centres may lie between `top` and `bottom`
    (pixels, y down), a row more each way, within the raster."""
    return max(0, math.floor(top) - 1), min(height, math.ceil(bottom) + 1)


def screen_vertices(x: np.ndarray, y: np.ndarray, depth: np.ndarray, inv_w: np.ndarray
                    ) -> np.ndarray:
    """ScreenGeometry's records of snapped x, y (int32), depth (float64, split here in
    two float32) and 1 / w."""
    out = np.zeros(len(x), SCREEN_VERTEX_DTYPE)
    out["x"], out["y"] = x, y
    out["depth_hi"] = depth
    out["depth_lo"] = depth - out["depth_hi"]
    out["inv_w"] = inv_w
    return out


def _project(pos: np.ndarray, height: int, width: int) -> np.ndarray:
    """Clip-space points (..., 4) with w > 0 as ScreenGeometry's vertex records."""
    with np.errstate(all="ignore"):
        inv_w = 1.0 / pos[..., 3]
        sx = (pos[..., 0] * inv_w + 1.0) * (0.5 * width * SUBPIXEL)
        sy = (1.0 - pos[..., 1] * inv_w) * (0.5 * height * SUBPIXEL)
        depth = np.minimum(pos[..., 2] * inv_w * 0.5 + 0.5, DEPTH_CAP)
    # Clipping keeps points inside the guard band (|coordinates| < 2**25); the clamp
    # only makes sure a point on its boundary can never cast out of the int32 range.
    limit = 2.0**26
    x = np.rint(np.clip(np.nan_to_num(sx), -limit, limit)).astype(np.int32)
    y = np.rint(np.clip(np.nan_to_num(sy), -limit, limit)).astype(np.int32)
    return screen_vertices(x, y, depth, inv_w)


def _outcodes(pos: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Per point, bit i set where it lies outside plane i (at most 16 planes)."""
    outside = plane_distances(pos, planes) < 0
    return np.packbits(outside, axis=1, bitorder="little").view("<u2")[:, 0] \
        if planes.shape[0] > 8 else np.packbits(outside, axis=1, bitorder="little")[:, 0]


def _all_inside(clip: np.ndarray, height: int, width: int) -> bool:
    """Whether every point lies inside every clip plane (clip_planes): the common case,
    decided in a few passes over the columns, without per-plane distances."""
    x, y, z, w = clip[:, 0], clip[:, 1], clip[:, 2], clip[:, 3]
    if not len(w) or w.min() < MIN_W or (z + w).min() < 0:
        return bool(len(w) == 0)
    gx, gy = guard_band(height, width)
    return bool((np.abs(x) <= gx * w).all() and (np.abs(y) <= gy * w).all())


# Slack a plane's value at a box's corners must have, relative to the sizes of the
# terms summed, before every point in the box counts as inside: a vertex's computed clip
# coordinates and tests err by a few units in the last place (about 1e-16 of those
# sizes), so this margin cannot let a vertex the per-vertex test rejects through.
BOX_INSIDE_MARGIN = 1e-9


def box_corners(bounds: np.ndarray) -> np.ndarray:
    """The eight corners of the box `bounds` ((2, 3): least and greatest corner) as
    homogeneous points (8, 4), w = 1."""
    corners = np.ones((8, 4))
    corners[:, :3] = [[bounds[i, axis] for axis, i in enumerate(pick)]
                      for pick in itertools.product((0, 1), repeat=3)]
    return corners


def box_screen(corners: np.ndarray, reach: float, view_proj: np.ndarray, height: int,
               width: int) -> tuple[int, int] | None:
    """For a box given by its box_corners and `reach`, the largest magnitude of their
    coordinates (1 at least: the homogeneous 1 counts): None unless every world point in
    it lies inside every clip plane (clip_planes), by a margin (then so does every
    vertex in it, without looking at one); else the rows [first, end) of a `height`-row
    raster outside which none of its points' pixels lie (ScreenGeometry.rows). A
    plane's value is affine in the world point, so its least over the box is at a
    corner; a projection maps the box to the hull of its corners' images, so their rows
    bound every vertex's. One product, then Python floats over eight points: a frame
    pays this (11 us warm; two passes over the box, per axis and then per corner, had
    cost 47)."""
    gx, gy = guard_band(height, width)
    # Bounds every plane's sum of |coefficient x coordinate|: the plane coefficients
    # are 0, 1 or a guard band.
    slack = BOX_INSIDE_MARGIN * max(1.0, gx, gy) * reach \
        * sum(map(abs, itertools.chain.from_iterable(view_proj.tolist())))
    heights = []
    for x, y, z, w in (corners @ view_proj.T).tolist():
        if not (z + w > slack and w - MIN_W > slack and gx * w - abs(x) > slack
                and gy * w - abs(y) > slack):
            return None
        heights.append(y / w)
    half = 0.5 * height
    return _row_span((1.0 - max(heights)) * half, (1.0 - min(heights)) * half, height)


def _project_inside(clip: np.ndarray, height: int, width: int):
    """_project for points known to lie inside the clip planes (finite, w > 0, within
    the guard band), with the same arithmetic in place: no clamping is needed."""
    inv_w = 1.0 / clip[:, 3]

    def snapped(column: np.ndarray, sign: float, scale: float) -> np.ndarray:
        t = column * inv_w
        if sign < 0:
            np.subtract(1.0, t, out=t)
        else:
            t += 1.0
        t *= scale
        return np.rint(t, out=t).astype(np.int32)

    depth = clip[:, 2] * inv_w
    depth *= 0.5
    depth += 0.5
    np.minimum(depth, DEPTH_CAP, out=depth)
    return screen_vertices(snapped(clip[:, 0], 1.0, 0.5 * width * SUBPIXEL),
                           snapped(clip[:, 1], -1.0, 0.5 * height * SUBPIXEL), depth, inv_w)


def screen_geometry(clip: np.ndarray, faces: np.ndarray, height: int, width: int
                    ) -> ScreenGeometry:
    """Snap the vertices; cull faces wholly outside a plane and clip those crossing one
    (only when some vertex lies outside a clip plane is anything per face done here)."""
    clip = clip.astype(np.float64, copy=False)
    if _all_inside(clip, height, width):
        # Setup culls what lies off the screen itself; nothing needs cutting.
        return ScreenGeometry.unclipped(_project_inside(clip, height, width), faces)
    planes = clip_planes(height, width)
    clip_mask = (1 << len(planes)) - 1
    code = _outcodes(clip, np.concatenate([planes, _VIEW_PLANES])).astype(np.uint16)
    outside_clip = (code & clip_mask) != 0
    safe = np.where(outside_clip[:, None], [0.0, 0.0, 0.0, 1.0], clip) \
        if outside_clip.any() else clip
    vertices = _project(safe, height, width)
    c0, c1, c2 = code[faces[:, 0]], code[faces[:, 1]], code[faces[:, 2]]
    culled = (c0 & c1 & c2) != 0                      # all three outside one plane
    needs_clip = (((c0 | c1 | c2) & clip_mask) != 0) & ~culled
    skip = (culled | needs_clip).astype(np.uint8)
    clipped = np.flatnonzero(needs_clip)
    if not clipped.size:
        return ScreenGeometry.unclipped(vertices, faces, skip)
    pieces = clip_triangles(clip[faces[clipped]], planes)
    n = len(clip)
    piece_faces = n + np.arange(3 * len(pieces.source), dtype=np.int32).reshape(-1, 3)
    return ScreenGeometry(
        vertices=np.concatenate([vertices, _project(pieces.pos.reshape(-1, 4), height, width)]),
        faces=np.concatenate([faces, piece_faces]), skip=skip,
        piece_orig=clipped[pieces.source].astype(np.int32),
        clip_weights=pieces.weights.astype(np.float32))
