"""The stability cases of the benchmark report: stiff and extreme inputs, each rendered
by the float32 kernels for every tile size and measured against the float64
reference. Each case states the bound its error must stay within; the tests check
the bounds, the benchmark reports the figures.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import reference
from ..context import Context
from ..frame.raster import rasterize
from ..frame.render import render
from ..frame.sample import sample
from ..frame.vertex import to_clip
from ..scene.meshes import MeshData, icosphere
from ..scene.model import Camera, Light, Material, Mesh, Scene
from ..scene.textures import Texture, checkerboard

TILES = (8, 16, 32, 64)


@dataclass(frozen=True)
class CaseResult:
    """One case: what was measured, its worst and 99th-percentile value, the bound the
    worst must stay within, and whether the output was finite and the same for every
    tile size."""

    case: str
    metric: str
    worst: float
    p99: float
    bound: float
    finite: bool
    tile_invariant: bool

    @property
    def ok(self) -> bool:
        return self.finite and self.tile_invariant and self.worst <= self.bound


def _ndc(px: np.ndarray, res: tuple[int, int]) -> np.ndarray:
    h, w = res
    px = np.asarray(px, np.float64)
    return np.column_stack([px[:, 0] / w * 2 - 1, 1 - px[:, 1] / h * 2, np.zeros(len(px)),
                            np.ones(len(px))]).astype(np.float32)


def _raster_case(ctx, name, pos, tris, res, bound, metric="weight error") -> CaseResult:
    frags = [rasterize(ctx, pos, tris, res, tile_size=t) for t in TILES]
    same = all(np.array_equal(f.tri_id, frags[0].tri_id) and np.array_equal(f.bary, frags[0].bary)
               and np.array_equal(f.depth, frags[0].depth) for f in frags[1:])
    f = frags[0]
    ref = reference.rasterize(pos, tris, res)
    agree = (f.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    err = np.abs(f.bary[agree] - ref.bary[agree]).max(axis=1) if agree.any() else np.zeros(1)
    finite = bool(np.isfinite(f.bary).all() and np.isfinite(f.depth[f.tri_id >= 0]).all())
    return CaseResult(name, metric, float(err.max()), float(np.quantile(err, 0.99)), bound,
                      finite, same)


def render_case(ctx, name, scene, res, bound, **kw) -> CaseResult:
    frames = [render(ctx, scene, resolution=res, tile_size=t, **kw) for t in TILES]
    same = all(np.array_equal(f.color, frames[0].color) for f in frames[1:])
    ref = reference.render(scene, resolution=res, shading=kw.get("shading", "phong"))
    f = frames[0]
    agree = (f.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    err = np.abs(f.color - ref.color)[agree].max(axis=1) if agree.any() else np.zeros(1)
    return CaseResult(name, "color error", float(err.max()), float(np.quantile(err, 0.99)),
                      bound, bool(np.isfinite(f.color).all()), same)


def sphere(material: Material | None = None, lights=None, camera=None) -> Scene:
    mesh = Mesh(icosphere(2), material or Material(base_color=(0.9, 0.6, 0.4), specular=0.5))
    return Scene((mesh,), camera=camera or Camera(eye=(0.5, 1.0, 3.0)),
                 lights=lights or (Light(direction=(-1, -1, -1)),
                                   Light("point", position=(2, 3, 2), intensity=0.5)))


def needles(ctx: Context) -> CaseResult:
    """1. Needles of aspect ratio 1e2 to 1e6, and zero-area triangles."""
    res = (64, 64)
    pts = []
    for k, aspect in enumerate((1e2, 1e4, 1e6)):
        y, width = 8 + 16 * k, 60.0 / aspect
        pts += [[2, y], [62, y + width], [2, y + 2 * width]]
    pts += [[5, 5], [10, 10], [15, 15]]   # collinear
    return _raster_case(ctx, "slivers, needles, zero area", _ndc(np.array(pts), res),
                        np.arange(12).reshape(4, 3), res, 1e-2)


def huge_coordinates(ctx: Context) -> CaseResult:
    """2. Vertices at 1e6 to 1e30 in clip space, covering the screen."""
    res = (32, 32)
    pos, tris = [], []
    for k, s in enumerate((1e6, 1e15, 1e30)):
        pos += [[-s, -s, 0.1 * k, 1], [s, -s, 0.1 * k, 1], [0, s, 0.1 * k, 1]]
        tris.append([3 * k, 3 * k + 1, 3 * k + 2])
    return _raster_case(ctx, "huge coordinates (1e6 to 1e30)", np.array(pos, np.float32),
                        np.array(tris), res, 1e-3)


def near_plane(ctx: Context) -> CaseResult:
    """3. A floor from behind the eye to far away, crossing the near plane at a graze."""
    cam = Camera(eye=(0, 1, 0), target=(0, 0.95, -5), near=0.5, far=50.0, fov_y=60)
    verts = np.array([[-4, 0, 3], [4, 0, 3], [4, 0, -30], [-4, 0, -30.0]])
    pos = to_clip(verts, cam.view_proj((1, 1))).astype(np.float32)
    return _raster_case(ctx, "near plane, grazing", pos, np.array([[0, 1, 2], [0, 2, 3]]),
                        (48, 48), 1e-3)


def depth_range(ctx: Context) -> CaseResult:
    """4. Near 1e-3, far 1e6: two floors 1 unit apart at 50 units."""
    cam = Camera(eye=(0, 0, 0), target=(0, 0, -1), near=1e-3, far=1e6, fov_y=60)
    quad = np.array([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0.0]])
    verts = np.vstack([quad + [0, 0, -51], quad + [0, 0, -50]])
    tris = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    pos = to_clip(verts, cam.view_proj((1, 1))).astype(np.float32)
    result = _raster_case(ctx, "depth: near 1e-3, far 1e6", pos, tris, (32, 32), 1e-3)
    f = rasterize(ctx, pos, tris, (32, 32))
    wrong = float((f.tri_id < 2).mean())  # the farther floor must never show
    return dataclasses.replace(result, metric="share of pixels with the wrong floor",
                               worst=wrong, p99=wrong, bound=0.0)


def watertight(ctx: Context) -> CaseResult:
    """5. A random closed mesh: pixels covered other than once by its front faces."""
    rng = np.random.default_rng(1)
    mesh = icosphere(1)
    verts = mesh.vertices * rng.uniform(0.85, 1.0, (len(mesh.vertices), 1))
    pos = to_clip(verts, Camera(eye=(0.3, 0.4, 3.0), fov_y=50).view_proj((1, 1)))
    pos = pos.astype(np.float32)
    counts = np.zeros((48, 48), int)
    back = np.zeros((48, 48), int)
    for tri in mesh.faces:
        counts += rasterize(ctx, pos, tri[None], (48, 48), cull="back").tri_id >= 0
        back += rasterize(ctx, pos, tri[None], (48, 48), cull="front").tri_id >= 0
    bad = float((counts != back).mean())
    return CaseResult("watertightness (random closed mesh)", "share of pixels hit unevenly",
                      bad, bad, 0.0, True, True)


def corrugated_normals(ctx: Context) -> CaseResult:
    """6. A corrugated strip whose averaged normals cancel (docs/shading-methods.md, section 2)."""
    x = np.linspace(-1, 1, 9)
    z = np.where(np.arange(9) % 2 == 0, 0.0, 0.25)
    verts = np.concatenate([np.column_stack([x, np.full(9, -1.0), z]),
                            np.column_stack([x, np.full(9, 1.0), z])])
    faces = np.array([[i, i + 1, i + 10] for i in range(8)] + [[i, i + 10, i + 9]
                                                                 for i in range(8)])
    scene = Scene((Mesh(MeshData(verts, faces), normal_weighting="mean"),),
                  camera=Camera(eye=(0.3, 0.2, 3.0)))
    return render_case(ctx, "normals that cancel (corrugated)", scene, (40, 40), 5e-3)


def stiff_specular(ctx: Context) -> CaseResult:
    """7. A specular exponent of 1e4: highlights thinner than a pixel."""
    scene = sphere(Material(base_color=(0.9, 0.6, 0.4), specular=1.0, shininess=1e4))
    return render_case(ctx, "specular exponent 1e4", scene, (48, 48), 5e-3)


def many_lights(ctx: Context) -> CaseResult:
    """7. 41 point lights, one of them on the surface."""
    rng = np.random.default_rng(0)
    lights = tuple(Light("point", position=tuple(p), intensity=0.05)
                   for p in rng.normal(size=(40, 3)) * 3)
    lights += (Light("point", position=(0.0, 1.0, 0.0), intensity=0.5),)
    return render_case(ctx, "41 lights, one on the surface", sphere(lights=lights),
                        (40, 40), 1e-2)


def texture_extremes(ctx: Context) -> CaseResult:
    """8. One pixel over a whole 4096x4096 texture; coordinates at 2**20."""
    img = checkerboard(4096, 64)
    tex = Texture(img)
    st = np.array([[0.5, 0.5]], np.float32)
    errs = []
    for f in ("trilinear", "aniso", "bilinear_mip"):
        out = sample(ctx, tex, st, np.array([[1.0, 0]], np.float32),
                     np.array([[0, 1.0]], np.float32), filter=f)
        errs.append(float(np.abs(out - img.mean(axis=(0, 1), dtype=np.float64)).max()))
    small = Texture(np.random.default_rng(2).random((8, 8, 3)).astype(np.float32))
    zero = np.zeros((1, 2), np.float32)
    far = np.array([[0.3, 0.7]], np.float32) + np.float32(2.0**20)
    stored = (far.astype(np.float64) - 2.0**20).astype(np.float32)
    errs.append(float(np.abs(sample(ctx, small, far, zero, zero, filter="nearest")
                             - sample(ctx, small, stored, zero, zero, filter="nearest")).max()))
    return CaseResult("textures: whole 4096 texture in a pixel, s at 2**20", "value error",
                      max(errs), float(np.quantile(errs, 0.99)), 1e-4, True, True)


def resolutions(ctx: Context) -> CaseResult:
    """9. 1x1 and 1x4096 frames, a size no tile divides."""
    scene = sphere()
    worst = 0.0
    finite = True
    for res in ((1, 1), (1, 4096), (37, 101)):
        case = render_case(ctx, "", scene, res, 1.0)
        worst = max(worst, case.worst)
        finite &= case.finite
    return CaseResult("resolutions 1x1, 1x4096, 37x101", "color error", worst, worst, 5e-3,
                      finite, True)


def precision(ctx: Context) -> CaseResult:
    """10. A plain scene: the float32 kernels against the float64 reference."""
    return render_case(ctx, "precision: float32 kernels, float64 reference", sphere(),
                        (64, 64), 5e-3)


CASES: tuple[Callable[[Context], CaseResult], ...] = (
    needles, huge_coordinates, near_plane, depth_range, watertight, corrugated_normals,
    stiff_specular, many_lights, texture_extremes, resolutions, precision)


def run_all(ctx: Context) -> list[CaseResult]:
    return [case(ctx) for case in CASES]
