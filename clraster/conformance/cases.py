"""Random raster cases, one generator per path of the pipeline, each replayable from
its (path, seed): `make_case("near-1", 1234)` is the same case on every machine.

A triangle case is clip-space float32 positions and faces, rasterized by
`clraster.rasterize`; a mesh case is a Scene, rendered by `clraster.render`, whose
vertices reach clip space through the vertex stage (the device kernel with float64
where the scene's box lies inside the clip planes, or from
DEVICE_PROJECTION_MIN_VERTICES vertices; else numpy)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from ..frame.clip import GUARD_BAND_PX
from ..frame.vertex import DEVICE_PROJECTION_MIN_VERTICES
from ..modes import MSAA_COUNTS
from ..reference import sample_offsets
from ..scene.meshes import MeshData, icosphere, uv_sphere
from ..scene.model import Camera, Material, Mesh, Scene


@dataclass(frozen=True)
class RasterCase:
    """One case. path: the generator's name; seed: its seed. resolution (H, W).
    clip (N, 4) float32 and faces (M, 3) int32 for a triangle case; scene for a mesh
    case (then clip and faces are None). msaa, sample: the case is rasterized at
    sample `sample` of `msaa` (modes.SAMPLE_POSITIONS) instead of the pixel centre (a
    mesh case, rendered with msaa, at its first; an msaa-planes case at every sample
    in one multisampled raster, each judged at its own)."""

    path: str
    seed: int
    resolution: tuple[int, int]
    clip: np.ndarray | None = None
    faces: np.ndarray | None = None
    scene: Scene | None = None
    msaa: int = 1
    sample: int = 0

    @property
    def sample_offset(self) -> tuple[float, float]:
        """Where the samples lie, from each pixel centre (pixels, x right, y down)."""
        return sample_offsets(self.msaa)[self.sample]


def _resolution(rng: np.random.Generator) -> tuple[int, int]:
    """Small frames, sides that are and are not multiples of the tile sizes."""
    return int(rng.integers(8, 97)), int(rng.integers(8, 129))


def _ndc_triangles(rng: np.random.Generator, n: int, spread: float = 1.2) -> np.ndarray:
    """(n, 3, 4) triangles around the screen, every vertex in front (w in [0.3, 4])."""
    centre = rng.uniform(-1, 1, (n, 1, 2))
    size = 10.0 ** rng.uniform(-1.5, 0.3, (n, 1, 1))
    xy = centre + spread * size * rng.normal(0, 1, (n, 3, 2))
    z = rng.uniform(-0.95, 0.95, (n, 3, 1))
    w = rng.uniform(0.3, 4.0, (n, 3, 1))
    return np.concatenate([xy * w, z * w, w], axis=2)


def _triangle_case(path: str, seed: int, res: tuple[int, int], tris: np.ndarray) -> RasterCase:
    tris = np.asarray(tris, np.float64)
    return RasterCase(path, seed, res, clip=tris.reshape(-1, 4).astype(np.float32),
                      faces=np.arange(3 * len(tris), dtype=np.int32).reshape(-1, 3))


def _inside(rng, seed):
    res = _resolution(rng)
    tris = _ndc_triangles(rng, int(rng.integers(1, 7)), spread=0.5)
    tris[..., :2] = np.clip(tris[..., :2], -tris[..., 3:4], tris[..., 3:4])
    return _triangle_case("inside", seed, res, tris)


def _behind_near(rng, seed, count: int, path: str):
    """`count` vertices of each triangle outside the near plane (z < -w) or behind the
    eye (w <= 0, z either side of -w), the others anywhere in depth, the far plane
    included (z > w)."""
    res = _resolution(rng)
    tris = _ndc_triangles(rng, int(rng.integers(1, 5)))
    tris[..., 2] = rng.uniform(-1.0, 1.6, tris.shape[:2]) * tris[..., 3]
    for tri in tris:
        behind = rng.choice(3, count, replace=False)
        w = rng.uniform(-3.0, 1.0, count)
        tri[behind, 3] = w
        tri[behind, 2] = np.where(w > 0, -w - rng.uniform(0.01, 2.0, count),
                                  rng.uniform(-3.0, 3.0, count))
        tri[behind, :2] *= rng.uniform(0.2, 3.0)
    return _triangle_case(path, seed, res, tris)


def _w_near_zero(rng, seed):
    """A vertex with |w| between 1e-12 and 1e-2, of either sign."""
    res = _resolution(rng)
    tris = _ndc_triangles(rng, int(rng.integers(1, 4)))
    for tri in tris:
        k = rng.integers(3)
        w = 10.0 ** rng.uniform(-12, -2) * rng.choice([-1.0, 1.0])
        tri[k, :2] = rng.uniform(-1, 1, 2)
        tri[k, 2] = rng.uniform(-1, 1) * abs(w)
        tri[k, 3] = w
    return _triangle_case("w-near-0", seed, res, tris)


def _guard_band(rng, seed):
    """A vertex past the guard band (the clip stage cuts it there) or just inside it."""
    res = _resolution(rng)
    tris = _ndc_triangles(rng, int(rng.integers(1, 4)))
    band = GUARD_BAND_PX * 2.0 / min(res)
    for tri in tris:
        k = rng.integers(3)
        direction = rng.normal(0, 1, 2)
        tri[k, :2] = direction / np.linalg.norm(direction) * band * 10.0 ** rng.uniform(-1, 3) \
            * tri[k, 3]
    return _triangle_case("guard-band", seed, res, tris)


def _scaled(rng, seed):
    """Any triangle case with its homogeneous coordinates scaled by 1e-3 to 1e30: the
    same picture, other magnitudes."""
    base = [_inside, _near_one, _guard_band][rng.integers(3)](rng, seed)
    scale = 10.0 ** rng.uniform(-3, 30)
    return RasterCase("scale", seed, base.resolution,
                      clip=(base.clip.astype(np.float64) * scale).astype(np.float32),
                      faces=base.faces)


def _pixels(res: tuple[int, int], xy: np.ndarray, z: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Clip-space (..., 4) points at pixel coordinates xy (x right, y down)."""
    h, wd = res
    ndc = np.stack([xy[..., 0] / wd * 2 - 1, 1 - xy[..., 1] / h * 2], axis=-1)
    return np.concatenate([ndc * w[..., None], (z * w)[..., None], w[..., None]], axis=-1)


