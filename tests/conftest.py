"""Shared fixtures: one Context per OpenCL device present, and small test scenes."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr

_DEVICES = cr.list_devices()


@pytest.fixture(scope="session", params=[d.index for d in _DEVICES],
                ids=[f"{d.platform}/{d.name}" for d in _DEVICES])
def ctx(request) -> cr.Context:
    """Every test that takes `ctx` runs once per OpenCL device."""
    return cr.Context(request.param)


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
