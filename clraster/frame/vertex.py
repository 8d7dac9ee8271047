"""Vertex stage: world to clip space, and the per-frame data that follows the camera.

Everything that changes when only the camera or the lights change is made here, so
the assembled scene stays on the device between frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..modes import EYE_ROW, MAPPING_ROWS
from ..scene.model import Scene, look_at
from .assemble import FrameArrays


def to_clip(vertices: np.ndarray, view_proj: np.ndarray) -> np.ndarray:
    """World points (N, 3) to clip space (N, 4), float64."""
    return vertices @ view_proj[:, :3].T + view_proj[:, 3]


def light_rows(scene: Scene) -> np.ndarray:
    """Two float4 per light, point lights first (kernels/lighting.h): (position or unit
    vector towards the light, 0), (radiance rgb, 0)."""
    rows = []
    for kind in ("point", "directional"):
        for light in scene.lights:
            if light.kind != kind:
                continue
            if kind == "point":
                vec = np.asarray(light.position)
            else:
                vec = -np.asarray(light.direction) / np.linalg.norm(light.direction)
            rows.append([*vec, 0.0])
            rows.append([*(np.asarray(light.color) * light.intensity), 0.0])
    return np.array(rows or [[0.0] * 4], np.float32)


@dataclass(frozen=True)
class VertexOutput:
    """clip: (N, 4) float64 clip-space positions of the scene's vertices.
    eye: float4 world-space eye (w = 0). lights: light_rows.
    mappings: the assembled mapping rows with this camera's eye in each mesh's object
        space, or None without a texture.
    view_depth: (N,) float32 distance of each vertex in front of the camera, along the
        view axis (the "view_depth" output), or None when not asked."""

    clip: np.ndarray
    eye: np.ndarray
    lights: np.ndarray
    mappings: np.ndarray | None
    view_depth: np.ndarray | None = None


def run_vertex(scene: Scene, arrays: FrameArrays, resolution: tuple[int, int], *,
               view_depth: bool = False) -> VertexOutput:
    camera = scene.camera
    positions = arrays.flat.positions
    clip = to_clip(positions, camera.view_proj(resolution))
    depth = None
    if view_depth:  # the view looks down -z
        view_z = look_at(camera.eye, camera.target, camera.up)[2]
        depth = (-(positions @ view_z[:3] + view_z[3])).astype(np.float32)
    mappings = None
    if arrays.mappings is not None:
        mappings = arrays.mappings.copy()
        for i, mesh in enumerate(scene.meshes):
            mappings[MAPPING_ROWS * i + EYE_ROW, :3] = mesh.to_object(scene.camera.eye)
    return VertexOutput(clip=clip, eye=np.array([*scene.camera.eye, 0.0], np.float32),
                        lights=light_rows(scene), mappings=mappings, view_depth=depth)
