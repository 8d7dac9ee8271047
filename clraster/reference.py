"""An independent, slow float64 renderer: the oracle for tests and benchmarks.

It shares the conventions of the kernels but none of their method: no fixed point,
no clipping, no tiles. Each sample is tested against each triangle by 2D homogeneous
rasterization (Olano and Greer 1997): with V the 3x3 matrix of the vertices' clip
(x, y, w), the sample's direction p = (x_ndc, y_ndc, 1) gives beta = V^-1 p, which is
positive for all three vertices exactly when the sample sees the triangle in front of
the eye; beta / sum(beta) are the perspective-correct weights and 1 / sum(beta) the
w there. Near and far are tested per sample on the interpolated depth.

It imports only scene/ and the options record: the meshes reach it through
scene/flatten.py, the one place that places them in the world (shared because it
defines what the scene is, not how it is drawn); clip space, visibility, lighting
and texturing are its own. Shading is the lighting model of kernels/lighting.h,
written again in numpy. Textures are point
sampled per sample with bilinear reconstruction of level 0 (no pyramid): with many
samples per pixel that is the pixel's true average, the ground truth every filter
is measured against.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .modes import SAMPLE_POSITION_UNIT, SAMPLE_POSITIONS
from .options import RenderOptions
from .scene.flatten import FlatScene, flatten
from .scene.mapping import apply_st, map_points
from .scene.model import Light, Scene
from .scene.normals import unit_vectors
from .scene.textures import Texture, as_rgba, wrap_index


@dataclass(frozen=True)
class ReferenceFragments:
    """Like raster.Fragments, in float64; the same -1 / +inf / 0 padding.

    With rasterize's `snap_px`, also: decided (H, W) bool, the pixel centres whose
    winner (or emptiness) cannot change when every vertex moves by up to snap_px
    pixels (the snapping of a fixed-point rasterizer); bary_bound and depth_bound
    (H, W), how far the winner's weights and depth can move there (0 where empty)."""

    tri_id: np.ndarray
    bary: np.ndarray
    depth: np.ndarray
    decided: np.ndarray | None = None
    bary_bound: np.ndarray | None = None
    depth_bound: np.ndarray | None = None


# Float32 depth is stored and evaluated within a few units in the last place of 1;
# float32 weights, through a clipped piece's 3x3 weight matrix, within a few 1e-5.
DEPTH_FLOAT_ERROR = 4e-6
WEIGHT_FLOAT_ERROR = 5e-5


def sample_grid(height: int, width: int, offset: tuple[float, float] = (0.0, 0.0)
                ) -> tuple[np.ndarray, np.ndarray]:
    """NDC x and y (H, W) of the pixel centres, or of the points `offset` (x, y down,
    in pixels) from them; row 0 is the top."""
    x = (np.arange(width) + 0.5 + offset[0]) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5 + offset[1]) / height * 2.0
    return np.meshgrid(x, y)


def sample_offsets(msaa: int) -> list[tuple[float, float]]:
    """Multisampling's sample positions from the pixel centre, in pixels (x, y down):
    modes.SAMPLE_POSITIONS."""
    return [(dx / SAMPLE_POSITION_UNIT, dy / SAMPLE_POSITION_UNIT)
            for dx, dy in SAMPLE_POSITIONS[msaa]]


