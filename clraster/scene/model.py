"""The scene model: meshes with materials, lights and a camera (scene/toml.py reads files)."""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from .. import validate
from ..modes import ALPHA_MODES, CULL_MODES, FILTERS
from .mapping import Mapping
from .meshes import MeshData
from .normals import WEIGHTINGS, VertexNormals, check_crease_angle, unit_vectors, vertex_normals
from .textures import Texture


@dataclass(frozen=True)
class Material:
    """Phong material: colour = albedo * (ambient + sum over lights of
    light * diffuse * max(N.L, 0)) + sum over lights of light * specular * s ** shininess,
    with albedo = base_color times the texture's colour where there is a texture.

    texture: a Texture, or None. mapping: where its coordinates come from (a
    Mapping), or None for the mesh's own UVs. filter: the texture lookup (one of
    textures.FILTERS); max_aniso: the most probes of "aniso" (1 to 64); lod_bias:
    added to the level of detail.
    uv_scale, uv_offset, uv_rotation (degrees): the texture transform, as glTF's
    KHR_texture_transform: st' = offset + rotation(scale * st), applied to the mesh's
    coordinates or the mapping's (uv_scale (4, 1) repeats a texture 4 times around).
    alpha_mode: "opaque" (alpha is ignored), "mask" (a cut-out: where the alpha, opacity
    times the texture's alpha times the mesh's vertex alpha, MeshData.alpha, is below
    alpha_cutoff the surface is not there, and the pixel shows what lies behind; a
    texture's coordinates must be per vertex, from the mesh or a per-vertex mapping)
    or "blend" (transparency: the surface is laid over what lies behind it with that
    alpha, in depth order per pixel whatever the order of the faces; render's `layers`
    says how many). glTF's MASK and BLEND multiply the same three.
    opacity: the alpha of a masked or blended surface before its texture's and vertex
    alpha (glTF's base colour factor alpha), 0 to 1.
    normal_texture: a tangent-space normal map (linear RGB, n = 2 rgb - 1, +x along
    the texture's s, +y towards its top row, glTF's convention), or None; it bends the
    normal of per-pixel (Phong) lighting only. normal_scale scales its x and y (glTF's
    normalTexture.scale).
    emissive: light the surface gives off, linear RGB added to the lit colour in every
    shading mode; emissive_texture (or None) multiplies it.
    Both maps are read at the base texture's coordinates (the mesh's UVs or a
    per-vertex mapping, after the texture transform) with the material's filter.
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
    uv_scale: tuple[float, float] = (1.0, 1.0)
    uv_offset: tuple[float, float] = (0.0, 0.0)
    uv_rotation: float = 0.0
    alpha_mode: str = "opaque"
    alpha_cutoff: float = 0.5
    opacity: float = 1.0
    normal_texture: Texture | None = None
    normal_scale: float = 1.0
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    emissive_texture: Texture | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "base_color",
                           validate.vector("material.base_color", self.base_color, 3))
        for name in ("ambient", "diffuse", "specular", "shininess"):
            object.__setattr__(self, name,
                               validate.non_negative(f"material.{name}", getattr(self, name)))
        for name in ("texture", "normal_texture", "emissive_texture"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Texture):
                raise TypeError(f"material.{name}: expected a clraster.Texture, "
                                f"got {type(value).__name__}")
        object.__setattr__(self, "normal_scale",
                           validate.finite("material.normal_scale", self.normal_scale))
        object.__setattr__(self, "emissive", validate.vector("material.emissive",
                                                             self.emissive, 3))
        if min(self.emissive) < 0:
            raise ValueError(f"material.emissive: {self.emissive!r} must not be negative")
        if self.mapping is not None and not isinstance(self.mapping, Mapping):
            raise TypeError(f"material.mapping: expected a clraster.Mapping, "
                            f"got {type(self.mapping).__name__}")
        validate.choice("material.filter", self.filter, FILTERS)
        aniso = validate.non_negative("material.max_aniso", self.max_aniso)
        if not 1 <= aniso <= 64:
            raise ValueError(f"material.max_aniso: {aniso} must be from 1 to 64")
        object.__setattr__(self, "max_aniso", aniso)
        object.__setattr__(self, "lod_bias", validate.finite("material.lod_bias", self.lod_bias))
        scale = validate.vector("material.uv_scale", self.uv_scale, 2)
        if not all(scale):
            raise ValueError(f"material.uv_scale: {self.uv_scale!r} must not be zero")
        object.__setattr__(self, "uv_scale", scale)
        object.__setattr__(self, "uv_offset",
                           validate.vector("material.uv_offset", self.uv_offset, 2))
        object.__setattr__(self, "uv_rotation",
                           validate.finite("material.uv_rotation", self.uv_rotation))
        validate.choice("material.alpha_mode", self.alpha_mode, ALPHA_MODES)
        cutoff = validate.finite("material.alpha_cutoff", self.alpha_cutoff)
        if not 0 <= cutoff <= 1:
            raise ValueError(f"material.alpha_cutoff: {cutoff!r} must be from 0 to 1")
        object.__setattr__(self, "alpha_cutoff", cutoff)
        opacity = validate.finite("material.opacity", self.opacity)
        if not 0 <= opacity <= 1:
            raise ValueError(f"material.opacity: {opacity!r} must be from 0 to 1")
        if opacity != 1 and self.alpha_mode == "opaque":
            raise ValueError(f"material.opacity: {opacity!r} needs alpha_mode 'mask' or "
                             "'blend' (a surface of alpha_mode 'opaque' ignores alpha)")
        object.__setattr__(self, "opacity", opacity)
        if self.mapping is not None and self.mapping.in_kernel:
            for what, present in ((f"material.alpha_mode: {self.alpha_mode!r}",
                                   self.alpha_mode != "opaque" and self.texture is not None),
                                  ("material.normal_texture: a normal map",
                                   self.normal_texture is not None),
                                  ("material.emissive_texture: an emissive texture",
                                   self.emissive_texture is not None)):
                if present:
                    raise ValueError(f"{what} needs per-vertex texture coordinates (the "
                                     "mesh's, or a mapping with per_pixel = false)")

    @property
    def maps(self) -> tuple[Texture, ...]:
        """The textures read at the material's texture coordinates."""
        return tuple(t for t in (self.texture, self.normal_texture, self.emissive_texture)
                     if t is not None)

    @property
    def textured(self) -> bool:
        """Whether the material reads any texture (and so needs coordinates)."""
        return bool(self.maps)

    @property
    def emits(self) -> bool:
        """Whether the surface gives off light (an emissive texture alone does not:
        it scales `emissive`, as glTF's emissiveFactor, 0 by default)."""
        return any(self.emissive)

    @property
    def sampled_texture(self) -> Texture | None:
        """The base texture as the material samples it: colour only where the alpha
        is ignored (opaque), so that no level is darkened by transparent texels."""
        if self.texture is None:
            return None
        return self.texture if self.alpha_mode != "opaque" else self.texture.colour_only()

    def uv_matrix(self) -> np.ndarray:
        """(2, 3): the texture transform (KHR_texture_transform's translation x rotation
        x scale, in the texture's own (s right, t down) axes)."""
        c, s = np.cos(np.radians(self.uv_rotation)), np.sin(np.radians(self.uv_rotation))
        rotation_scale = np.array([[c, s], [-s, c]]) @ np.diag(self.uv_scale)
        return np.column_stack([rotation_scale, self.uv_offset])

    @property
    def uv_transformed(self) -> bool:
        return self.uv_scale != (1.0, 1.0) or self.uv_offset != (0.0, 0.0) or \
            self.uv_rotation != 0.0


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
        object.__setattr__(self, "position", validate.vector("light.position", self.position, 3))
        direction = validate.vector("light.direction", self.direction, 3)
        if not any(direction):
            raise ValueError("light.direction: must not be the zero vector")
        object.__setattr__(self, "direction", direction)
        object.__setattr__(self, "color", validate.vector("light.color", self.color, 3))
        object.__setattr__(self, "intensity",
                           validate.non_negative("light.intensity", self.intensity))


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """World-to-view matrix (4, 4): the eye at the origin looking down -z, y up."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    forward = target - eye
    length, up_length = np.linalg.norm(forward), np.linalg.norm(up)
    if length == 0:
        raise ValueError("camera: eye and target must differ")
    if up_length == 0:
        raise ValueError("camera.up: must not be the zero vector")
    f = forward / length
    s = np.cross(f, up / up_length)
    if np.linalg.norm(s) < 1e-12:
        raise ValueError("camera: up must not be parallel to the viewing direction")
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = s, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL projection (4, 4): view space to clip space, z in [-w, w] from near to far."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    proj = np.zeros((4, 4))
    proj[0, 0] = f / aspect
    proj[1, 1] = f
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2.0 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def orthographic(height: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL orthographic projection (4, 4): a view `height` world units tall."""
    proj = np.zeros((4, 4))
    proj[0, 0] = 2.0 / (height * aspect)
    proj[1, 1] = 2.0 / height
    proj[2, 2] = -2.0 / (far - near)
    proj[2, 3] = -(far + near) / (far - near)
    proj[3, 3] = 1.0
    return proj


