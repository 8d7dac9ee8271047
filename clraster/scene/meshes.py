"""Triangle meshes: loaded through trimesh, or made procedurally with texture coordinates.

Texture coordinates follow OpenImageIO: s along the image's columns, t along its
rows with t = 0 at the top row. OBJ's v points up, so loaded UVs become t = 1 - v.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from .. import validate
from .normals import unit_vectors
from .polygons import Polygons, mirrored
from .textures import srgb_to_linear


@dataclass(frozen=True)
class MeshData:
    """Geometry of one mesh in its own (object) space.

    vertices: (N, 3) float64. faces: (M, 3) int32, counter-clockwise seen from outside.
    normals: (N, 3) float64 from the file, or None (then they are computed).
    uv: (N, 2) float64 texture coordinates (s, t), or None.
    colors: (N, 3) float64 linear RGB vertex colours, >= 0, or None; they multiply the
        material's base colour in every shading mode. (N, 4) RGBA is taken too: its
        fourth column becomes `alpha` (unless alpha is given as well).
    polygons: the polygons `faces` triangulate (a file's quads and larger faces), or
        None when the faces are the mesh's own triangles; normals average polygons.
    tangents: (N, 4) float64 from the file (glTF's TANGENT): xyz along the texture's s,
        w = +1 or -1 the handedness (bitangent = w * normal x tangent), or None (then a
        normal map's are made from the UVs, scene/normals.py vertex_tangents).
    alpha: (N,) float64 vertex alpha in [0, 1] (the alpha of RGBA vertex colours), or
        None; it multiplies the opacity of a transparent (alpha_mode "blend")
        material, interpolated across each face as the colours are.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uv: np.ndarray | None = None
    colors: np.ndarray | None = None
    polygons: Polygons | None = None
    tangents: np.ndarray | None = None
    alpha: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.vertices).shape[0] if np.ndim(self.vertices) == 2 else 0
        object.__setattr__(self, "vertices", validate.float_array(
            "vertices", self.vertices, (None, 3), dtype=np.float64))
        object.__setattr__(self, "faces", validate.index_array(
            "faces", self.faces, (None, 3), n))
        for name, width in (("normals", 3), ("uv", 2), ("tangents", 4)):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, validate.float_array(
                    name, value, (n, width), dtype=np.float64, finite=False))
        if self.polygons is not None and not (
                isinstance(self.polygons, Polygons)
                and self.polygons.face_corners.shape == self.faces.shape
                and np.array_equal(self.polygons.corners[self.polygons.face_corners],
                                   self.faces)):
            raise ValueError("polygons: must be the Polygons the faces triangulate "
                             "(corners[face_corners] == faces)")
        if self.colors is not None:
            rgba = np.ndim(self.colors) == 2 and np.shape(self.colors)[1] == 4
            colors = validate.float_array("colors", self.colors, (n, 4 if rgba else 3),
                                          dtype=np.float64)
            if rgba:
                colors, alpha = colors[:, :3], colors[:, 3]
                if self.alpha is None:
                    object.__setattr__(self, "alpha", alpha)
            if colors.size and colors.min() < 0:
                raise ValueError(f"colors: vertex colours must be >= 0, found {colors.min()}")
            object.__setattr__(self, "colors", colors)
        if self.alpha is not None:
            alpha = validate.float_array("alpha", self.alpha, (n,), dtype=np.float64)
            if alpha.size and not (alpha.min() >= 0 and alpha.max() <= 1):
                raise ValueError(f"alpha: vertex alpha must lie in [0, 1], found "
                                 f"{alpha.min()} to {alpha.max()}")
            object.__setattr__(self, "alpha", alpha)

    def transformed(self, matrix: np.ndarray) -> MeshData:
        """This mesh moved by a 4x4 affine matrix (normals by its inverse transpose)."""
        vertices, faces, normals = place(np.asarray(matrix, dtype=np.float64), self.vertices,
                                         self.faces, self.normals)
        polygons = self.polygons
        if polygons is not None and faces is not self.faces:  # a mirror flipped the winding
            polygons = mirrored(polygons)
        return MeshData(vertices, faces, normals, self.uv, self.colors, polygons,
                        moved_tangents(np.asarray(matrix, dtype=np.float64), self.tangents),
                        self.alpha)


def place(matrix: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
          normals: np.ndarray | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Vertices, faces and unit normals moved by a 4x4 affine matrix: normals by its
    inverse transpose, the winding flipped where the matrix mirrors."""
    moved = vertices @ matrix[:3, :3].T + matrix[:3, 3]
    if np.linalg.det(matrix[:3, :3]) < 0:  # a mirror flips the winding
        faces = faces[:, [0, 2, 1]]
    if normals is not None:
        normals, _ = unit_vectors(normals @ np.linalg.inv(matrix)[:3, :3])
    return moved, faces, normals


def moved_tangents(matrix: np.ndarray, tangents: np.ndarray | None) -> np.ndarray | None:
    """(N, 4) tangents moved by a 4x4 affine matrix: directions on the surface move with
    the matrix itself (normals by its inverse transpose), and a mirror flips the
    handedness w, since the normal x tangent it multiplies turns the other way."""
    if tangents is None:
        return None
    xyz, _ = unit_vectors(tangents[:, :3] @ matrix[:3, :3].T)
    return np.column_stack([xyz, tangents[:, 3] * np.sign(np.linalg.det(matrix[:3, :3]))])


def load_mesh(path: str | Path) -> MeshData:
    """A mesh file (OBJ, PLY, STL, glTF/GLB, ...) through trimesh, keeping UVs and normals.

    A file holding several objects is flattened with each object's transform. OBJ
    files are read by scene/obj.py (in bulk: millions of vertices in seconds), faces of
    four or more vertices kept as polygons (trimesh splits them into fans, which fills
    concave polygons wrong).
    """
    from .obj import read_obj  # obj.py makes MeshData: imported here, not at the top

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    try:
        if path.suffix.lower() == ".obj":
            return read_obj(path)
        try:
            loaded = trimesh.load(path, process=False)
        except Exception as exc:
            raise ValueError(f"{path}: cannot be read as a mesh ({exc})") from exc
        parts = _parts(loaded, path)
    except (ValueError, TypeError) as exc:  # the mesh's own checks: name the file
        message = str(exc)
        raise type(exc)(message if message.startswith(str(path)) else f"{path}: {message}"
                        ) from None
    if not parts:
        raise ValueError(f"{path}: holds no triangle mesh")
    return parts[0] if len(parts) == 1 else concatenate(parts)


def _parts(loaded: object, path: Path) -> list[MeshData]:
    """The triangle meshes trimesh read, each in the file's frame."""
    if isinstance(loaded, trimesh.Scene):
        # Walk the scene graph rather than Scene.dump(), which drops file normals.
        parts = []
        for node in loaded.graph.nodes_geometry:
            matrix, name = loaded.graph[node]
            geom = loaded.geometry[name]
            if isinstance(geom, trimesh.Trimesh):
                parts.append(from_trimesh(geom, path).transformed(matrix))
        return parts
    if isinstance(loaded, trimesh.Trimesh):
        return [from_trimesh(loaded, path)]
    return []


def from_trimesh(mesh: trimesh.Trimesh, path: Path) -> MeshData:
    """A trimesh mesh as MeshData: the file's own normals only, UVs with t running down,
    vertex colours in linear light (`path` names the file in errors and decides how its
    colours are encoded)."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"{path}: face indices out of range (the file is malformed)")
    # trimesh computes normals on demand; keep only those the file supplied.
    normals = (np.asarray(mesh.vertex_normals, dtype=np.float64)
               if "vertex_normals" in mesh._cache.cache else None)
    uv = getattr(mesh.visual, "uv", None)
    if uv is not None and len(uv) == len(vertices):
        uv = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])  # OBJ/glTF-as-loaded v-up -> t-down
    else:
        uv = None
    colors, alpha = _vertex_colors(mesh, path)
    return MeshData(vertices, faces, normals, uv, colors, alpha=alpha)


def _vertex_colors(mesh: trimesh.Trimesh, path: Path
                   ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The file's vertex colours in linear light (glTF stores them linear, the other
    formats, PLY and OBJ, as 8-bit sRGB), and their alpha (linear in every format)
    where some vertex has one below 1, else None. trimesh gives a mesh's colours as
    8-bit RGBA, and a glTF primitive's COLOR_0 beside a material as the accessor's
    values (RGB or RGBA; floats, or normalized integers)."""
    gltf = path.suffix.lower() in (".glb", ".gltf")
    if getattr(mesh.visual, "kind", None) == "vertex":
        rgba = np.asarray(mesh.visual.vertex_colors, dtype=np.float64) / 255.0
    else:
        attributes = getattr(mesh.visual, "vertex_attributes", None)
        values = None if attributes is None or not gltf else attributes.get("color")
        if values is None or len(values) != len(mesh.vertices):
            return None, None
        values = np.asarray(values)
        rgba = values / np.iinfo(values.dtype).max if values.dtype.kind in "ui" \
            else values.astype(np.float64)
    rgb = rgba[:, :3] if gltf else srgb_to_linear(rgba[:, :3])
    alpha = rgba[:, 3] if rgba.shape[1] == 4 and (rgba[:, 3] < 1).any() else None
    return rgb, alpha


def concatenate(parts: list[MeshData]) -> MeshData:
    """One mesh of several; normals and UVs are kept only if every part has them,
    vertex colours and alpha if any part has them (white, opaque on the others)."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets)])

    def joined(name):
        values = [getattr(p, name) for p in parts]
        return None if any(v is None for v in values) else np.concatenate(values)

    def joined_or_ones(name, columns):  # kept if any part has it, 1 on the others
        values = [getattr(p, name) for p in parts]
        if all(v is None for v in values):
            return None
        return np.concatenate([np.ones((len(p.vertices), *columns)) if v is None else v
                               for p, v in zip(parts, values)])

    colors, alpha = joined_or_ones("colors", (3,)), joined_or_ones("alpha", ())
    polygons = None
    if any(p.polygons is not None for p in parts):  # triangles of the others as polygons
        records = [p.polygons or Polygons.of_triangles(p.faces) for p in parts]
        corner_offsets = np.cumsum([0] + [len(r.corners) for r in records[:-1]])
        polygons = Polygons(
            corners=np.concatenate([r.corners + o for r, o in zip(records, offsets)]),
            offsets=np.concatenate([[0]] + [r.offsets[1:] + c for r, c in
                                            zip(records, corner_offsets)]).astype(np.int32),
            face_corners=np.concatenate([r.face_corners + c for r, c in
                                         zip(records, corner_offsets)]))
    return MeshData(np.concatenate([p.vertices for p in parts]), faces,
                    joined("normals"), joined("uv"), colors, polygons, joined("tangents"),
                    alpha)


# ---------------------------------------------------------------------------
# Procedural meshes. Grids duplicate the seam vertices so UVs never wrap inside a face.

MAX_SEGMENTS = 4096  # per grid direction: 33M triangles, about 1.5 GB of float64 arrays


def _segments(name: str, value: object, minimum: int) -> int:
    return validate.positive_int(name, value, minimum=minimum, maximum=MAX_SEGMENTS)


# Lengths are multiplied in float64 normals and cross products: bounded far beyond any
# scene so that those products stay finite.
MAX_LENGTH = 1e18


def _length(name: str, value: object) -> float:
    length = validate.positive(name, value)
    if length > MAX_LENGTH:
        raise ValueError(f"{name}: {length:g} is above the maximum of {MAX_LENGTH:g}")
    return length


def _sizes(name: str, value: object, n: int) -> tuple[float, ...]:
    sizes = validate.vector(name, value, n)
    for i, v in enumerate(sizes):
        _length(f"{name}[{i}]", v)
    return sizes

def _grid(surface: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
          nu: int, nv: int) -> MeshData:
    """A (nu x nv)-cell parametric grid; surface(u, v) -> (points, normals) on [0, 1]^2.

    Texture coordinates are (s, t) = (u, v); faces are counter-clockwise seen from
    the side the normals point to.
    """
    u, v = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1))
    points, normals = surface(u.ravel(), v.ravel())
    i, j = np.meshgrid(np.arange(nu), np.arange(nv))
    a = (j * (nu + 1) + i).ravel()
    b, c, d = a + 1, a + nu + 1, a + nu + 2
    # (u, v) is a left-handed frame seen from the normal side when t grows downwards:
    # order each quad so the triangles face along the normals.
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    mesh = MeshData(points, faces, normals, np.column_stack([u.ravel(), v.ravel()]))
    return _orient_to_normals(mesh)


def _orient_to_normals(mesh: MeshData) -> MeshData:
    """Flip faces whose winding disagrees with the supplied vertex normals."""
    p = mesh.vertices[mesh.faces]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    agree = (fn * mesh.normals[mesh.faces].sum(axis=1)).sum(axis=1) >= 0
    faces = np.where(agree[:, None], mesh.faces, mesh.faces[:, [0, 2, 1]])
    return MeshData(mesh.vertices, faces, mesh.normals, mesh.uv)


def plane(size: tuple[float, float] = (2.0, 2.0), segments: tuple[int, int] = (1, 1)
          ) -> MeshData:
    """A plane in y = 0 facing +y, centred at the origin; s along +x, t along +z."""
    sx, sz = _sizes("size", size, 2)
    if isinstance(segments, str) or len(segments) != 2:
        raise ValueError(f"segments: expected (x segments, z segments), got {segments!r}")
    segments = tuple(_segments(f"segments[{i}]", n, 1) for i, n in enumerate(segments))

    def surface(u, v):
        pts = np.column_stack([(u - 0.5) * sx, np.zeros_like(u), (v - 0.5) * sz])
        return pts, np.tile([0.0, 1.0, 0.0], (u.size, 1))
    return _grid(surface, *segments)


def uv_sphere(radius: float = 1.0, segments: int = 64, rings: int = 32) -> MeshData:
    """A latitude/longitude sphere; s is the longitude, t runs from the north pole (+y)."""
    radius = _length("radius", radius)
    segments, rings = _segments("segments", segments, 3), _segments("rings", rings, 2)
    def surface(u, v):
        phi, theta = 2 * np.pi * u, np.pi * v
        n = np.column_stack([np.sin(theta) * np.sin(phi), np.cos(theta),
                             np.sin(theta) * np.cos(phi)])
        return radius * n, n
    return _drop_degenerate(_grid(surface, segments, rings))


def cylinder(radius: float = 1.0, height: float = 2.0, segments: int = 64,
             caps: bool = True) -> MeshData:
    """A cylinder around the y axis centred at the origin; s is the angle, t runs down."""
    radius, height = _length("radius", radius), _length("height", height)
    segments = _segments("segments", segments, 3)
    if not isinstance(caps, bool):
        raise TypeError(f"caps: expected true or false, got {caps!r}")
    def surface(u, v):
        phi = 2 * np.pi * u
        n = np.column_stack([np.sin(phi), np.zeros_like(u), np.cos(phi)])
        pts = radius * n + np.column_stack([np.zeros_like(u), (0.5 - v) * height,
                                            np.zeros_like(u)])
        return pts, n
    side = _grid(surface, segments, 1)
    if not caps:
        return side
    parts = [side]
    for y, ny in ((0.5 * height, 1.0), (-0.5 * height, -1.0)):
        phi = 2 * np.pi * np.arange(segments) / segments
        rim = np.column_stack([radius * np.sin(phi), np.full(segments, y), radius * np.cos(phi)])
        verts = np.vstack([[0.0, y, 0.0], rim])
        k = np.arange(segments)
        faces = np.column_stack([np.zeros(segments, int), 1 + k, 1 + (k + 1) % segments])
        uv = np.column_stack([0.5 + 0.5 * verts[:, 0] / radius, 0.5 + 0.5 * verts[:, 2] / radius])
        cap = MeshData(verts, faces, np.tile([0.0, ny, 0.0], (segments + 1, 1)), uv)
        parts.append(_orient_to_normals(cap))
    return concatenate(parts)


def torus(major_radius: float = 1.0, minor_radius: float = 0.3, segments: int = 64,
          rings: int = 32) -> MeshData:
    """A torus around the y axis; s goes around the axis, t around the tube."""
    major_radius = _length("major_radius", major_radius)
    minor_radius = _length("minor_radius", minor_radius)
    segments, rings = _segments("segments", segments, 3), _segments("rings", rings, 3)
    def surface(u, v):
        phi, theta = 2 * np.pi * u, 2 * np.pi * v
        n = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta),
                             np.cos(theta) * np.cos(phi)])
        centre = major_radius * np.column_stack([np.sin(phi), np.zeros_like(u), np.cos(phi)])
        return centre + minor_radius * n, n
    return _grid(surface, segments, rings)


def cube_corners(size: float = 1.0) -> MeshData:
    """A cube of 8 shared corners and 12 triangles, counter-clockwise outside, without
    texture coordinates: the mesh nvdiffrast's cube samples fit (`box` splits its
    corners per face, for UVs and sharp normals)."""
    half = _length("size", size) / 2
    corners = [[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return MeshData(np.array(corners), [t for a, b, c, d in quads for t in ((a, b, c),
                                                                           (a, c, d))])


def box(size: tuple[float, float, float] = (2.0, 2.0, 2.0)) -> MeshData:
    """An axis-aligned box centred at the origin, four vertices per face (sharp edges)."""
    half = np.asarray(_sizes("size", size, 3)) / 2
    parts = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            a, b = [i for i in range(3) if i != axis]

            def surface(u, v, axis=axis, sign=sign, a=a, b=b):
                pts = np.zeros((u.size, 3))
                pts[:, axis] = sign * half[axis]
                pts[:, a] = (u - 0.5) * 2 * half[a]
                pts[:, b] = (v - 0.5) * 2 * half[b]
                n = np.zeros((u.size, 3))
                n[:, axis] = sign
                return pts, n
            parts.append(_grid(surface, 1, 1))
    return concatenate(parts)


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> MeshData:
    """A subdivided icosahedron (trimesh): 20 * 4**subdivisions faces, no UVs."""
    validate.positive_int("subdivisions", subdivisions, minimum=0, maximum=10)
    radius = _length("radius", radius)
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    vertices = np.asarray(mesh.vertices)
    return MeshData(vertices, mesh.faces, vertices / radius, None)


def _drop_degenerate(mesh: MeshData) -> MeshData:
    """Remove faces with a repeated position (the collapsed row of a pole)."""
    p = mesh.vertices[mesh.faces]
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    return MeshData(mesh.vertices, mesh.faces[area > 1e-12 * np.max(area)],
                    mesh.normals, mesh.uv)


PRIMITIVES: dict[str, Callable[..., MeshData]] = {
    "plane": plane, "box": box, "uv_sphere": uv_sphere, "icosphere": icosphere,
    "cylinder": cylinder, "torus": torus,
}


def edge_opposites(faces: np.ndarray, positions: np.ndarray | None = None) -> np.ndarray:
    """(T, 3) int32: for each face's edge k (the one opposite its vertex k), the vertex
    across it in the one other face that shares it, or -1 (a boundary, or an edge of
    more than two faces). Edges are matched by vertex index, or, given `positions`, by
    position (vertices split at a seam of normals or texture coordinates still join);
    the analytic antialiasing's silhouette test reads it (nvdiffrast's topology)."""
    faces = np.asarray(faces, np.int64)
    ends = faces if positions is None else \
        np.unique(np.asarray(positions), axis=0, return_inverse=True)[1].reshape(-1)[faces]
    # edge k of a face joins its vertices k+1 and k+2; the face's vertex k faces it
    a = ends[:, [1, 2, 0]].reshape(-1)
    b = ends[:, [2, 0, 1]].reshape(-1)
    across = faces.reshape(-1)
    key = np.minimum(a, b) * (ends.max(initial=0) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    first = np.searchsorted(sorted_key, sorted_key, "left")
    count = np.searchsorted(sorted_key, sorted_key, "right") - first
    opposite = np.full(len(key), -1, np.int64)
    pair = count == 2
    mate = np.where(order[first] == order, order[np.minimum(first + 1, len(order) - 1)],
                    order[first])
    opposite[order[pair]] = across[mate[pair]]
    return opposite.reshape(-1, 3).astype(np.int32)