def rasterize(clip: np.ndarray, faces: np.ndarray, resolution: tuple[int, int],
              cull: str = "none", rows: tuple[int, int] | None = None, *,
              face_cull: list[str] | None = None,
              seen: Callable[[int, np.ndarray], np.ndarray] | None = None,
              snap_px: float | None = None,
              sample_offset: tuple[float, float] = (0.0, 0.0)) -> ReferenceFragments:
    """Visibility at every pixel centre, nearest depth first, ties to the earlier triangle.

    sample_offset: at the points that far from the pixel centres instead (x, y down, in
    pixels, at most 1/2: multisampling's samples).

    rows: only image rows [first, last) (the result then has last - first rows).
    face_cull: each face's own cull mode, besides `cull`. seen(t, weights (3, K)):
    whether face t is there at those points (cut-outs); None: everywhere.
    snap_px: also say where the result is decided under vertex moves of that size
    (ReferenceFragments.decided; not with `seen`).

    Margins: moving each vertex by at most s pixels moves each point of the triangle
    (a convex combination of its vertices) by at most s, so a pixel centre farther
    than s from all three edge lines keeps its side of each, and the depth and weights
    there change by at most s times their screen gradients. An edge line's distance
    is beta_i over its gradient; depth is affine in the screen, so the near and far
    planes are lines of it too. Where two triangles cover a pixel centre, their depths
    must differ by more than both bounds for the nearer one to be sure.
    """
    if snap_px is not None and seen is not None:
        raise ValueError("snap_px: the margins of cut-outs are not defined")
    full_height, width = resolution
    first, last = rows if rows is not None else (0, full_height)
    height = last - first
    clip = np.asarray(clip, dtype=np.float64)
    sx, sy = sample_grid(full_height, width, sample_offset)
    sx, sy = sx[first:last], sy[first:last]
    tri_id = np.full((height, width), -1, np.int64)
    bary = np.zeros((height, width, 2))
    depth = np.full((height, width), np.inf)
    margins = snap_px is not None
    if margins:
        decided = np.ones((height, width), bool)
        bary_bound = np.zeros((height, width))
        depth_bound = np.zeros((height, width))
        # d(NDC)/d(pixel) along x and y: gradients in pixels from gradients in NDC.
        per_px = np.array([2.0 / width, -2.0 / full_height])
    faces = np.asarray(faces)
    reach = (snap_px or 0.0) + max(abs(sample_offset[0]), abs(sample_offset[1]))
    for t in _reaching(clip, faces, (full_height, width), (first, last), reach):
        v = clip[faces[t]]                   # (3, 4)
        m = v[:, [0, 1, 3]].T               # columns: vertices; rows: x, y, w
        det = np.linalg.det(m)
        if det == 0 or not np.isfinite(det):
            continue
        if (cull == "back" and det < 0) or (cull == "front" and det > 0):
            continue
        own = face_cull[t] if face_cull is not None else "none"
        if (own == "back" and det < 0) or (own == "front" and det > 0):
            continue
        rows_all, cols = _candidate_region(v, full_height, width)
        rows = slice(max(rows_all.start - first, 0), min(rows_all.stop - first, height))
        if rows.stop <= rows.start or cols.stop <= cols.start:
            continue
        px, py = sx[rows, cols], sy[rows, cols]
        points = np.stack([px.ravel(), py.ravel(), np.ones(px.size)])
        beta = np.linalg.solve(m, points)
        total = beta.sum(axis=0)
        inside = (beta >= 0).all(axis=0) & (total > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            b = beta / total
            z_ndc = (b * v[:, 2:3]).sum(axis=0) * total   # z / w with w = 1 / total
        z01 = 0.5 * z_ndc + 0.5
        inside &= (z01 >= 0) & (z01 <= 1)
        region_depth = depth[rows, cols].ravel()
        win = inside & (z01 < region_depth)
        if margins:
            region = (rows, cols)
            here_z, here_b = _snap_bounds(m, v[:, 2], beta, total, per_px, snap_px)
            with np.errstate(divide="ignore", invalid="ignore"):  # a line at infinity
                dist = np.abs(beta) / np.linalg.norm(np.linalg.inv(m)[:, :2] * per_px,
                                                     axis=1)[:, None]
            sure_in = (beta > 0).all(axis=0) & (dist > snap_px).all(axis=0) \
                & (z01 > here_z) & (z01 < 1 - here_z)
            sure_out = ((beta < 0) & (dist > snap_px)).any(axis=0) \
                | (z01 < -here_z) | (z01 > 1 + here_z)
            held = np.isfinite(region_depth)
            rival_z = depth_bound[region].ravel()
            close = sure_in & held & (np.abs(z01 - region_depth) <= here_z + rival_z)
            decided[region] &= (~(~sure_in & ~sure_out) & ~close).reshape(px.shape)
        if seen is not None and win.any():
            win[win] = seen(t, b[:, win])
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
        if margins:
            for bound, value in ((bary_bound, here_b), (depth_bound, here_z)):
                sub = bound[region].ravel()
                sub[win] = value[win]
                bound[region] = sub.reshape(shape)
    if not margins:
        return ReferenceFragments(tri_id=tri_id, bary=bary, depth=depth)
    return ReferenceFragments(tri_id=tri_id, bary=bary, depth=depth, decided=decided,
                              bary_bound=bary_bound, depth_bound=depth_bound)


def _snap_bounds(m: np.ndarray, z: np.ndarray, beta: np.ndarray, total: np.ndarray,
                 per_px: np.ndarray, snap_px: float) -> tuple[np.ndarray, np.ndarray]:
    """How far depth and the perspective-correct weights at each point (K,) can move
    when the vertices move by snap_px: twice snap_px times their screen gradient
    (first order, doubled for the rest), plus float32's part."""
    inv = np.linalg.inv(m)
    grad_beta = inv[:, :2] * per_px                    # (3, 2) d beta / d pixel
    depth_grad = 0.5 * np.linalg.norm(z @ grad_beta)   # z01 is affine in the screen
    grad_total = grad_beta.sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # d(beta_i / total) = (g_i total - beta_i g_total) / total^2, per axis
        g = (grad_beta[:, None, :] * total[None, :, None]
             - beta[:, :, None] * grad_total[None, None, :]) / (total ** 2)[None, :, None]
        weight_grad = np.nan_to_num(np.linalg.norm(g, axis=2).max(axis=0), nan=np.inf)
    depth_bound = np.full(total.shape, 2 * snap_px * depth_grad + DEPTH_FLOAT_ERROR)
    return depth_bound, 2 * snap_px * weight_grad + WEIGHT_FLOAT_ERROR


def _reaching(clip: np.ndarray, faces: np.ndarray, resolution: tuple[int, int],
              rows: tuple[int, int], margin: float) -> np.ndarray:
    """The faces that may reach a pixel centre of image rows [first, last) (within
    `margin` pixels): those with a vertex at or behind the eye, and those whose screen
    bounding box, grown by the margin, holds a pixel centre. One vectorized pass, so
    the loop over faces skips the many of a dense mesh that reach none."""
    height, width = resolution
    v = clip[faces]                                     # (M, 3, 4)
    behind = (v[..., 3] <= 0).any(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (v[..., 0] / v[..., 3] + 1) * 0.5 * width - 0.5     # pixel-centre units
        y = (1 - v[..., 1] / v[..., 3]) * 0.5 * height - 0.5
    slack = margin + 1e-6  # the division's rounding
    x0, x1 = np.ceil(x.min(axis=1) - slack), np.floor(x.max(axis=1) + slack)
    y0, y1 = np.ceil(y.min(axis=1) - slack), np.floor(y.max(axis=1) + slack)
    reach = (x0 <= np.minimum(x1, width - 1)) & (np.maximum(x0, 0) <= x1) \
        & (np.maximum(y0, rows[0]) <= np.minimum(y1, rows[1] - 1))
    return np.flatnonzero(behind | (reach & np.isfinite(x).all(axis=1)
                                    & np.isfinite(y).all(axis=1)))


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


def light(points: np.ndarray, normals: np.ndarray, eye: np.ndarray, materials: Materials,
          lights: tuple[Light, ...], specular_model: str) -> tuple[np.ndarray, np.ndarray]:
    """The lighting model (kernels/lighting.h) for K points, each with its material.

    Returns the two terms (K, 3) of colour = texture * first + second.
    """
    diffuse = np.repeat(materials.ambient[:, None], 3, axis=1)
    spec = np.zeros_like(diffuse)
    view = eye - points
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    for lamp in lights:
        radiance = np.asarray(lamp.color) * lamp.intensity
        if lamp.kind == "point":
            to_light = np.asarray(lamp.position) - points
            to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
        else:
            towards = -np.asarray(lamp.direction)
            to_light = np.broadcast_to(towards / np.linalg.norm(towards), points.shape)
        ndl = (normals * to_light).sum(axis=1)
        lit = ndl > 0
        diffuse += np.where(lit[:, None], radiance * (materials.diffuse * ndl)[:, None], 0.0)
        if specular_model == "phong":
            reflected = 2 * ndl[:, None] * normals - to_light
            s = np.maximum((reflected * view).sum(axis=1), 0.0)
        else:
            half = to_light + view
            half /= np.linalg.norm(half, axis=1, keepdims=True)
            s = np.maximum((normals * half).sum(axis=1), 0.0)
        with np.errstate(divide="ignore"):
            term = materials.specular * s ** materials.shininess
        spec += np.where(lit[:, None], radiance * term[:, None], 0.0)
    return materials.base * diffuse, spec


@dataclass(frozen=True)
class Materials:
    """Material coefficients as float64 arrays, one row per point (or per mesh)."""

    base: np.ndarray        # (K, 3)
    ambient: np.ndarray     # (K,)
    diffuse: np.ndarray
    specular: np.ndarray
    shininess: np.ndarray

    @classmethod
    def of(cls, scene: Scene) -> Materials:
        ms = [m.material for m in scene.meshes]
        return cls(base=np.array([m.base_color for m in ms]).reshape(-1, 3),
                   **{name: np.array([getattr(m, name) for m in ms], np.float64)
                      for name in ("ambient", "diffuse", "specular", "shininess")})

    def __getitem__(self, index: np.ndarray) -> Materials:
        return Materials(self.base[index], self.ambient[index], self.diffuse[index],
                         self.specular[index], self.shininess[index])


@dataclass(frozen=True)
class ReferenceFrame:
    color: np.ndarray   # (H, W, 4) float64, premultiplied
    depth: np.ndarray   # (H, W), sample nearest the pixel centre
    tri_id: np.ndarray  # (H, W)


def render(scene: Scene, options: RenderOptions | None = None, *,
           resolution: tuple[int, int], band_samples: int = 2_000_000,
           **overrides: Any) -> ReferenceFrame:
    """The same image as clraster.render, in float64, from options.spp (a square)
    samples, each of options.msaa samples (frame/msaa.py: a pixel's colour shaded once
    for each triangle its samples see, at the centroid of those samples, the centre
    where it covers them all, weighted by their share);
    options as render() takes them (the truth has no tile size, texture filter or
    analytic edge blend, `aa`, an approximation of what its samples give: those, the
    ubershader and the outputs do not change it). Depth and ids are those of the
    first sample of the (super)sample nearest the pixel centre.

    The frame is made in bands of rows holding at most about `band_samples` samples,
    which bounds the memory whatever the resolution and spp.
    """
    options = RenderOptions.of(options, "reference.render", **overrides)
    shading, interpolation, spp = options.shading, options.interpolation, options.spp
    cull, specular_model = options.cull, options.specular_model
    height, width = resolution
    factor = math.isqrt(spp)
    textured = any(m.material.textured for m in scene.meshes)
    flat = flatten(scene, normals=shading != "flat", uv=textured, object_space=textured,
                   tangents=shading == "phong" and any(
                       m.material.normal_texture is not None for m in scene.meshes))
    view_proj = scene.camera.view_proj((height, width))
    clip = np.column_stack([flat.positions, np.ones(len(flat.positions))]) @ view_proj.T
    band = max(1, band_samples // (width * factor * factor * options.msaa))  # rows a band
    face_cull = [scene.meshes[i].cull for i in flat.face_mesh] \
        if any(m.cull != "none" for m in scene.meshes) else None
    seen = _cutouts(scene, flat)
    blended = np.array([m.material.alpha_mode == "blend" for m in scene.meshes])
    transparent = blended[flat.face_mesh] if blended.any() else None
    if transparent is not None:
        if options.msaa > 1 or options.aa != "none":
            raise ValueError("msaa/aa: transparency is not antialiased by msaa or aa yet")
        seen = _without(seen, transparent)
    color = np.zeros((height, width, 4))
    depth = np.zeros((height, width))
    tri_id = np.zeros((height, width), np.int64)
    centre = factor // 2
    offsets = sample_offsets(options.msaa)
    for y0 in range(0, height, band):
        y1 = min(y0 + band, height)
        planes = [rasterize(clip, flat.faces, (height * factor, width * factor), cull,
                            rows=(y0 * factor, y1 * factor), face_cull=face_cull, seen=seen,
                            sample_offset=offset) for offset in offsets]
        samples = 0.0
        for s, frags in enumerate(planes):
            if len(planes) > 1:
                frags = _at_centroids(clip, flat.faces, planes, frags, offsets,
                                      (height * factor, width * factor), y0 * factor)
            rgb = _shade(scene, flat, clip, frags, shading, interpolation, specular_model)
            covered = frags.tri_id >= 0
            rgba = np.where(covered[..., None],
                            np.concatenate([rgb, np.ones_like(rgb[..., :1])], 2),
                            np.asarray(scene.background))
            # shaded where no earlier sample sees the same triangle (or nothing), for
            # the share of the samples that see it
            first = np.all([p.tri_id != frags.tri_id for p in planes[:s]], axis=0)
            share = np.sum([p.tri_id == frags.tri_id for p in planes], axis=0) / len(planes)
            samples = samples + (first * share)[..., None] * rgba
        if transparent is not None:
            samples = _blend_layers(scene, flat, clip, transparent, planes[0].depth, samples,
                                    (height * factor, width * factor),
                                    (y0 * factor, y1 * factor), cull, face_cull, options)
        color[y0:y1] = samples.reshape(y1 - y0, factor, width, factor, 4).mean(axis=(1, 3))
        depth[y0:y1] = planes[0].depth[centre::factor, centre::factor]
        tri_id[y0:y1] = planes[0].tri_id[centre::factor, centre::factor]
    return ReferenceFrame(color=color, depth=depth, tri_id=tri_id)


def _at_centroids(clip: np.ndarray, faces: np.ndarray, planes: list[ReferenceFragments],
                  frags: ReferenceFragments, offsets: list[tuple[float, float]],
                  resolution: tuple[int, int], first_row: int) -> ReferenceFragments:
    """A multisampled plane's fragments with each covered pixel's weights moved to
    where its triangle is shaded there: the pixel centre where every sample sees the
    triangle, else the centroid of the samples that do (inside the triangle's convex
    footprint, never extrapolated); the perspective-correct weights of the input face
    at that point, solved as rasterize solves them."""
    covered = frags.tri_id >= 0
    if not covered.any():
        return frags
    sees = np.stack([p.tri_id == frags.tri_id for p in planes])      # (S, H, W)
    dx, dy = (np.array([o[axis] for o in offsets])[:, None, None] for axis in (0, 1))
    count = sees.sum(axis=0)
    every = count == len(planes)
    cx = np.where(every, 0.0, (sees * dx).sum(axis=0) / np.maximum(count, 1))
    cy = np.where(every, 0.0, (sees * dy).sum(axis=0) / np.maximum(count, 1))
    height, width = resolution
    sx, sy = sample_grid(height, width)
    rows, cols = np.nonzero(covered)
    point = np.stack([sx[rows + first_row, cols] + cx[covered] * (2.0 / width),
                      sy[rows + first_row, cols] - cy[covered] * (2.0 / height),
                      np.ones(len(rows))], axis=1)
    m = np.transpose(clip[faces[frags.tri_id[covered]]][:, :, [0, 1, 3]], (0, 2, 1))
    beta = np.linalg.solve(m, point[..., None])[..., 0]
    bary = frags.bary.copy()
    bary[covered] = beta[:, 1:] / beta.sum(axis=1, keepdims=True)
    return replace(frags, bary=bary)


def _without(seen: Callable[[int, np.ndarray], np.ndarray] | None, dropped: np.ndarray
             ) -> Callable[[int, np.ndarray], np.ndarray]:
    """`seen` with the faces marked in `dropped` nowhere."""
    def seen_here(t: int, weights: np.ndarray) -> np.ndarray:
        if dropped[t]:
            return np.zeros(weights.shape[1], bool)
        return np.ones(weights.shape[1], bool) if seen is None else seen(t, weights)
    return seen_here


def _blend_layers(scene: Scene, flat: FlatScene, clip: np.ndarray, transparent: np.ndarray,
                  opaque_depth: np.ndarray, rgba: np.ndarray, resolution: tuple[int, int],
                  rows: tuple[int, int], cull: str, face_cull: list[str] | None,
                  options: RenderOptions) -> np.ndarray:
    """The transparent surfaces in front of the opaque ones laid over `rgba`, the
    nearest options.layers of them in the visibility order (depth, then the earlier
    face), from the farthest to the nearest, alpha = opacity times the texture's alpha
    (bilinear, level 0) times the interpolated vertex alpha, as frame/blend.py. Each
    blended face is rasterized alone over the rows it may reach and inserted into the
    nearest `layers` kept so far."""
    shape = opaque_depth.shape
    count = options.layers
    # the nearest `count` fragments so far, in order, each face inserted in turn (faces
    # in ascending order: of equal depths the one already there stays first)
    depth = np.full((count, *shape), np.inf)
    tri = np.full((count, *shape), -1)
    bary = np.zeros((count, *shape, 2))
    first_row = rows[0]
    for t in _reaching(clip, flat.faces, resolution, rows, 0.0):
        if not transparent[t]:
            continue
        region, _ = _candidate_region(clip[flat.faces[t]], *resolution)
        lo, hi = max(region.start, rows[0]), min(region.stop, rows[1])
        if lo >= hi:
            continue
        frags = rasterize(clip, flat.faces[[t]], resolution, cull, rows=(lo, hi),
                          face_cull=None if face_cull is None else [face_cull[t]])
        band = slice(lo - first_row, hi - first_row)
        z = np.where((frags.tri_id >= 0) & (frags.depth < opaque_depth[band]), frags.depth,
                     np.inf)
        # the face's fragment after those kept (a stable sort keeps them first on ties)
        order = np.argsort(np.concatenate([depth[:, band], z[None]]), axis=0,
                           kind="stable")[:count]
        for kept, new, pick in ((depth, z, order), (tri, np.full(z.shape, t), order),
                                (bary, frags.bary, order[..., None])):
            kept[:, band] = np.take_along_axis(np.concatenate([kept[:, band], new[None]]),
                                               pick, 0)
    out = rgba
    for k in reversed(range(count)):
        valid = np.isfinite(depth[k])
        layer = ReferenceFragments(tri_id=np.where(valid, tri[k], -1), depth=depth[k],
                                   bary=bary[k])
        rgb = _shade(scene, flat, clip, layer, options.shading, options.interpolation,
                     options.specular_model)
        t = layer.tri_id[valid]
        mesh = flat.face_mesh[t]
        a = np.array([m.material.opacity for m in scene.meshes])[mesh]
        b = layer.bary[valid]
        w = np.column_stack([1 - b.sum(axis=1), b])
        for m in np.unique(mesh):
            texture = scene.meshes[m].material.texture
            if texture is not None:
                sel = mesh == m
                st = np.einsum("nk,nkc->nc", w[sel], flat.uv[flat.faces[t[sel]]])
                a[sel] *= bilinear(texture, st)[:, 3]
        if flat.alpha is not None:  # vertex alpha, interpolated as the colours are
            a *= np.einsum("nk,nk->n", w, flat.alpha[flat.faces[t]])
        alpha = np.zeros(shape)
        alpha[valid] = a
        shaded = np.concatenate([rgb, np.ones((*shape, 1))], axis=2)
        out = np.where(valid[..., None], alpha[..., None] * shaded
                       + (1 - alpha[..., None]) * out, out)
    return out


def _cutouts(scene: Scene, flat: FlatScene) -> Callable[[int, np.ndarray], np.ndarray] | None:
    """The alpha test of masked materials: opacity times the texture's alpha (level 0,
    bilinear, at the per-vertex texture coordinates interpolated, as kernels/raster.cl
    does) times the interpolated vertex alpha, against the cutoff; None without
    masked materials."""
    masked = [m.material.alpha_mode == "mask" for m in scene.meshes]
    if not any(masked):
        return None

    def seen(t: int, weights: np.ndarray) -> np.ndarray:
        mesh = flat.face_mesh[t]
        if not masked[mesh]:
            return np.ones(weights.shape[1], bool)
        material = scene.meshes[mesh].material
        alpha = np.full(weights.shape[1], material.opacity)
        if material.texture is not None:
            alpha = alpha * bilinear(material.texture, weights.T @ flat.uv[flat.faces[t]])[:, 3]
        if flat.alpha is not None:
            alpha = alpha * (weights.T @ flat.alpha[flat.faces[t]])
        return alpha >= material.alpha_cutoff
    return seen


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


def _texture_at(scene: Scene, flat: FlatScene, t: np.ndarray, weights: np.ndarray,
                which: str) -> tuple[np.ndarray, np.ndarray]:
    """A material texture (`which`: "texture", "normal_texture" or "emissive_texture")
    at each covered sample: (K, 4) texels (1 where the material has none) and (K,)
    where it has one."""
    out = np.ones((len(t), 4))
    has = np.zeros(len(t), bool)
    mesh_of = flat.face_mesh[t]
    for i, mesh in enumerate(scene.meshes):
        material = mesh.material
        texture = getattr(material, which)
        here = mesh_of == i
        if texture is None or not here.any():
            continue
        face = flat.faces[t[here]]
        w = weights[here][..., None]
        mapping = material.mapping
        if mapping is not None and mapping.per_pixel:
            p = (w * flat.obj_positions[face]).sum(axis=1)
            n, _ = unit_vectors((w * flat.obj_normals[face]).sum(axis=1))
            st = apply_st(material.uv_matrix(), map_points(
                mapping, p, n, eye=mesh.to_object(scene.camera.eye), centroid=flat.centroids[i]))
        else:
            st = (w * flat.uv[face]).sum(axis=1)
        out[here] = bilinear(texture, st)
        has[here] = True
    return out, has


def _bent_normals(scene: Scene, flat: FlatScene, t: np.ndarray, weights: np.ndarray,
                  n: np.ndarray) -> np.ndarray:
    """Unit normals n bent by the normal maps: the map's 2 c - 1 (x, y times
    normal_scale) in the frame of the interpolated tangent made orthogonal to n and the
    bitangent w n x t."""
    texel, has = _texture_at(scene, flat, t, weights, "normal_texture")
    if not has.any():
        return n
    scale = np.array([m.material.normal_scale for m in scene.meshes])[flat.face_mesh[t]]
    local = 2 * texel[:, :3] - 1
    local[:, :2] *= scale[:, None]
    frames = (weights[..., None] * flat.tangents[flat.faces[t]]).sum(axis=1)
    tangent, ok = unit_vectors(frames[:, :3] - n * (frames[:, :3] * n).sum(axis=1,
                                                                          keepdims=True))
    bitangent = np.where(frames[:, 3:] < 0, -1.0, 1.0) * np.cross(n, tangent)
    bent, _ = unit_vectors(local[:, :1] * tangent + local[:, 1:2] * bitangent
                           + local[:, 2:] * n)
    return np.where((has & ok)[:, None], bent, n)


def _emission(scene: Scene, flat: FlatScene, t: np.ndarray, weights: np.ndarray
              ) -> np.ndarray | float:
    """(K, 3) the light each sample gives off (emissive times its texture), or 0."""
    if not any(m.material.emits for m in scene.meshes):
        return 0.0
    factor = np.array([m.material.emissive for m in scene.meshes])[flat.face_mesh[t]]
    texel, _ = _texture_at(scene, flat, t, weights, "emissive_texture")
    return factor * texel[:, :3]


def _shade(scene: Scene, flat: FlatScene, clip: np.ndarray, frags: ReferenceFragments,
           shading: str, interpolation: str, specular_model: str) -> np.ndarray:
    h, w = frags.tri_id.shape
    rgb = np.zeros((h, w, 3))
    covered = frags.tri_id >= 0
    if not covered.any():
        return rgb
    t = frags.tri_id[covered]
    b12 = frags.bary[covered]
    weights = np.column_stack([1 - b12.sum(axis=1), b12])      # (K, 3) perspective
    face = flat.faces[t]
    if interpolation == "screen":
        weights = weights * clip[face, 3]
        weights /= weights.sum(axis=1, keepdims=True)
    eye = np.asarray(scene.camera.eye)
    materials = Materials.of(scene)[flat.face_mesh[t]]
    p = flat.positions[face]                                    # (K, 3, 3)
    geo_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    point = (weights[..., None] * p).sum(axis=1)
    back = (geo_n * (eye - point)).sum(axis=1) < 0

    def lit(points, normals, mats):
        return light(points, normals, eye, mats, scene.lights, specular_model)

    albedo = _texture_at(scene, flat, t, weights, "texture")[0][:, :3] \
        if flat.uv is not None else 1.0
    if shading == "flat":
        centroid, n = flat.face_centroids[t], flat.face_normals[t]
        n = np.where(((eye - centroid) * n).sum(axis=1, keepdims=True) >= 0, n, -n)
        diffuse, spec = lit(centroid, n, materials)
        if flat.colors is not None:
            diffuse = diffuse * flat.face_colors[t]
    elif shading == "gouraud":
        vn = flat.normals[face]                                  # (K, 3, 3)
        sign = np.where(back, -1.0, 1.0)[:, None, None]
        corner_d, corner_s = lit(p.reshape(-1, 3), (vn * sign).reshape(-1, 3),
                                 materials[np.repeat(np.arange(len(t)), 3)])
        if flat.colors is not None:  # each vertex lit with its own colour
            corner_d = corner_d * flat.colors[face].reshape(-1, 3)
        diffuse = (weights[..., None] * corner_d.reshape(-1, 3, 3)).sum(axis=1)
        spec = (weights[..., None] * corner_s.reshape(-1, 3, 3)).sum(axis=1)
    else:
        n = (weights[..., None] * flat.normals[face]).sum(axis=1)
        n, ok = unit_vectors(n)
        fallback, _ = unit_vectors(geo_n)
        n = np.where(ok[:, None], n, fallback)
        if flat.tangents is not None:
            n = _bent_normals(scene, flat, t, weights, n)
        n = np.where(back[:, None], -n, n)
        diffuse, spec = lit(point, n, materials)
        if flat.colors is not None:
            diffuse = diffuse * (weights[..., None] * flat.colors[face]).sum(axis=1)
    rgb[covered] = albedo * diffuse + spec + _emission(scene, flat, t, weights)
    return rgb