def from_pixels(intrinsics: tuple[float, ...], size: tuple[int, int],
                resolution: tuple[int, int], near: float, far: float) -> np.ndarray:
    """The projection (4, 4) of OpenCV intrinsics (fx, fy, cx, cy, skew) given for an
    image of `size` (H, W), rendered at `resolution` (H, W): a point OpenCV projects
    to (u, v) lands on the continuous image point (u + 0.5, v + 0.5), since OpenCV puts
    pixel centres on integers and clraster on half-integers. Another resolution scales
    the intrinsics with the image (each axis on its own)."""
    fx, fy, cx, cy, skew = intrinsics
    (kh, kw), (h, w) = size, resolution
    sx, sy = w / kw, h / kh
    fx, skew, fy = fx * sx, skew * sx, fy * sy
    cx, cy = (cx + 0.5) * sx, (cy + 0.5) * sy  # continuous image coordinates
    proj = perspective(90.0, 1.0, near, far)  # the depth rows
    # OpenCV camera (x right, y down, z forward) = OpenGL view (x, -y, -z).
    proj[0, :3] = [2 * fx / w, -2 * skew / w, -(2 * cx / w - 1)]
    proj[1, :3] = [0.0, 2 * fy / h, -(1 - 2 * cy / h)]
    return proj