def _sliver(rng, seed):
    """Needles (aspect up to 1e6) and slivers (a vertex near the opposite edge)."""
    res = _resolution(rng)
    h, wd = res
    tris = []
    for _ in range(int(rng.integers(1, 5))):
        a = rng.uniform([0, 0], [wd, h])
        b = rng.uniform([0, 0], [wd, h])
        normal = np.array([a[1] - b[1], b[0] - a[0]])
        normal /= max(np.linalg.norm(normal), 1e-9)
        width = 10.0 ** rng.uniform(-6, 0)
        c = a + (b - a) * rng.uniform(-0.5, 1.5) + normal * width
        xy = np.array([a, b, c])
        tris.append(_pixels(res, xy, rng.uniform(-0.9, 0.9, 3), rng.uniform(0.5, 2.0, 3)))
    return _triangle_case("sliver", seed, res, np.array(tris))


def _sub_pixel(rng, seed):
    """Triangles smaller than a pixel, near pixel centres."""
    res = _resolution(rng)
    h, wd = res
    tris = []
    for _ in range(int(rng.integers(1, 12))):
        centre = np.floor(rng.uniform([0, 0], [wd, h])) + 0.5 + rng.uniform(-0.6, 0.6, 2)
        xy = centre + rng.uniform(-0.5, 0.5, (3, 2)) * 10.0 ** rng.uniform(-3, 0)
        tris.append(_pixels(res, xy, rng.uniform(-0.9, 0.9, 3), rng.uniform(0.5, 2.0, 3)))
    return _triangle_case("sub-pixel", seed, res, np.array(tris))


