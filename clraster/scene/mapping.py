"""Texture-coordinate mappings: projections and two-part (S-, then O-) mapping.

Two-part mapping (Bier and Sloan 1986): the texture lies on a simple intermediate
surface (S-mapping: a plane, a box, a cylinder or a sphere, each with its own (s, t)
parametrization); a point P of the object, with normal N, takes the texture
coordinates of the point Q where a ray from P meets that surface (O-mapping):

- "reflected": the eye ray reflected at P about N;
- "normal": along N;
- "centroid": along the line from the object's centroid through P;
- "surface_normal": along the intermediate surface's own normal (for a plane its
  normal, for a cylinder the radius through P, for a sphere the line from its centre,
  for a box the axis of the face P lies nearest in the box's scaled coordinates).

Q is the first hit at or ahead of P along the ray, else the nearest hit behind it;
a ray that meets the surface nowhere falls back to "surface_normal". The four plain
projections are the surface_normal O-mapping of each surface: "planar",
"box", "cylindrical", "spherical".

The frame of a surface: `axis` (unit; the plane's normal, the cylinder's and
sphere's axis, the box's up), `reference` (made perpendicular to the axis; angle
zero of the cylinder and sphere) and third = axis x reference. Parametrizations:

- plane: s = 1/2 + (Q - c).third / size[0], t = 1/2 + (Q - c).reference / size[1];
- cylinder: s = angle / 2 pi (from reference towards third), t = 1/2 - height / h;
- sphere: s as the cylinder, t = polar angle from the axis / pi;
- box (edges size along third, axis, reference): each face maps the whole texture,
  s to the right and t down as seen from outside the face.

This module evaluates mappings on the host in float64 (per vertex, and as the
oracle for the kernels' per-pixel version in kernels/mapping.h).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..modes import RAYS, SURFACES

PROJECTIONS = {"planar": "plane", "box": "box", "cylindrical": "cylinder", "spherical": "sphere"}
# Box faces (axis index in (third, axis, reference) coordinates, sign) -> the local
# coordinate and sign that run along s (right) and t (down) seen from outside.
BOX_FACES = {
    (0, 1): ((2, -1), (1, -1)), (0, -1): ((2, 1), (1, -1)),
    (1, 1): ((0, 1), (2, 1)), (1, -1): ((0, 1), (2, -1)),
    (2, 1): ((0, 1), (1, -1)), (2, -1): ((0, -1), (1, -1)),
}


@dataclass(frozen=True)
class Mapping:
    """Where texture coordinates come from, in the mesh's object space.

    surface: the intermediate surface ("plane", "box", "cylinder", "sphere").
    ray: the O-mapping ("reflected", "normal", "centroid", "surface_normal").
    center, axis, reference: the surface's frame (see the module docstring).
    radius: cylinder and sphere. height: the cylinder's t span along the axis.
    size: plane (s extent, t extent, unused); box edge lengths (third, axis, reference).
    centroid: the start of the "centroid" ray; None uses the mesh's area centroid.
    per_pixel: evaluate per pixel in the kernel (exact, with analytic derivatives),
        or per vertex on the host (interpolated; seams are split, poles fixed).
    Partial surfaces, so a texture covers part of one (the wrap mode decides the rest):
    angle_range: degrees around the axis, from `reference`, that s spans from 0 to 1
        (cylinder and sphere; 0 <= start < end <= 360).
    height_range: (low, high) along the axis, from `center`, that t spans from 1 to 0
        (cylinder; None: the whole `height`).
    latitude_range: (south, north) degrees that t spans from 1 to 0 (sphere).
    """

    surface: str = "sphere"
    ray: str = "surface_normal"
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    reference: tuple[float, float, float] = (0.0, 0.0, 1.0)
    radius: float = 1.0
    height: float = 2.0
    size: tuple[float, float, float] = (2.0, 2.0, 2.0)
    centroid: tuple[float, float, float] | None = None
    per_pixel: bool = True
    angle_range: tuple[float, float] = (0.0, 360.0)
    height_range: tuple[float, float] | None = None
    latitude_range: tuple[float, float] = (-90.0, 90.0)

    def __post_init__(self) -> None:
        validate.choice("mapping.surface", self.surface, SURFACES)
        validate.choice("mapping.ray", self.ray, RAYS)
        for name in ("center", "axis", "reference", "size"):
            object.__setattr__(self, name,
                               validate.vector(f"mapping.{name}", getattr(self, name), 3))
        if self.centroid is not None:
            object.__setattr__(self, "centroid",
                               validate.vector("mapping.centroid", self.centroid, 3))
        object.__setattr__(self, "radius", validate.positive("mapping.radius", self.radius))
        object.__setattr__(self, "height", validate.positive("mapping.height", self.height))
        for i, v in enumerate(self.size):
            validate.positive(f"mapping.size[{i}]", v)
        if not isinstance(self.per_pixel, bool):
            raise TypeError(f"mapping.per_pixel: expected true or false, got {self.per_pixel!r}")
        self._check_ranges()
        a = np.asarray(self.axis)
        r = np.asarray(self.reference)
        if np.linalg.norm(a) == 0:
            raise ValueError("mapping.axis: must not be the zero vector")
        a = a / np.linalg.norm(a)
        r = r - a * (r @ a)
        if np.linalg.norm(r) < 1e-9 * max(np.linalg.norm(self.reference), 1e-300):
            raise ValueError("mapping.reference: must not be parallel to mapping.axis")

    def _check_ranges(self) -> None:
        ranges = {"angle_range": (self.angle_range, (0.0, 360.0), ("cylinder", "sphere")),
                  "latitude_range": (self.latitude_range, (-90.0, 90.0), ("sphere",)),
                  "height_range": (self.height_range, None, ("cylinder",))}
        for name, (value, whole, surfaces) in ranges.items():
            if value is None:
                continue
            lo, hi = validate.vector(f"mapping.{name}", value, 2)
            object.__setattr__(self, name, (lo, hi))
            if whole is not None and not whole[0] <= lo < hi <= whole[1]:
                raise ValueError(f"mapping.{name}: {value!r} must be (start, end) with "
                                 f"{whole[0]:g} <= start < end <= {whole[1]:g}")
            if whole is None and not lo < hi:
                raise ValueError(f"mapping.{name}: {value!r} must be (low, high), low < high")
            if self.surface not in surfaces and (lo, hi) != whole:
                raise ValueError(f"mapping.{name}: applies to {' and '.join(surfaces)} "
                                 f"mappings, not to a {self.surface}")

    def st_matrix(self) -> np.ndarray:
        """(2, 3): the affine map of the surface's own (s, t) onto the texture that the
        ranges ask for (the identity for whole surfaces)."""
        a0, a1 = (np.asarray(self.angle_range) / 360.0 if self.surface in ("cylinder",
                                                                           "sphere")
                  else (0.0, 1.0))
        t0, t1 = 0.0, 1.0
        if self.surface == "cylinder" and self.height_range is not None:
            lo, hi = self.height_range   # t = 0.5 - z / height runs down the axis
            t0, t1 = 0.5 - hi / self.height, 0.5 - lo / self.height
        elif self.surface == "sphere":
            south, north = self.latitude_range  # t = (90 - latitude) / 180
            t0, t1 = (90.0 - north) / 180.0, (90.0 - south) / 180.0
        return np.array([[1.0 / (a1 - a0), 0.0, -a0 / (a1 - a0)],
                         [0.0, 1.0 / (t1 - t0), -t0 / (t1 - t0)]])

    @classmethod
    def projection(cls, kind: str, **params: object) -> Mapping:
        """A plain projection: "planar", "box", "cylindrical" or "spherical"."""
        validate.choice("projection", kind, PROJECTIONS)
        return cls(surface=PROJECTIONS[kind], ray="surface_normal", **params)

    @property
    def in_kernel(self) -> bool:
        """Whether the shading kernel maps per pixel: `per_pixel`, unless the mapping is
        affine in object space (a planar projection along its own normal), whose
        per-vertex coordinates interpolated perspective-correctly are exact: those take
        the per-vertex path (textured in vectors, not pixel by pixel)."""
        return self.per_pixel and not (self.surface == "plane" and self.ray == "surface_normal")

    @property
    def periodic_s(self) -> bool:
        """Whether s wraps around (cylinder and sphere): vertex UVs need seam splits."""
        return self.surface in ("cylinder", "sphere")

    def frame(self) -> np.ndarray:
        """(3, 3) rows: third, axis, reference (orthonormal)."""
        a = np.asarray(self.axis) / np.linalg.norm(self.axis)
        r = np.asarray(self.reference) - a * (np.asarray(self.reference) @ a)
        r /= np.linalg.norm(r)
        return np.stack([np.cross(a, r), a, r])


def map_points(mapping: Mapping, points: np.ndarray, normals: np.ndarray, *,
               eye: np.ndarray | None = None, centroid: np.ndarray | None = None
               ) -> np.ndarray:
    """(s, t) (K, 2) float64 of object-space points (K, 3) with unit normals (K, 3).

    eye: the eye in object space ("reflected" needs it); centroid: where the
    "centroid" ray starts (mapping.centroid overrides it).
    """
    return apply_st(mapping.st_matrix(), _map(mapping, points, normals, eye, centroid)[0])


def apply_st(matrix: np.ndarray, st: np.ndarray) -> np.ndarray:
    """(s, t) points (..., 2) through a (2, 3) affine map."""
    return st @ matrix[:, :2].T + matrix[:, 2]


def compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """The (2, 3) affine map `outer` after `inner`."""
    return outer[:, :2] @ inner + np.array([[0, 0, outer[0, 2]], [0, 0, outer[1, 2]]])


def _map(mapping, points, normals, eye, centroid):
    """(s, t) and whether each hit lies on the axis of a cylinder or sphere (a pole,
    where s is undefined)."""
    v = _hits(mapping, points, normals, eye, centroid)
    frame = mapping.frame()
    across = np.hypot(v @ frame[0], v @ frame[2])
    on_axis = mapping.periodic_s & (across <= 1e-9 * np.maximum(np.abs(v).max(axis=1), 1e-300))
    return _parametrize(mapping, v, frame), on_axis


def _hits(mapping, points, normals, eye, centroid) -> np.ndarray:
    """Where each point's ray meets the intermediate surface, relative to its centre."""
    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    frame = mapping.frame()
    c = np.asarray(mapping.center)
    direction = _ray_direction(mapping, p, n, frame, eye, centroid)
    q = _intersect(mapping, p, direction, frame)
    missed = ~np.isfinite(q).all(axis=1)
    if missed.any():
        fallback = _ray_direction(mapping, p[missed], n[missed], frame, eye, centroid,
                                  ray="surface_normal")
        q[missed] = _intersect(mapping, p[missed], fallback, frame)
        still = ~np.isfinite(q).all(axis=1)
        q[still] = p[still]  # a point at the very centre: any finite answer will do
    return q - c


