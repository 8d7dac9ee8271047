"""Vertex stage: world to clip space, and the per-frame data that follows the camera.

Everything that changes when only the camera or the lights change is made here, so
the assembled scene stays on the device between frames. On a device with float64,
`project_on_device` runs this stage's transform and the clip stage's common case
(every vertex inside the clip planes: snap to fixed point) in one kernel
(kernels/vertex.cl), bit for bit as the numpy path here and in clip.py, which stays
for the frames that need clipping and as the reference.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..context import Context, KernelArgs, kernel_args
from ..modes import EYE_ROW, MAPPING_ROWS, SCREEN_VERTEX_DTYPE, SUBPIXEL
from ..scene.model import Scene, look_at
from .assemble import FrameArrays, SceneBuffers
from .clip import ScreenGeometry, box_screen, guard_band
from .clock import StageClock


def to_clip(vertices: np.ndarray, view_proj: np.ndarray) -> np.ndarray:
    """World points (N, 3) to clip space (N, 4), float64, each row of `view_proj`
    summed left to right (as kernels/vertex.cl does, so both agree bit for bit)."""
    v = np.asarray(vertices, np.float64)
    m = np.asarray(view_proj, np.float64)
    out = v[:, 0:1] * m[:, 0]  # every row at once, each element in the kernel's order
    out += v[:, 1:2] * m[:, 1]
    out += v[:, 2:3] * m[:, 2]
    out += m[:, 3]
    return out


def light_rows(scene: Scene) -> np.ndarray:
    """Two float4 per light, point lights first (kernels/lighting.h): (position or unit
    vector towards the light, 0), (radiance rgb, 0). Read-only: made once per lights."""
    return _light_rows(scene.lights)


@functools.lru_cache(maxsize=64)
def _light_rows(lights: tuple) -> np.ndarray:
    rows = []
    for kind in ("point", "directional"):
        for light in lights:
            if light.kind != kind:
                continue
            if kind == "point":
                vec = np.asarray(light.position)
            else:
                vec = -np.asarray(light.direction) / np.linalg.norm(light.direction)
            rows.append([*vec, 0.0])
            rows.append([*(np.asarray(light.color) * light.intensity), 0.0])
    table = np.array(rows or [[0.0] * 4], np.float32)
    table.flags.writeable = False
    return table


@dataclass(frozen=True)
class VertexOutput:
    """clip: (N, 4) float64 clip-space positions of the scene's vertices.
    eye: float4 world-space eye (w = 0). lights: light_rows.
    mappings: the assembled mapping rows with this camera's eye in each mesh's object
        space, or None without a texture.
    view_depth: (N,) float32 distance of each vertex in front of the camera, along the
        view axis (the "view_depth" output), or None when not asked."""

    clip: np.ndarray | None
    eye: np.ndarray
    lights: np.ndarray
    mappings: np.ndarray | None
    view_depth: np.ndarray | None = None
    # When the device projected the vertices (project_on_device): the clip-space
    # positions there, and clip is None.
    device_clip: cl.Buffer | None = None

    def clip_buffer(self, ctx: Context) -> cl.Buffer:
        """The clip-space positions as float4 on the device (uploaded once a frame,
        however many stages read them)."""
        if self.device_clip is not None:
            return self.device_clip
        uploaded = self.__dict__.get("_clip_buffer")
        if uploaded is None:
            uploaded = self.__dict__["_clip_buffer"] = ctx.upload(self.clip.astype(np.float32))
        return uploaded


def run_vertex(scene: Scene, arrays: FrameArrays, resolution: tuple[int, int], *,
               view_depth: bool = False, device_clip: cl.Buffer | None = None
               ) -> VertexOutput:
    """The stage's outputs; `device_clip`: project_on_device made the clip-space
    positions (then none are made here)."""
    camera = scene.camera
    positions = arrays.flat.positions
    clip = to_clip(positions, camera.view_proj(resolution)) if device_clip is None else None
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
                        lights=light_rows(scene), mappings=mappings, view_depth=depth,
                        device_clip=device_clip)


@kernel_args("vertex.cl", "project_vertices")
class ProjectArgs(KernelArgs):
    positions: cl.Buffer      # (N, 3) float64 world positions
    m: np.ndarray             # (16,) float64 view-projection matrix, row-major
    count: np.int32
    guard_x: np.float64       # clip_planes' guard band: |x| <= guard_x w
    guard_y: np.float64
    scale_x: np.float64       # NDC to fixed point: half the raster's width in units
    scale_y: np.float64
    clip: cl.Buffer           # (N,) float4 out
    screen: cl.Buffer         # (N,) modes.SCREEN_VERTEX_DTYPE out: ScreenGeometry.vertices
    outside: cl.Buffer        # int32 count of vertices outside a clip plane, zeroed


@dataclass(frozen=True)
class DeviceProjection:
    """project_on_device's results: the clip-space positions (N,) float4 and the
    screen geometry (its vertex arrays device buffers) of the input faces."""

    clip: cl.Buffer
    screen: ScreenGeometry


# Below this many vertices the host's stages are quicker than the kernel and its
# wait for the count of vertices outside, which a scene whose box is not wholly inside
# the clip planes needs; a scene whose box is inside goes to the device whatever its
# size (no wait: an icosphere at 480x270, frames in alternating processes, 12 vertices
# 0.651 -> 0.640 ms, 162 0.646 -> 0.621, 642 0.783 -> 0.729; earlier, whole frames of
# the 3,225-vertex textured spot 3.75 -> 3.46 ms).
DEVICE_PROJECTION_MIN_VERTICES = 2048


def project_on_device(ctx: Context, buffers: SceneBuffers, view_proj: np.ndarray,
                      height: int, width: int, *,
                      min_vertices: int = DEVICE_PROJECTION_MIN_VERTICES,
                      clock: StageClock | None = None) -> DeviceProjection | None:
    """The vertices to clip space and, when every one lies inside the clip planes, to
    the fixed-point screen of a height x width raster, on the device. None where some
    vertex lies outside (the host then clips: clip.screen_geometry), the device has
    no float64 (bit-identical results need it) or the scene has fewer than
    `min_vertices` vertices and a bounding box not wholly inside the clip planes (the
    host's test is then cheaper than the kernel's count and its wait). Where the
    scene's bounding box lies inside the planes the frame goes on without waiting for
    the kernel's count (nothing can be outside), and the kernel's time is charged to
    "vertex" on `clock`."""
    arrays = buffers.arrays
    faces = arrays.flat.faces
    n = len(arrays.flat.positions)
    if not n or "cl_khr_fp64" not in ctx.device.extensions:
        return None
    rows = box_screen(arrays.box_corners, arrays.box_reach, view_proj, height, width)
    inside = rows is not None
    if not inside and n < min_vertices:
        return None
    outside = ctx.scratch("vertex.outside", 4)  # counted into only where not inside
    if not inside:
        cl.enqueue_fill_buffer(ctx.queue, outside, np.int32(0), 0, 4)
    # Read only within the frame (setup, shading): a Context's buffers, reused.
    clip = ctx.scratch("vertex.clip", 16 * n)
    screen = ctx.scratch("vertex.screen", SCREEN_VERTEX_DTYPE.itemsize * n)
    guard_x, guard_y = guard_band(height, width)
    event = ctx.launch(ProjectArgs(
        positions=buffers.named("positions_f64"),
        m=np.ascontiguousarray(view_proj, np.float64).reshape(16), count=n,
        guard_x=guard_x, guard_y=guard_y,
        scale_x=0.5 * width * SUBPIXEL, scale_y=0.5 * height * SUBPIXEL,
        clip=clip, screen=screen, outside=outside), (), *ctx.work_range((n,)))
    # The kernel's count is read, a wait for the device, only where the box leaves it open.
    if not inside and ctx.read(outside, (1,), np.int32)[0]:
        return None
    if inside and clock is not None:  # it runs while the frame waits at its read-back
        clock.kernel("vertex", event)
    return DeviceProjection(clip=clip, screen=ScreenGeometry.unclipped(screen, faces,
                                                                      rows=rows))
