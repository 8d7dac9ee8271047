"""An independent, slow float64 renderer: the oracle for tests and benchmarks.

It shares the conventions of the kernels but none of their method: no fixed point,
no clipping, no tiles. Each sample is tested against each triangle by 2D homogeneous
rasterization (Olano and Greer 1997): with V the 3x3 matrix of the vertices' clip
(x, y, w), the sample's direction p = (x_ndc, y_ndc, 1) gives beta = V^-1 p, which is
positive for all three vertices exactly when the sample sees the triangle in front of
the eye; beta / sum(beta) are the perspective-correct weights and 1 / sum(beta) the
w there. Near and far are tested per sample on the interpolated depth. Shading is the
lighting model of kernels/lighting.h, written again in numpy. Textures are point
sampled per sample with bilinear reconstruction of level 0 (no pyramid): with many
samples per pixel that is the pixel's true average, the ground truth every filter
is measured against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry
from .assemble import FrameArrays, assemble, light_rows, variant_for
from .mapping import map_points
from .scene import Scene
from .textures import Texture, as_rgba, wrap_index


@dataclass(frozen=True)
class ReferenceFragments:
    """Like raster.Fragments, in float64; the same -1 / +inf / 0 padding."""

    tri_id: np.ndarray
    bary: np.ndarray
    depth: np.ndarray


def sample_grid(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """NDC x and y (H, W) of the pixel centres; row 0 is the top."""
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    return np.meshgrid(x, y)


def rasterize(pos: np.ndarray, tris: np.ndarray, resolution: tuple[int, int],
              cull: str = "none", rows: tuple[int, int] | None = None) -> ReferenceFragments:
    """Visibility at every pixel centre, nearest depth first, ties to the earlier triangle.

    rows: only image rows [first, last) (the result then has last - first rows).
    """
    full_height, width = resolution
    first, last = rows if rows is not None else (0, full_height)
    height = last - first
    pos = np.asarray(pos, dtype=np.float64)
    sx, sy = sample_grid(full_height, width)
    sx, sy = sx[first:last], sy[first:last]
    tri_id = np.full((height, width), -1, np.int64)
    bary = np.zeros((height, width, 2))
    depth = np.full((height, width), np.inf)
    for t, face in enumerate(np.asarray(tris)):
        v = pos[face]                       # (3, 4)
        m = v[:, [0, 1, 3]].T               # columns: vertices; rows: x, y, w
        det = np.linalg.det(m)
        if det == 0 or not np.isfinite(det):
            continue
        if (cull == "back" and det < 0) or (cull == "front" and det > 0):
            continue
        rows_all, cols = _candidate_region(v, full_height, width)
        rows = slice(max(rows_all.start - first, 0), min(rows_all.stop - first, height))
        if rows.stop <= rows.start or cols.stop <= cols.start:
            continue
        px, py = sx[rows, cols], sy[rows, cols]
        beta = np.linalg.solve(m, np.stack([px.ravel(), py.ravel(), np.ones(px.size)]))
        total = beta.sum(axis=0)
        inside = (beta >= 0).all(axis=0) & (total > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            b = beta / total
            z_ndc = (b * v[:, 2:3]).sum(axis=0) * total   # z / w with w = 1 / total
        z01 = 0.5 * z_ndc + 0.5
        inside &= (z01 >= 0) & (z01 <= 1)
        region_depth = depth[rows, cols].ravel()
        win = inside & (z01 < region_depth)
        if not win.any():
            continue
        sub_id = tri_id[rows, cols].ravel()
        sub_bary = bary[rows, cols].reshape(-1, 2)
        sub_id[win] = t
        sub_bary[win] = b[1:, win].T
        region_depth[win] = z01[win]
        shape = px.shape
        tri_id[rows, cols] = sub_id.reshape(shape)
        bary[rows, cols] = sub_bary.reshape(*shape, 2)
        depth[rows, cols] = region_depth.reshape(shape)
    return ReferenceFragments(tri_id=tri_id, bary=bary, depth=depth)


def _candidate_region(v: np.ndarray, height: int, width: int) -> tuple[slice, slice]:
    """Pixel rows and columns the triangle can cover: its screen bounding box when all
    vertices lie in front of the eye, else the whole frame."""
    if (v[:, 3] <= 0).any():
        return slice(0, height), slice(0, width)
    ndc = v[:, :2] / v[:, 3:4]
    x0, x1 = (ndc[:, 0].min() + 1) * 0.5 * width, (ndc[:, 0].max() + 1) * 0.5 * width
    y0, y1 = (1 - ndc[:, 1].max()) * 0.5 * height, (1 - ndc[:, 1].min()) * 0.5 * height
    def clamp(a: float, n: int) -> int:
        return int(min(max(a, 0), n))

    return (slice(clamp(math.floor(y0 - 1), height), clamp(math.ceil(y1 + 1), height)),
            slice(clamp(math.floor(x0 - 1), width), clamp(math.ceil(x1 + 1), width)))


def light(points: np.ndarray, normals: np.ndarray, eye: np.ndarray, material: np.ndarray,
          lights: np.ndarray, n_point: int, specular: str) -> tuple[np.ndarray, np.ndarray]:
    """The lighting model (lighting.h) for K points; material (K, 8) rows.

    Returns the two terms (K, 3) of colour = texture * first + second.
    """
    base = material[:, 0:3]
    diffuse = np.repeat(material[:, 3:4], 3, axis=1).astype(np.float64)
    spec = np.zeros_like(diffuse)
    view = eye - points
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    for i in range(lights.shape[0] // 2):
        vec, radiance = lights[2 * i, :3].astype(np.float64), lights[2 * i + 1, :3]
        if i < n_point:
            to_light = vec - points
            to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
        else:
            to_light = np.broadcast_to(vec, points.shape)
        ndl = (normals * to_light).sum(axis=1)
        lit = ndl > 0
        diffuse += np.where(lit[:, None], radiance * (material[:, 4] * ndl)[:, None], 0.0)
        if specular == "none":
            continue
        if specular == "phong":
            reflected = 2 * ndl[:, None] * normals - to_light
            s = np.maximum((reflected * view).sum(axis=1), 0.0)
        else:
            half = to_light + view
            half /= np.linalg.norm(half, axis=1, keepdims=True)
            s = np.maximum((normals * half).sum(axis=1), 0.0)
        with np.errstate(divide="ignore"):
            term = material[:, 5] * s ** material[:, 6]
        spec += np.where(lit[:, None], radiance * term[:, None], 0.0)
    return base * diffuse, spec


@dataclass(frozen=True)
class ReferenceFrame:
    color: np.ndarray   # (H, W, 4) float64, premultiplied
    depth: np.ndarray   # (H, W), sample nearest the pixel centre
    tri_id: np.ndarray  # (H, W)


def render(scene: Scene, *, resolution: tuple[int, int], shading: str = "phong",
           interpolation: str = "perspective", spp: int = 1, cull: str = "none",
           specular_model: str = "phong", band_samples: int = 2_000_000) -> ReferenceFrame:
    """The same image as clraster.render, in float64, from `spp` (a square) samples.

    The frame is made in bands of rows holding at most about `band_samples` samples,
    which bounds the memory whatever the resolution and spp.
    """
    height, width = resolution
    factor = math.isqrt(spp)
    key = variant_for(scene, shading=shading, interpolation=interpolation,
                      specular_model=specular_model, cull=cull, tile_size=16, spp=spp)
    arrays = assemble(scene, key)
    clip = geometry.to_clip(arrays.positions, scene.camera.view_proj(width / height))
    band = max(1, band_samples // (width * factor * factor))  # output rows per band
    color = np.zeros((height, width, 4))
    depth = np.zeros((height, width))
    tri_id = np.zeros((height, width), np.int64)
    centre = factor // 2
    for y0 in range(0, height, band):
        y1 = min(y0 + band, height)
        frags = rasterize(clip, arrays.faces, (height * factor, width * factor), cull,
                          rows=(y0 * factor, y1 * factor))
        rgb = _shade(scene, arrays, clip, frags, key)
        covered = frags.tri_id >= 0
        samples = np.where(covered[..., None],
                           np.concatenate([rgb, np.ones_like(rgb[..., :1])], 2),
                           np.asarray(scene.background))
        color[y0:y1] = samples.reshape(y1 - y0, factor, width, factor, 4).mean(axis=(1, 3))
        depth[y0:y1] = frags.depth[centre::factor, centre::factor]
        tri_id[y0:y1] = frags.tri_id[centre::factor, centre::factor]
    return ReferenceFrame(color=color, depth=depth, tri_id=tri_id)


def bilinear(texture: Texture, st: np.ndarray) -> np.ndarray:
    """Level 0 of `texture` at (K, 2) points, bilinear, with its wrap modes; (K, 4)."""
    level = texture.levels[0].astype(np.float64)
    h, w = level.shape[:2]
    x = st[:, 0] * w - 0.5
    y = st[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    xs = [wrap_index(x0.astype(np.int64) + k, w, texture.wrap[0]) for k in (0, 1)]
    ys = [wrap_index(y0.astype(np.int64) + k, h, texture.wrap[1]) for k in (0, 1)]
    top = (1 - fx) * level[ys[0], xs[0]] + fx * level[ys[0], xs[1]]
    bottom = (1 - fx) * level[ys[1], xs[0]] + fx * level[ys[1], xs[1]]
    return as_rgba((1 - fy) * top + fy * bottom)


def _albedo(scene: Scene, arrays: FrameArrays, t: np.ndarray, weights: np.ndarray
            ) -> np.ndarray:
    """The texture factor of each covered sample (K, 3); 1 where untextured."""
    out = np.ones((len(t), 3))
    mesh_of = arrays.face_material[t]
    for i, mesh in enumerate(scene.meshes):
        material = mesh.material
        here = mesh_of == i
        if material.texture is None or not here.any():
            continue
        face = arrays.faces[t[here]]
        w = weights[here][..., None]
        mapping = material.mapping
        if mapping is not None and mapping.per_pixel:
            p = (w * arrays.obj_positions[face]).sum(axis=1)
            n, _ = geometry.unit_vectors((w * arrays.obj_normals[face]).sum(axis=1))
            inv = np.linalg.inv(mesh.transform)
            eye = inv[:3, :3] @ np.asarray(scene.camera.eye) + inv[:3, 3]
            rows = arrays.mappings[7 * i: 7 * i + 7]
            st = map_points(mapping, p, n, eye=eye, centroid=rows[5, :3].astype(np.float64))
        else:
            st = (w * arrays.uv[face]).sum(axis=1)
        out[here] = bilinear(material.texture, st)[:, :3]
    return out


def _shade(scene: Scene, arrays: FrameArrays, clip: np.ndarray, frags: ReferenceFragments,
           key) -> np.ndarray:
    h, w = frags.tri_id.shape
    rgb = np.zeros((h, w, 3))
    covered = frags.tri_id >= 0
    if not covered.any():
        return rgb
    t = frags.tri_id[covered]
    b12 = frags.bary[covered]
    weights = np.column_stack([1 - b12.sum(axis=1), b12])      # (K, 3) perspective
    face = arrays.faces[t]
    if key.interpolation == "screen":
        weights = weights * clip[face, 3]
        weights /= weights.sum(axis=1, keepdims=True)
    eye = np.asarray(scene.camera.eye)
    lights = light_rows(scene).astype(np.float64)
    n_point = key.point_lights
    materials = arrays.materials.astype(np.float64)
    p = arrays.positions[face]                                  # (K, 3, 3)
    geo_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    point = (weights[..., None] * p).sum(axis=1)
    back = (geo_n * (eye - point)).sum(axis=1) < 0

    def lit(points, normals, mat_index):
        return light(points, normals, eye, materials[mat_index], lights, n_point, key.specular)

    albedo = _albedo(scene, arrays, t, weights) if key.textured else 1.0
    if key.shading == "flat":
        centroid = p.mean(axis=1)
        n, _ = geometry.unit_vectors(geo_n)
        n = np.where(((eye - centroid) * n).sum(axis=1, keepdims=True) >= 0, n, -n)
        diffuse, spec = lit(centroid, n, arrays.face_material[t])
    elif key.shading == "gouraud":
        vn = arrays.normals[face]                                # (K, 3, 3)
        sign = np.where(back, -1.0, 1.0)[:, None, None]
        corner_d, corner_s = lit(p.reshape(-1, 3), (vn * sign).reshape(-1, 3),
                                 np.repeat(arrays.face_material[t], 3))
        diffuse = (weights[..., None] * corner_d.reshape(-1, 3, 3)).sum(axis=1)
        spec = (weights[..., None] * corner_s.reshape(-1, 3, 3)).sum(axis=1)
    else:
        n = (weights[..., None] * arrays.normals[face]).sum(axis=1)
        n, ok = geometry.unit_vectors(n)
        fallback, _ = geometry.unit_vectors(geo_n)
        n = np.where(ok[:, None], n, fallback)
        n = np.where(back[:, None], -n, n)
        diffuse, spec = lit(point, n, arrays.face_material[t])
    rgb[covered] = albedo * diffuse + spec
    return rgb
