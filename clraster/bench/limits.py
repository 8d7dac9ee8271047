"""The machine's limits a frame is measured against: memory bandwidth, peak multiply-add
rate, a frame's bytes and operations, and the fixed cost of a frame."""

from __future__ import annotations

import functools
import statistics
import time

import numpy as np

from ..frame.render import render
from ..scene.model import Scene
from .text import fmt
from .timing import alternate


def copy_bandwidth(ctx, nbytes: int = 1 << 27, runs: int = 5) -> float:
    """The device's memory bandwidth in bytes per second, as a float4 copy kernel
    measures it (the best of `runs`, reading and writing `nbytes` each)."""
    import pyopencl as cl

    program = cl.Program(ctx.cl_context, "__kernel void copy(__global const float4 *a, "
                         "__global float4 *b) { b[get_global_id(0)] = a[get_global_id(0)]; }"
                         ).build()
    kernel = cl.Kernel(program, "copy")
    src, dst = ctx.buffer(nbytes), ctx.buffer(nbytes)
    cl.enqueue_fill_buffer(ctx.queue, src, np.float32(1), 0, nbytes)
    best = float("inf")
    for _ in range(runs + 1):
        start = time.perf_counter()
        kernel(ctx.queue, (nbytes // 16,), None, src, dst)
        ctx.queue.finish()
        best = min(best, time.perf_counter() - start)
    return 2 * nbytes / best


def peak_flops(ctx, runs: int = 20) -> float:
    """The device's float throughput in flop/s, as a kernel of independent multiply-adds
    on vectors of its preferred width measures it (the best of `runs`, a few ms each: on
    the shared machine single runs vary by 2x; a multiply-add counts two)."""
    import pyopencl as cl

    width = max(int(ctx.device.preferred_vector_width_float), 1)
    vector = f"float{width}" if width > 1 else "float"
    chains, steps = 8, 4096
    body = "; ".join(f"x{k} = x{k} * a + b" for k in range(chains))
    source = (f"__kernel void fma_peak(__global {vector} *out, const float a, const float b) {{"
              f" {vector} " + ", ".join(f"x{k} = ({vector})(get_global_id(0) + {k})"
                                      for k in range(chains)) +
              f"; for (int i = 0; i < {steps}; ++i) {{ {body}; }} out[get_global_id(0)] = "
              + " + ".join(f"x{k}" for k in range(chains)) + "; }")
    kernel = cl.Kernel(cl.Program(ctx.cl_context, source).build(), "fma_peak")
    items = 256 * max(int(ctx.device.max_compute_units), 1)
    out = ctx.buffer(4 * width * items)
    best = float("inf")
    for _ in range(runs + 1):
        start = time.perf_counter()
        kernel(ctx.queue, (items,), None, out, np.float32(0.999), np.float32(1e-3))
        ctx.queue.finish()
        best = min(best, time.perf_counter() - start)
    return 2.0 * chains * steps * width * items / best


# Floating-point operations a frame cannot do without, per item (frame_flops).
FLOPS_PER_VERTEX = 32          # 3x4 transform, the divide by w, the viewport


FLOPS_PER_TRIANGLE = 30        # edge coefficients, area, depth plane


FLOPS_PER_FRAGMENT = 5         # three edge steps, a depth step, the depth test


FLOPS_PER_SHADED_PIXEL = 50    # perspective weights; normal, position and uv interpolated


FLOPS_PER_LIGHT = 40           # light and half vectors, two dot products, the power


FLOPS_PER_TEXTURE = 80         # level of detail and two bilinear lookups, trilinear


def frame_flops(scene: Scene, resolution: tuple[int, int], shaded_pixels: int) -> float:
    """A floor on a frame's arithmetic, from operation counts (FLOPS_PER_*): its
    vertices projected, triangles set up, every fragment tested (the pixel centres the
    triangles cover, hidden ones too: their summed screen area), every visible pixel
    shaded once, Phong per light, one trilinear lookup where textured (anisotropic
    filtering's extra probes not counted)."""
    from ..frame.vertex import to_clip
    from ..scene.flatten import flatten

    h, w = resolution
    flat = flatten(scene, normals=False, uv=False)
    clip = to_clip(flat.positions, scene.camera.view_proj(resolution))
    corners = clip[flat.faces]                                   # (T, 3, 4)
    front = (corners[..., 3] > 0).all(axis=1)
    xy = corners[front, :, :2] / corners[front, :, 3:]
    xy = (np.clip(xy, -1.0, 1.0) + 1.0) * 0.5 * np.array([w, h])  # pixels, clipped to frame
    e1, e2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    fragments = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    textured = any(m.material.texture is not None for m in scene.meshes)
    per_pixel = FLOPS_PER_SHADED_PIXEL + FLOPS_PER_LIGHT * len(scene.lights) + (
        FLOPS_PER_TEXTURE if textured else 0)
    return (FLOPS_PER_VERTEX * len(flat.positions) + FLOPS_PER_TRIANGLE * len(flat.faces)
            + FLOPS_PER_FRAGMENT * fragments + per_pixel * shaded_pixels)


def frame_bytes(scene: Scene, resolution: tuple[int, int]) -> int:
    """The least a frame must move: its outputs written (colour float4, depth, id) and,
    read once, the scene's vertices (position and normal, float32), faces and texels."""
    h, w = resolution
    vertices = sum(len(m.data.vertices) for m in scene.meshes)
    faces = sum(len(m.data.faces) for m in scene.meshes)
    texels = sum(16 * m.material.texture.texel_count for m in scene.meshes
                 if m.material.texture is not None)
    return h * w * (16 + 4 + 4) + vertices * 24 + faces * 12 + texels


def fixed_cost(ctx, runs: int, seconds: float = 0.0, resolution: tuple[int, int] = (270, 480)
               ) -> dict:
    """What a frame costs whatever it draws (Python, launches, the wait, read-back): the
    frame time of one sub-pixel triangle, median with min and max, over `runs` frames
    and more until `seconds` have passed (timing.alternate: 155 frames of 0.3 ms are a
    twentieth of a second, one phase of the shared machine)."""
    from ..scene.meshes import MeshData
    from ..scene.model import Mesh

    tiny = MeshData(np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]]),
                    np.array([[0, 1, 2]]))
    scene = Scene((Mesh(tiny),))
    render(ctx, scene, resolution=resolution)
    times, _, stages = alternate(functools.partial(render, ctx, scene, resolution=resolution),
                                 None, runs, seconds)
    return {"resolution": [resolution[1], resolution[0]],
            "median_ms": 1e3 * statistics.median(times), "min_ms": 1e3 * min(times),
            "max_ms": 1e3 * max(times), "runs": len(times),
            "stages_ms": {k: 1e3 * v for k, v in stages[-1].items()}}


def md_fixed_cost(report: dict) -> list[str]:
    """The fixed cost of a frame."""
    lines: list[str] = []
    fixed = report.get("fixed_cost")
    if fixed:
        w, h = fixed["resolution"]
        stages = ", ".join(f"{k} {v:.2f}" for k, v in fixed["stages_ms"].items())
        lines += ["## The fixed cost of a frame", "",
                  f"One sub-pixel triangle at {w}x{h}, {fixed['runs']} frames: "
                  f"{fmt(fixed['median_ms'])} ms ({fmt(fixed['min_ms'])}-"
                  f"{fmt(fixed['max_ms'])}); what every frame pays whatever it draws "
                  f"(Python, kernel launches, the one wait, read-back). Stages of the last "
                  f"frame (ms): {stages}.", ""]
    return lines