OPENCV_FROM_VIEW = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL view axes to OpenCV camera axes
PROJECTIONS = ("perspective", "orthographic")


@dataclass(frozen=True)
class Camera:
    """A camera: look-at (eye, target, up), near and far, and one of

    - perspective with a vertical field of view `fov_y` in degrees (the default);
    - perspective from OpenCV intrinsics: `intrinsics` = (fx, fy, cx, cy, skew) in
      pixels of an image of `intrinsics_size` (H, W); made by `Camera.from_intrinsics`;
    - orthographic (`projection="orthographic"`), a view `ortho_height` world units tall.

    Lighting and reflection mappings take `eye` as the viewer's position in every
    projection (an orthographic view's rays are parallel, its specular is not).
    """

    eye: tuple[float, float, float] = (0.0, 0.0, 5.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_y: float = 45.0
    near: float = 0.1
    far: float = 100.0
    projection: str = "perspective"
    ortho_height: float = 2.0
    intrinsics: tuple[float, float, float, float, float] | None = None
    intrinsics_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            object.__setattr__(self, name,
                               validate.vector(f"camera.{name}", getattr(self, name), 3))
        fov_y = validate.finite("camera.fov_y", self.fov_y)
        if not 0 < fov_y < 180:
            raise ValueError(f"camera.fov_y: {self.fov_y!r} must lie strictly between 0 and 180")
        near, far = validate.finite("camera.near", self.near), validate.finite("camera.far",
                                                                               self.far)
        if not 0 < near < far:
            raise ValueError(f"camera: need 0 < near < far (finite), got near={self.near!r}, "
                             f"far={self.far!r}")
        validate.choice("camera.projection", self.projection, PROJECTIONS)
        object.__setattr__(self, "ortho_height",
                           validate.positive("camera.ortho_height", self.ortho_height))
        if (self.intrinsics is None) != (self.intrinsics_size is None):
            raise ValueError("camera: intrinsics and intrinsics_size go together")
        if self.intrinsics is not None:
            if self.projection != "perspective":
                raise ValueError("camera.intrinsics: a pinhole model, for projection "
                                 "\"perspective\" only")
            fx, fy, cx, cy, skew = validate.vector("camera.intrinsics", self.intrinsics, 5)
            validate.positive("camera.intrinsics fx", fx)
            validate.positive("camera.intrinsics fy", fy)
            object.__setattr__(self, "intrinsics", (fx, fy, cx, cy, skew))
            object.__setattr__(self, "intrinsics_size",
                               validate.resolution(self.intrinsics_size,
                                                   "camera.intrinsics_size"))
        look_at(self.eye, self.target, self.up)  # raises on a degenerate frame

    @classmethod
    def from_intrinsics(cls, K: object, *, resolution: tuple[int, int],
                        world_to_camera: object | None = None, near: float = 0.1,
                        far: float = 100.0) -> Camera:
        """A camera as OpenCV gives it: K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in
        pixels of an image of `resolution` (H, W), and `world_to_camera` (4, 4) the rigid
        transform [R | t] from world to camera coordinates (x right, y down, z forward;
        None: the identity). A point OpenCV projects to (u, v) lands in the pixel whose
        centre is (u, v): column round(u), row round(v)."""
        k = validate.float_array("K", K, (3, 3), dtype=np.float64)
        if not np.allclose(k[1, 0], 0) or not np.allclose(k[2], [0, 0, 1]):
            raise ValueError(f"K: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got "
                             f"{k.tolist()}")
        m = np.eye(4) if world_to_camera is None else validate.float_array(
            "world_to_camera", world_to_camera, (4, 4), dtype=np.float64)
        rotation = m[:3, :3]
        if not (np.allclose(m[3], [0, 0, 0, 1]) and np.allclose(rotation @ rotation.T, np.eye(3),
                                                                atol=1e-6)
                and np.linalg.det(rotation) > 0):
            raise ValueError("world_to_camera: expected a rigid transform [R | t; 0 0 0 1] "
                             "with R a rotation (orthonormal, determinant +1)")
        centre = -rotation.T @ m[:3, 3]
        forward, down = rotation[2], rotation[1]  # camera z and y axes in the world
        h = validate.resolution(resolution)[0]
        return cls(eye=tuple(centre), target=tuple(centre + forward), up=tuple(-down),
                   fov_y=float(np.degrees(2 * np.arctan(h / (2 * k[1, 1])))), near=near,
                   far=far, intrinsics=(k[0, 0], k[1, 1], k[0, 2], k[1, 2], k[0, 1]),
                   intrinsics_size=resolution)

    def orbit(self, views: int, elevation: float | None = None) -> tuple[Camera, ...]:
        """`views` cameras evenly spaced around `target` about the `up` axis, at this
        camera's distance, the first at this camera's azimuth; `elevation` in degrees
        above the plane across `up` (None: this camera's own)."""
        views = validate.positive_int("views", views, maximum=1_000_000)
        up = np.asarray(self.up) / np.linalg.norm(self.up)
        offset = np.asarray(self.eye) - np.asarray(self.target)
        height = offset @ up
        across = offset - height * up
        if np.linalg.norm(across) < 1e-12 * np.linalg.norm(offset):  # looking along up
            across = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
        a = across / np.linalg.norm(across)
        b = np.cross(up, a)
        if elevation is None:
            tilt = np.arctan2(height, np.linalg.norm(offset - height * up))
        else:
            tilt = np.radians(validate.finite("elevation", elevation))
            if not -np.pi / 2 < tilt < np.pi / 2:
                raise ValueError(f"elevation: {elevation!r} must lie strictly between -90 "
                                 "and 90 degrees")
        distance = np.linalg.norm(offset)
        cameras = []
        for phi in 2 * np.pi * np.arange(views) / views:
            direction = np.cos(tilt) * (np.cos(phi) * a + np.sin(phi) * b) + np.sin(tilt) * up
            eye = np.asarray(self.target) + distance * direction
            cameras.append(dataclasses.replace(self, eye=tuple(eye)))
        return tuple(cameras)

    def to_intrinsics(self, resolution: tuple[int, int]) -> np.ndarray:
        """OpenCV's K (3, 3) of this perspective camera rendered at `resolution` (H, W)."""
        if self.projection != "perspective":
            raise ValueError("to_intrinsics: an orthographic camera has no pinhole intrinsics")
        h, w = validate.resolution(resolution)
        p = self.projection_matrix(resolution)
        return np.array([[p[0, 0] * w / 2, -p[0, 1] * w / 2, (1 - p[0, 2]) * w / 2 - 0.5],
                         [0.0, p[1, 1] * h / 2, (1 + p[1, 2]) * h / 2 - 0.5],
                         [0.0, 0.0, 1.0]])

    @property
    def world_to_camera(self) -> np.ndarray:
        """OpenCV's extrinsics (4, 4): world to camera (x right, y down, z forward)."""
        return OPENCV_FROM_VIEW @ look_at(self.eye, self.target, self.up)

    def projection_matrix(self, resolution: tuple[int, int]) -> np.ndarray:
        """View to clip space (4, 4) for an image of `resolution` (H, W)."""
        h, w = resolution
        if self.intrinsics is not None:
            return from_pixels(self.intrinsics, self.intrinsics_size, (h, w), self.near,
                               self.far)
        if self.projection == "orthographic":
            return orthographic(self.ortho_height, w / h, self.near, self.far)
        return perspective(self.fov_y, w / h, self.near, self.far)

    def view_proj(self, resolution: tuple[int, int]) -> np.ndarray:
        """World to clip space (4, 4) for an image of `resolution` (H, W) (read-only: the
        matrix of a camera is made once and shared by its frames)."""
        return _view_proj(self, (int(resolution[0]), int(resolution[1])))


@functools.lru_cache(maxsize=64)
def _view_proj(camera: Camera, resolution: tuple[int, int]) -> np.ndarray:
    matrix = camera.projection_matrix(resolution) @ look_at(camera.eye, camera.target,
                                                            camera.up)
    matrix.setflags(write=False)
    return matrix


@dataclass(frozen=True)
class Mesh:
    """A mesh placed in the world by `transform` (4x4 affine, object to world), with
    its material and how its normals are made. Mappings work in object space. `cull`:
    faces of this mesh never drawn ("back" for a single-sided glTF material), besides
    render's own cull mode."""

    data: MeshData
    material: Material = field(default_factory=Material)
    normal_weighting: str = "area"
    crease_angle: float | None = None
    name: str = ""
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    cull: str = "none"

    def __post_init__(self) -> None:
        validate.choice("normal_weighting", self.normal_weighting, WEIGHTINGS)
        validate.choice("mesh.cull", self.cull, CULL_MODES)
        object.__setattr__(self, "crease_angle", check_crease_angle(self.crease_angle))
        if not isinstance(self.name, str):
            raise TypeError(f"mesh.name: expected a string, got {self.name!r}")
        if not isinstance(self.data, MeshData):
            raise TypeError(f"mesh.data: expected a clraster MeshData, "
                            f"got {type(self.data).__name__}")
        matrix = validate.float_array("mesh.transform", self.transform, (4, 4), dtype=np.float64)
        sign, log_det = np.linalg.slogdet(matrix[:3, :3])  # no overflow for huge scales
        if not np.allclose(matrix[3], [0, 0, 0, 1]) or sign == 0 or log_det < -690:
            raise ValueError("mesh.transform: must be an invertible affine matrix "
                             "(last row 0, 0, 0, 1)")
        if np.abs(matrix).max() > validate.FLOAT32_MAX:
            raise ValueError(f"mesh.transform: entries must stay within float32's range "
                             f"(+-{validate.FLOAT32_MAX:.2g}), got {np.abs(matrix).max():.3g}")
        object.__setattr__(self, "transform", matrix)
        material = self.material
        if material.textured and material.mapping is None and self.data.uv is None:
            raise ValueError(f"mesh '{self.name}': its material has a texture but the mesh has "
                             "no texture coordinates; give the material a mapping")

    def to_object(self, point: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        """A world-space point (the eye, say) in this mesh's object space."""
        inv = self.__dict__.get("_inverse")
        if inv is None:  # inverted once: every frame asks for the eye's place
            inv = self.__dict__["_inverse"] = np.linalg.inv(self.transform)
        return inv[:3, :3] @ np.asarray(point, dtype=np.float64) + inv[:3, 3]

    def normals(self) -> VertexNormals:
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
                unit, ok = unit_vectors(np.nan_to_num(file_normals, nan=0.0))
                usable = bool(ok.all())
            if usable:
                polygons = self.data.polygons
                cached = VertexNormals(
                    unit, self.data.faces, np.arange(len(unit), dtype=np.int32),
                    corners=None if polygons is None else polygons.corners)
            else:
                cached = vertex_normals(self.data.vertices, self.data.faces,
                                        self.normal_weighting, self.crease_angle,
                                        self.data.polygons)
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
        object.__setattr__(self, "background",
                           validate.vector("scene.background", self.background, 4))
