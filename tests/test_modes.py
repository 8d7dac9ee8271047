"""The host/kernel contract: mode numbers, device structs and kernel arguments have one
source (clraster/modes.py and the argument records), checked against the kernels."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pyopencl as cl
import pytest

# every stage, so every argument record is registered, and clraster.torch's kernels
# (clraster.diff, which needs no torch)
import clraster.diff  # noqa: F401
from clraster import modes
from clraster.context import BY_VALUE, KERNEL_DIR, KERNEL_RECORDS
from clraster.kernels.generate import HEADER_PATH

NUMBERED = {"SHADE": modes.SHADINGS, "SPEC": modes.SPECULARS, "CULL": modes.CULL_MODES,
            "FILTER": modes.FILTERS, "WRAP": modes.WRAP_MODES, "SURFACE": modes.SURFACES,
            "RAY": modes.RAYS}


def test_committed_header_is_the_generated_one():
    assert HEADER_PATH.read_text() == modes.header(), \
        "kernels/modes.h is stale: run python -m clraster.kernels.generate"


def test_no_kernel_file_numbers_a_mode_itself():
    pattern = re.compile(r"#define\s+(" + "|".join(NUMBERED) + r")_\w+\s+\d")
    for path in KERNEL_DIR.iterdir():
        if path.suffix in (".cl", ".h") and path.name != "modes.h":
            assert not pattern.search(path.read_text()), path.name


def _build(ctx, source: str) -> cl.Program:
    return cl.Program(ctx.cl_context, source).build(options=["-I", str(KERNEL_DIR)])


def test_mode_numbers_as_the_device_compiles_them(ctx):
    names = [f"{prefix}_{n.upper()}" for prefix, ns in NUMBERED.items() for n in ns]
    body = "\n".join(f"    out[{i}] = {name};" for i, name in enumerate(names))
    program = _build(ctx, f'#include "modes.h"\n__kernel void k(__global int *out) {{\n{body}\n}}')
    out = np.full(len(names), -1, np.int32)
    buf = cl.Buffer(ctx.cl_context, cl.mem_flags.WRITE_ONLY, out.nbytes)
    program.k(ctx.queue, (1,), None, buf)
    cl.enqueue_copy(ctx.queue, out, buf)
    expected = [i for ns in NUMBERED.values() for i in range(len(ns))]
    assert out.tolist() == expected


@pytest.mark.parametrize("struct, dtype", [("RasterTri", modes.RASTER_TRI_DTYPE),
                                           ("ScreenVertex", modes.SCREEN_VERTEX_DTYPE)])
def test_struct_layout_matches_device(ctx, struct, dtype):
    """Size and every field offset of each shared struct, as the device compiles it."""
    body = "\n".join(f"    out[{i + 1}] = (int)((__private char *)&r.{name} - base);"
                     for i, name in enumerate(dtype.names))
    program = _build(ctx, '#include "modes.h"\n__kernel void k(__global int *out) {\n'
                          f"    {struct} r;\n    __private char *base = (__private char *)&r;\n"
                          f"    out[0] = sizeof({struct});\n{body}\n}}")
    out = np.zeros(len(dtype.names) + 1, np.int32)
    buf = cl.Buffer(ctx.cl_context, cl.mem_flags.WRITE_ONLY, out.nbytes)
    program.k(ctx.queue, (1,), None, buf)
    cl.enqueue_copy(ctx.queue, out, buf)
    assert out.tolist() == [dtype.itemsize] + [dtype.fields[n][1] for n in dtype.names]


def test_screen_vertex_is_the_int8_setup_loads():
    """setup.cl loads a ScreenVertex as one int8 and takes its lanes 0-4 as x, y,
    depth_hi, depth_lo and inv_w: the record must be 32 bytes with those fields there."""
    dtype = modes.SCREEN_VERTEX_DTYPE
    assert dtype.itemsize == 32
    assert [dtype.fields[n][1] for n in ("x", "y", "depth_hi", "depth_lo", "inv_w")] == \
        [0, 4, 8, 12, 16]


def test_raster_tri_bounds_are_aligned_for_vector_loads():
    """raster.cl loads a record's bbox as one int4: it must lie at a multiple of 16
    bytes in a record whose size is a multiple of 16 (so in every record of an array)."""
    dtype = modes.RASTER_TRI_DTYPE
    assert dtype.fields["bbox"][1] % 16 == 0
    assert dtype.itemsize % 16 == 0


# Options under which every kernel of every file is compiled (the stamp raster and the
# vector shading kernel exist only with VW), with the parameters' names kept.
EVERY_KERNEL = ["-DVW=4", "-DTILE_SIZE=16", "-DTEX_FILTER=0", "-DLAYOUT_GROUP=256",
                "-cl-kernel-arg-info"]


@pytest.fixture(scope="module")
def compiled_kernels() -> dict[str, dict[str, list[str]]]:
    """Each kernel of each file and its parameters' names, as PoCL compiles them (the
    shading kernels' list is one macro both forms expand). PoCL caches source builds
    itself, so pyopencl builds from source and keeps the names; a binary from
    pyopencl's cache (other drivers) may not carry them. The names are the source's,
    the same on every device."""
    device = next(d for p in cl.get_platforms() if "Portable" in p.name
                  for d in p.get_devices())
    context = cl.Context([device])
    kernels = {}
    for path in KERNEL_DIR.glob("*.cl"):
        program = cl.Program(context, path.read_text()).build(
            options=["-I", str(KERNEL_DIR), *EVERY_KERNEL])
        kernels[path.name] = {
            k.function_name: [(k.get_arg_info(i, cl.kernel_arg_info.NAME),
                               k.get_arg_info(i, cl.kernel_arg_info.TYPE_NAME))
                              for i in range(k.num_args)] for k in program.all_kernels()}
    return kernels


# The OpenCL scalar types a record's numpy annotations stand for (context._declared_dtype).
CL_SCALARS = {"int": np.int32, "uint": np.uint32, "float": np.float32, "double": np.float64}


def test_every_argument_record_follows_its_kernel(compiled_kernels):
    """Each record's fields are its kernel's parameters, by name and in order, so a
    kernel's arguments change in one place: its record."""
    assert len(KERNEL_RECORDS) >= 8
    for record in KERNEL_RECORDS:
        fields = [f.name for f in dataclasses.fields(record)]
        params = compiled_kernels[record.kernel_file][record.kernel_name]
        assert fields == [name for name, _ in params], record.__name__
        # a scalar is packed as its annotation says, whatever the caller gives
        for (name, type_name), dtype in zip(params, record.field_dtypes):
            if dtype is not BY_VALUE:
                expected = CL_SCALARS.get(type_name)
                assert dtype == (None if expected is None else np.dtype(expected)), \
                    f"{record.__name__}.{name}: {type_name}"


def test_a_record_field_may_not_hide_what_launch_reads():
    from clraster.context import KernelArgs, kernel_args

    class Values(KernelArgs):
        color: object
        values: object
    with pytest.raises(TypeError, match="field 'values' hides KernelArgs.values"):
        kernel_args("diff.cl", "nothing")(Values)


def test_every_launched_kernel_has_a_record(compiled_kernels):
    records = {(r.kernel_file, r.kernel_name) for r in KERNEL_RECORDS}
    for file, kernels in compiled_kernels.items():
        for name in kernels:
            assert (file, name) in records, f"{file}: {name} has no argument record"


def test_lit_sides_cover_every_cull_mode():
    assert set(modes.LIT_SIDES) == set(modes.CULL_MODES)
