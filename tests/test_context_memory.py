"""The host memory a CPU device's frames live in (context.HostBlocks): recycled only
once nothing holds it, so a frame's arrays never change under their holder."""

from __future__ import annotations

import gc

import numpy as np
import pyopencl as cl
from helpers import sphere_scene

import clraster as cr
from clraster.context import HostBlocks


def test_a_block_is_reused_only_when_nothing_holds_it():
    pool = HostBlocks()
    a = pool.take(10_000)
    view = a[100:200].view(np.int32)  # any view, however derived, holds it
    del a
    b = pool.take(10_000)
    assert pool.reused == 0 and not np.shares_memory(b, view)
    del view, b
    gc.collect()
    c = pool.take(10_000)
    assert pool.reused == 1
    assert c.ctypes.data % HostBlocks.PAGE == 0 and c.nbytes == 10_000


def test_free_blocks_of_old_sizes_are_dropped():
    pool = HostBlocks()
    held = pool.take(5_000)
    for size in range(HostBlocks.SIZES_KEPT + 10):
        pool.take(1_000 + size)
    assert len(pool._blocks) == HostBlocks.SIZES_KEPT + 1  # and the held one's size
    assert held.nbytes == 5_000


def test_a_frames_arrays_survive_later_frames(ctx):
    """Frames after a held one do not write into its arrays; once it is dropped, the
    next frames reuse its memory (on a CPU device)."""
    scene = sphere_scene()
    cameras = [cr.Camera(eye=(0.5, 1.0, 3.0), fov_y=45), cr.Camera(eye=(-2, 0.3, 2), fov_y=50)]
    first = cr.render(ctx, cr.Scene(scene.meshes, camera=cameras[0], lights=scene.lights),
                      resolution=(40, 48), outputs=("color", "depth", "tri_id", "normal"))
    kept = {name: array.copy() for name, array in first.outputs.items()}
    other = cr.Scene(scene.meshes, camera=cameras[1], lights=scene.lights)
    for _ in range(3):
        later = cr.render(ctx, other, resolution=(40, 48),
                          outputs=("color", "depth", "tri_id", "normal"))
        assert not np.array_equal(later.color, kept["color"])
    for name, array in kept.items():
        assert np.array_equal(first.outputs[name], array), name
    if ctx.device.type & cl.device_type.CPU:  # the frames' memory comes from the pool
        before = ctx.host_blocks.reused
        del first, later
        gc.collect()
        cr.render(ctx, other, resolution=(40, 48), outputs=("color", "depth", "tri_id", "normal"))
        assert ctx.host_blocks.reused > before


def test_a_batch_reuses_the_stacks_of_a_batch_let_go(ctx):
    """render_batch's stacks come from the recycled host memory too: a held batch is
    never written over; once let go, the next batch reuses its memory."""
    scene = sphere_scene()
    cameras = [cr.Camera(eye=(0.5, 1.0, 3.0), fov_y=45), cr.Camera(eye=(-2, 0.3, 2), fov_y=50)]
    held = cr.render_batch(ctx, scene, cameras, resolution=(24, 32))
    kept = held.color.copy()
    other = cr.render_batch(ctx, scene, cameras[::-1], resolution=(24, 32))
    assert np.array_equal(held.color, kept) and not np.array_equal(other.color, kept)
    addresses = {held.color.ctypes.data, other.color.ctypes.data}
    del held, other
    gc.collect()
    again = cr.render_batch(ctx, scene, cameras, resolution=(24, 32))
    pool = [raw for owners in ctx.host_blocks._blocks.values() for raw, _ in owners]
    for stack in again.outputs.values():
        assert any(np.shares_memory(stack, raw) for raw in pool)
    assert again.color.ctypes.data in addresses  # one of the two let go
    assert np.array_equal(again.color, kept)