def _lattice(rng, seed):
    """Vertices on pixel centres, pixel corners and tile corners (multiples of 4 to
    128 pixels): the fill rule's ties."""
    res = _resolution(rng)
    h, wd = res
    tris = []
    for _ in range(int(rng.integers(1, 6))):
        step = 2 ** rng.integers(2, 8)
        corner = rng.integers(0, [wd // step + 2, h // step + 2], (3, 2)) * step
        centre = np.floor(rng.uniform([0, 0], [wd, h], (3, 2))) + 0.5
        pixel_corner = np.floor(rng.uniform([0, 0], [wd, h], (3, 2)))
        pick = rng.integers(0, 3, 3)
        xy = np.where(pick[:, None] == 0, corner, np.where(pick[:, None] == 1, centre,
                                                           pixel_corner)).astype(np.float64)
        # w = 1: the snapped vertices are exactly these points
        tris.append(_pixels(res, xy, rng.uniform(-0.9, 0.9, 3), np.ones(3)))
    return _triangle_case("lattice", seed, res, np.array(tris))


def _blob(rng: np.random.Generator, sphere: MeshData) -> MeshData:
    """A closed, star-shaped random mesh: `sphere` with a random smooth radius of the
    direction (the same at coincident vertices, so seams stay closed and no face
    crosses another)."""
    d = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    waves = rng.normal(0, 3, (3, 3))
    radius = 1.0 + 0.1 * np.sin(d @ waves + rng.uniform(0, 6.3, 3)).sum(axis=1)
    return MeshData(d * radius[:, None], sphere.faces)


def _mesh_case(path: str, seed: int, res: tuple[int, int], mesh: MeshData,
               camera: Camera) -> RasterCase:
    return RasterCase(path, seed, res, scene=Scene((Mesh(mesh, Material()),), camera=camera))


def _random_direction(rng: np.random.Generator) -> np.ndarray:
    d = rng.normal(0, 1, 3)
    return d / np.linalg.norm(d)


def _mesh_outside(rng, seed):
    mesh = _blob(rng, icosphere(int(rng.integers(1, 4))))
    eye = _random_direction(rng) * rng.uniform(1.6, 8.0)
    camera = Camera(eye=tuple(eye), target=tuple(rng.uniform(-0.5, 0.5, 3)),
                    fov_y=float(rng.uniform(20, 90)), near=0.05)
    return _mesh_case("mesh-outside", seed, _resolution(rng), mesh, camera)


def _mesh_inside(rng, seed):
    mesh = _blob(rng, icosphere(int(rng.integers(1, 4))))
    eye = _random_direction(rng) * rng.uniform(0.0, 0.5)
    camera = Camera(eye=tuple(eye), target=tuple(eye + _random_direction(rng)),
                    fov_y=float(rng.uniform(30, 120)), near=float(10.0 ** rng.uniform(-3, -1)))
    return _mesh_case("mesh-inside", seed, _resolution(rng), mesh, camera)


def _mesh_device(rng, seed):
    """At least DEVICE_PROJECTION_MIN_VERTICES vertices, wholly in view: the vertex
    kernel projects and snaps them (on a device with float64)."""
    sphere = uv_sphere(segments=130, rings=128)
    assert len(sphere.vertices) >= DEVICE_PROJECTION_MIN_VERTICES
    mesh = _blob(rng, sphere)
    eye = _random_direction(rng) * rng.uniform(4.0, 8.0)
    camera = Camera(eye=tuple(eye), target=(0.0, 0.0, 0.0), fov_y=float(rng.uniform(40, 60)))
    return _mesh_case("mesh-device", seed, _resolution(rng), mesh, camera)


_near_one = partial(_behind_near, count=1, path="near-1")
_near_two = partial(_behind_near, count=2, path="near-2")


def _msaa_sample(rng, seed):
    """A case of a triangle path at one sample of a multisampled frame."""
    make = (_inside, _near_one, _sliver, _sub_pixel, _lattice)[int(rng.integers(5))]
    msaa = int(rng.choice(MSAA_COUNTS[1:]))
    return dataclasses.replace(make(rng, seed), path="msaa-sample", msaa=msaa,
                               sample=int(rng.integers(msaa)))


def _msaa_planes(rng, seed):
    """A case of a triangle path at every sample of a multisampled frame at once (the
    stamp kernel's pass over all samples, or a pass a sample past its tile limit and
    on the per-pixel kernel)."""
    make = (_inside, _near_one, _sliver, _sub_pixel, _lattice)[int(rng.integers(5))]
    return dataclasses.replace(make(rng, seed), path="msaa-planes",
                               msaa=int(rng.choice(MSAA_COUNTS[1:])))


def _mesh_msaa(rng, seed):
    """A mesh case rendered with multisampling: its first sample's plane."""
    return dataclasses.replace(_mesh_outside(rng, seed), path="mesh-msaa",
                               msaa=int(rng.choice(MSAA_COUNTS[1:])))

# Each path's generator, and how often a run draws it (mesh cases cost more).
GENERATORS: dict[str, tuple[Callable[[np.random.Generator, int], RasterCase], float]] = {
    "inside": (_inside, 1.0),
    "near-1": (_near_one, 1.0),
    "near-2": (_near_two, 1.0),
    "w-near-0": (_w_near_zero, 1.0),
    "guard-band": (_guard_band, 1.0),
    "scale": (_scaled, 1.0),
    "sliver": (_sliver, 1.0),
    "sub-pixel": (_sub_pixel, 1.0),
    "lattice": (_lattice, 1.0),
    "mesh-outside": (_mesh_outside, 0.15),
    "mesh-inside": (_mesh_inside, 0.15),
    "mesh-device": (_mesh_device, 0.01),
    "msaa-sample": (_msaa_sample, 1.0),
    "mesh-msaa": (_mesh_msaa, 0.1),
    # after the others, so that their cases of a seed stay what they were
    "msaa-planes": (_msaa_planes, 0.3),
}
PATHS = tuple(GENERATORS)


def make_case(path: str, seed: int) -> RasterCase:
    """The case of `path` drawn from `seed` (the same on every machine)."""
    if path not in GENERATORS:
        raise ValueError(f"path: '{path}' is not one of {', '.join(PATHS)}")
    return GENERATORS[path][0](np.random.default_rng([seed, PATHS.index(path)]), seed)


def draw_cases(count: int, seed: int) -> list[tuple[str, int]]:
    """`count` (path, case seed) pairs from run seed `seed`: every path at least once,
    the rest drawn by the weights of GENERATORS."""
    rng = np.random.default_rng(seed)
    weights = np.array([w for _, w in GENERATORS.values()])
    paths = list(PATHS[:count]) + list(rng.choice(PATHS, max(count - len(PATHS), 0),
                                                  p=weights / weights.sum()))
    seeds = rng.integers(0, 2**31, count)
    return [(str(p), int(s)) for p, s in zip(paths, seeds)]