@dataclass(frozen=True)
class SplitUV:
    """Per-vertex texture coordinates with vertices split where faces disagree.

    uv: (K, 2); faces: (M, 3) into them; source: (K,) input vertex of each.
    """

    uv: np.ndarray
    faces: np.ndarray
    source: np.ndarray


def vertex_uv(mapping: Mapping, vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray,
              *, eye: np.ndarray | None = None, centroid: np.ndarray | None = None
              ) -> SplitUV:
    """Per-vertex mapping, split so no face interpolates across the s = 0 / 1 seam of
    a cylinder or sphere, with pole vertices given, per face, the mean s of the face's
    other corners (the pole itself has no longitude), and, on a box, each face's
    corners projected onto the box face its centre maps to (a corner of the box
    belongs to three faces)."""
    st, on_axis = _map(mapping, vertices, normals, eye, centroid)
    corner = st[faces]                                  # (M, 3, 2)
    if mapping.surface == "box":
        frame = mapping.frame()
        centre_hit = _hits(mapping, vertices[faces].mean(axis=1),
                           normals[faces].mean(axis=1), eye, centroid)
        corner_hit = _hits(mapping, vertices[faces].reshape(-1, 3),
                           normals[faces].reshape(-1, 3), eye, centroid)
        corner = _parametrize(mapping, corner_hit, frame,
                              box_face=np.repeat(_box_face(mapping, centre_hit, frame), 3,
                                                 axis=0)).reshape(-1, 3, 2)
    if mapping.periodic_s:
        s = corner[..., 0]
        pole = on_axis[faces]
        s_valid = np.where(pole, np.nan, s)
        with np.errstate(invalid="ignore"):
            spread = np.nanmax(s_valid, axis=1) - np.nanmin(s_valid, axis=1)
        straddles = np.nan_to_num(spread, nan=0.0) > 0.5
        s = np.where(straddles[:, None] & (s < 0.5), s + 1.0, s)
        others = np.where(pole, np.nan, s)
        with np.errstate(invalid="ignore"):
            mean = np.nanmean(np.where(pole.all(axis=1, keepdims=True), s, others), axis=1)
        corner[..., 0] = np.where(pole, mean[:, None], s)
    corner = apply_st(mapping.st_matrix(), corner)  # ranges after the seams are settled
    keys = np.concatenate([faces.reshape(-1, 1).astype(np.float64),
                           corner.reshape(-1, 2)], axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    return SplitUV(uv=unique[:, 1:], faces=inverse.reshape(-1, 3).astype(np.int32),
                   source=unique[:, 0].astype(np.int32))


def _ray_direction(mapping, p, n, frame, eye, centroid, ray=None) -> np.ndarray:
    ray = ray or mapping.ray
    if ray == "reflected":
        if eye is None:
            raise ValueError("mapping: the reflected ray needs the eye position")
        incident = _unit(p - np.asarray(eye, np.float64))
        return incident - 2 * (incident * n).sum(axis=1, keepdims=True) * n
    if ray == "normal":
        return n
    if ray == "centroid":
        start = mapping.centroid if mapping.centroid is not None else centroid
        if start is None:
            raise ValueError("mapping: the centroid ray needs the object's centroid")
        return _unit(p - np.asarray(start, np.float64))
    v = p - np.asarray(mapping.center)
    if mapping.surface == "plane":
        return np.broadcast_to(frame[1], p.shape).copy()
    if mapping.surface == "cylinder":
        return _unit(v - np.outer(v @ frame[1], frame[1]))
    if mapping.surface == "sphere":
        return _unit(v)
    local = (v @ frame.T) / (np.asarray(mapping.size) / 2)
    k = np.argmax(np.abs(local), axis=1)
    sign = np.sign(local[np.arange(len(p)), k])
    sign[sign == 0] = 1.0
    return frame[k] * sign[:, None]


def _unit(v: np.ndarray) -> np.ndarray:
    """Unit vectors; a zero vector stays zero (its ray misses, and falls back)."""
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(length > 0, v / np.where(length > 0, length, 1.0), 0.0)


def _pick_root(t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """The first root at or ahead of the start (t >= 0), else the nearest behind."""
    lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
    return np.where(lo >= 0, lo, np.where(hi >= 0, hi, hi))


def _intersect(mapping, p, d, frame) -> np.ndarray:
    """Hit points Q (K, 3); NaN rows where the ray's line misses the surface."""
    c = np.asarray(mapping.center)
    v = p - c
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # slab method: inf is fine
        if mapping.surface == "plane":
            t = ((c - p) @ frame[1]) / (d @ frame[1])
        elif mapping.surface == "box":
            half = np.asarray(mapping.size) / 2
            lv, ld = v @ frame.T, d @ frame.T
            t_a, t_b = (-half - lv) / ld, (half - lv) / ld
            near = np.nanmax(np.minimum(t_a, t_b), axis=1)
            far = np.nanmin(np.maximum(t_a, t_b), axis=1)
            t = np.where(near <= far, _pick_root(near, far), np.nan)
        else:
            vq, dq = v, d
            if mapping.surface == "cylinder":  # only the part across the axis counts
                vq = v - np.outer(v @ frame[1], frame[1])
                dq = d - np.outer(d @ frame[1], frame[1])
            a = (dq * dq).sum(axis=1)
            b = 2 * (vq * dq).sum(axis=1)
            cc = (vq * vq).sum(axis=1) - mapping.radius**2
            disc = b * b - 4 * a * cc
            root = np.sqrt(disc)
            t = np.where(disc >= 0, _pick_root((-b - root) / (2 * a), (-b + root) / (2 * a)),
                         np.nan)
        q = p + t[:, None] * d
    q[~np.isfinite(q).all(axis=1)] = np.nan
    return q


def _box_face(mapping, v, frame) -> np.ndarray:
    """(K, 2) face (axis index, sign) of box points relative to the centre."""
    local = (v @ frame.T) / (np.asarray(mapping.size) / 2)
    k = np.argmax(np.abs(local), axis=1)
    sign = np.where(local[np.arange(len(v)), k] >= 0, 1, -1)
    return np.column_stack([k, sign])


def _parametrize(mapping, v, frame, box_face: np.ndarray | None = None) -> np.ndarray:
    """(s, t) of surface points, given relative to the centre (K, 3). On a box,
    `box_face` (K, 2) can impose the face instead of the nearest one."""
    x, y, z = v @ frame[2], v @ frame[0], v @ frame[1]  # reference, third, axis
    if mapping.surface == "plane":
        return np.column_stack([0.5 + y / mapping.size[0], 0.5 + x / mapping.size[1]])
    if mapping.surface in ("cylinder", "sphere"):
        s = np.mod(np.arctan2(y, x) / (2 * np.pi), 1.0)
        if mapping.surface == "cylinder":
            return np.column_stack([s, 0.5 - z / mapping.height])
        return np.column_stack([s, np.arctan2(np.hypot(x, y), z) / np.pi])
    local = (v @ frame.T) / (np.asarray(mapping.size) / 2)
    k, sign = (box_face if box_face is not None else _box_face(mapping, v, frame)).T
    st = np.empty((len(v), 2))
    for (axis, face_sign), ((su, ss), (tu, ts)) in BOX_FACES.items():
        on = (k == axis) & (sign == face_sign)
        st[on, 0] = 0.5 + 0.5 * ss * local[on, su]
        st[on, 1] = 0.5 + 0.5 * ts * local[on, tu]
    return st
