"""Helpers shared by several test modules (fixtures live in conftest.py)."""

from __future__ import annotations

import numpy as np

import clraster as cr


def usable_devices() -> list[cr.context.DeviceInfo]:
    """The devices the tests run on: those that build kernels (a device whose compiler
    fails, such as pip's PoCL 3.0 on a CPU its LLVM predates, is named in the header)."""
    return [d for d in cr.list_devices() if d.problem is None]


def clip_from_ndc(xy: np.ndarray, z: float | np.ndarray = 0.0, w: float = 1.0) -> np.ndarray:
    """Clip-space (N, 4) float32 points from NDC x, y (N, 2)."""
    xy = np.asarray(xy, dtype=np.float64)
    z = np.broadcast_to(z, (len(xy),))
    return np.column_stack([xy * w, z * w, np.full(len(xy), w)]).astype(np.float32)


def pixels_to_ndc(px: np.ndarray, height: int, width: int) -> np.ndarray:
    """Pixel coordinates (x right, y down) to NDC."""
    px = np.asarray(px, dtype=np.float64)
    return np.column_stack([px[:, 0] / width * 2 - 1, 1 - px[:, 1] / height * 2])


def sphere_scene(shading_specular: float = 0.5, subdivisions: int = 2) -> cr.Scene:
    mesh = cr.Mesh(cr.meshes.icosphere(subdivisions),
                   cr.Material(base_color=(0.9, 0.6, 0.4), specular=shading_specular))
    return cr.Scene((mesh,), camera=cr.Camera(eye=(0.5, 1.0, 3.0), fov_y=45),
                    lights=(cr.Light(direction=(-1, -1, -1)),
                            cr.Light("point", position=(2, 3, 2), intensity=0.5)))


def away_from_edges(ids: np.ndarray) -> np.ndarray:
    """Pixels whose 4-neighbours carry the same id: sub-pixel snapping (1/256 px) can
    only change which triangle owns a pixel centre that lies within 1/256 px of an edge,
    and such a pixel always has a neighbour across that edge."""
    same = np.ones(ids.shape, bool)
    same[1:] &= ids[1:] == ids[:-1]
    same[:-1] &= ids[:-1] == ids[1:]
    same[:, 1:] &= ids[:, 1:] == ids[:, :-1]
    same[:, :-1] &= ids[:, :-1] == ids[:, 1:]
    return same


TILES = (8, 16, 32, 64)


def raster_all_tiles(ctx, pos, tris, res, **kw):
    frags = [cr.rasterize(ctx, pos, tris, res, tile_size=t, **kw) for t in TILES]
    for f in frags[1:]:
        assert np.array_equal(f.tri_id, frags[0].tri_id)
        assert np.array_equal(f.bary, frags[0].bary)
        assert np.array_equal(f.depth, frags[0].depth)
    f = frags[0]
    assert np.isfinite(f.bary).all()
    assert np.isfinite(f.depth[f.tri_id >= 0]).all()
    return f
