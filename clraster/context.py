"""OpenCL device selection, the per-context cache of built kernel programs, and kernel
launches from named argument records."""

from __future__ import annotations

import dataclasses
import math
import operator
import os
import re
import sys
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

KERNEL_DIR = Path(__file__).resolve().parent / "kernels"

INSTALL_HINT = (
    "no OpenCL platform was found. Install one: `pip install \"pyopencl[pocl]\"` brings "
    "PoCL, a CPU OpenCL that needs nothing else; a GPU driver's OpenCL (an ICD) works too."
)
# The PoCL that pip brings (3.0, LLVM 14) cannot name CPUs newer than its LLVM (AMD's
# Zen 4 and 5 among them) and then fails every build ("unknown target CPU 'generic'").
COMPILER_HINT = (
    "install an OpenCL whose compiler knows this CPU, such as your distribution's PoCL "
    "(Debian, Ubuntu: `apt-get install pocl-opencl-icd`; clraster then picks it), or "
    "choose another device with CLRASTER_DEVICE (`clraster info` lists them)"
)
# A kernel every OpenCL C compiler builds: whether a device's compiler works at all.
_PROBE_SOURCE = "__kernel void probe(__global int *out) { out[0] = 1; }"

# Work-groups of the kernels whose work has no shape of its own (a work-item a vertex,
# a pixel): fixed, not left to the driver, which picks them from the problem's size,
# and PoCL builds a kernel's work-group function once per group size (0.1-0.2 s each
# on a CPU): every new frame size or mesh had built them again.
FIXED_GROUP = {1: (64,), 2: (16, 4)}


@dataclass(frozen=True)
class DeviceInfo:
    """One OpenCL device as `clraster info` lists it."""

    index: int
    platform: str
    name: str
    kind: str
    compute_units: int
    global_mem_bytes: int
    max_alloc_bytes: int
    problem: str | None = None  # why it cannot build kernels (compiler_problem)

    def describe(self) -> str:
        gib = self.global_mem_bytes / 2**30
        text = (f"[{self.index}] {self.platform} / {self.name} ({self.kind}, "
                f"{self.compute_units} compute units, {gib:.1f} GiB)")
        return text if self.problem is None else f"{text}: cannot build kernels: {self.problem}"


def _all_devices() -> list[cl.Device]:
    try:
        platforms = cl.get_platforms()
    except cl.Error as exc:  # pyopencl raises when the ICD loader finds no platform
        raise RuntimeError(f"clraster: {INSTALL_HINT} ({exc})") from exc
    devices = [d for p in platforms for d in p.get_devices()]
    if not devices:
        raise RuntimeError(f"clraster: {INSTALL_HINT}")
    return devices


# compiler_problem's answers, by device handle and source: one probe build a device a
# process.
_PROBLEMS: dict[tuple[int, str], str | None] = {}


def compiler_problem(device: cl.Device, source: str = _PROBE_SOURCE) -> str | None:
    """Why `device` cannot build OpenCL kernels (its compiler's first error on
    `source`, by default a trivial kernel), or None where it builds it."""
    key = (device.int_ptr, source)
    if key not in _PROBLEMS:
        try:
            cl.Program(cl.Context([device]), source).build()
            _PROBLEMS[key] = None
        except cl.Error as exc:
            lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
            errors = [line for line in lines if "error" in line.lower()
                      and "build_program_failure" not in line.lower()]
            first = (errors or lines or ["the build failed"])[0]
            _PROBLEMS[key] = re.sub(r"\s*\d+ errors? generated\.?", "", first)
    return _PROBLEMS[key]


def usable_device(device: cl.Device) -> cl.Device:
    """`device`, checked to build kernels (else a RuntimeError that says how to get one
    that does)."""
    problem = compiler_problem(device)
    if problem is not None:
        raise RuntimeError(f"the OpenCL device '{device.platform.name.strip()} / "
                           f"{device.name.strip()}' cannot build kernels ({problem}); "
                           f"{COMPILER_HINT}")
    return device


def list_devices() -> list[DeviceInfo]:
    """Every OpenCL device of every platform, in the order `CLRASTER_DEVICE` indexes them,
    each with the reason it cannot build kernels where it cannot (DeviceInfo.problem)."""
    return [
        DeviceInfo(
            index=i,
            platform=d.platform.name.strip(),
            name=d.name.strip(),
            kind=cl.device_type.to_string(d.type),
            compute_units=d.max_compute_units,
            global_mem_bytes=d.global_mem_size,
            max_alloc_bytes=d.max_mem_alloc_size,
            problem=compiler_problem(d),
        )
        for i, d in enumerate(_all_devices())
    ]


def _pick_device(selector: str | int | None) -> cl.Device:
    devices = _all_devices()
    name = "device"
    if selector is None:
        selector = os.environ.get("CLRASTER_DEVICE") or None
        name = "CLRASTER_DEVICE (environment variable)"
    if selector is None:  # the first that builds kernels
        usable = next((d for d in devices if compiler_problem(d) is None), None)
        if usable is not None:
            return usable
        said = "; ".join(f"'{d.platform.name.strip()} / {d.name.strip()}': "
                         f"{compiler_problem(d)}" for d in devices)
        raise RuntimeError(f"no OpenCL device here can build kernels ({said}); "
                           f"{COMPILER_HINT}")
    if isinstance(selector, int) or (isinstance(selector, str) and selector.isdigit()):
        index = int(selector)
        if not 0 <= index < len(devices):
            raise ValueError(f"{name}: index {index} is out of range; there are "
                             f"{len(devices)} devices, 0 to {len(devices) - 1} "
                             f"(see `clraster info`)")
        return devices[index]
    if not isinstance(selector, str):
        raise TypeError(f"device: expected None, an index or a name substring, "
                        f"got {type(selector).__name__}")
    wanted = selector.lower()
    for d in devices:
        if wanted in f"{d.platform.name} {d.name}".lower():
            return d
    names = ", ".join(f"'{d.platform.name.strip()} / {d.name.strip()}'" for d in devices)
    raise ValueError(f"{name}: no OpenCL device matches '{selector}'; available: {names}")


def _scalar_dtype(value: object) -> np.dtype | None:
    """The numpy dtype pyopencl packs a kernel argument with: None for buffers and
    local memory, the scalar's own, or the OpenCL vector type of a 1-D array (an int8
    argument as 8 int32)."""
    if isinstance(value, cl.MemoryObjectHolder | cl.LocalMemory):
        return None
    if isinstance(value, np.ndarray):
        return cltypes.vec_types[(value.dtype, value.size)]
    if isinstance(value, np.generic):
        return value.dtype
    raise TypeError(f"kernel argument {value!r}: expected a buffer, local memory, a numpy "
                    "scalar or a 1-D numpy array of a vector's size")


# A record field's type when its value gives the kernel's: a vector passed by value
# (its dtype and size name the OpenCL type), or np.generic, a scalar whose type the
# build chooses (diff.cl's REAL).
BY_VALUE = "by value"


def _declared_dtype(annotation: object) -> np.dtype | str | None:
    """What a record field's annotation says pyopencl packs it as: a numpy scalar
    type's dtype (the caller may then give a plain int or float: np.int32(x) costs half
    a microsecond, and a frame sets some 40), BY_VALUE for an array, None for the rest
    (buffers, local memory, None for a placeholder)."""
    if annotation is np.ndarray or annotation is np.generic:
        return BY_VALUE
    if isinstance(annotation, type) and issubclass(annotation, np.generic):
        return np.dtype(annotation)
    return None


@dataclass
class KernelArgs:
    """Base of a kernel's argument record: a dataclass whose fields are, in order and
    by name, the kernel's parameters (a test checks both against the kernel source). A
    buffer field left None is passed as the context's one-element placeholder: an
    argument the variant does not use. Not frozen: a frozen record's fields cost a
    fifth of a microsecond more each to make, and a frame makes some 130."""

    kernel_file: ClassVar[str]
    kernel_name: ClassVar[str]
    field_names: ClassVar[tuple[str, ...]]  # in order, set once by kernel_args
    # per field, _declared_dtype of its annotation (set once by kernel_args)
    field_dtypes: ClassVar[tuple[np.dtype | str | None, ...]]
    # the fields' values in order, in one call (a frame reads some 130 of them)
    _read_fields: ClassVar[Callable[[KernelArgs], tuple]]

    def values(self) -> tuple:
        return self._read_fields(self)


# Every argument record class, for the test that checks them against the kernels.
KERNEL_RECORDS: list[type[KernelArgs]] = []


def kernel_args(kernel_file: str, kernel_name: str) -> Callable[[type], type[KernelArgs]]:
    """Class decorator: `cls` (a KernelArgs subclass) becomes the argument record of
    kernel `kernel_name` in kernels/<kernel_file>."""
    def register(cls: type) -> type[KernelArgs]:
        record = dataclass(kw_only=True)(cls)
        record.kernel_file, record.kernel_name = kernel_file, kernel_name
        record.field_names = tuple(f.name for f in dataclasses.fields(record))
        hidden = [name for name in record.field_names if hasattr(KernelArgs, name)]
        if hidden:  # a field named `values` had hidden the method launch calls
            raise TypeError(f"{cls.__name__}: field {hidden[0]!r} hides KernelArgs."
                            f"{hidden[0]}; name the kernel's parameter otherwise")
        hints = typing.get_type_hints(record)
        record.field_dtypes = tuple(_declared_dtype(hints[name]) for name in record.field_names)
        if len(record.field_names) < 2:  # attrgetter of one name gives no tuple
            raise TypeError(f"{cls.__name__}: a kernel record needs two fields or more")
        record._read_fields = operator.attrgetter(*record.field_names)
        KERNEL_RECORDS.append(record)
        return record
    return register


@dataclass(frozen=True)
class BuildRecord:
    """How one program came to be: its options, the seconds the build call took, and
    where the binary came from: "compiled", "pyopencl cache" or "driver cache" (PoCL's
    own kernel cache; with another driver that caches internally, "driver")."""

    kernel_file: str
    options: tuple[str, ...]
    seconds: float
    source: str


def _pocl_cache_entries() -> int | None:
    """How many kernels PoCL's on-disk cache holds (None if it has none here)."""
    root = os.environ.get("POCL_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "pocl", "kcache")
    try:
        return sum(len(os.listdir(entry.path)) for entry in os.scandir(root) if entry.is_dir())
    except OSError:
        return None


@dataclass(frozen=True)
class DevicePolicy:
    """How the kernels use a device, derived from its limits (Context.policy; replace
    it to run another form: `ctx.policy = dataclasses.replace(ctx.policy,
    vector_width=1)`).

    vector_width: pixels one shading work-item shades at once, in vectors: the
        preferred float width on a CPU, whose OpenCL does not vectorize across
        work-items; 1 shades one pixel per work-item (GPUs).
    stamp_lanes: pixels the raster kernel tests at once, a stamp (4x4 at 16 lanes, 4x2
        at 8, 2x2 at 4) with one work-item per tile (CPUs); 0 runs the per-pixel
        raster kernel, a work-item per pixel (GPUs). Both give identical results.
    """

    vector_width: int
    stamp_lanes: int

    def __post_init__(self) -> None:
        if self.vector_width not in (1, 4, 8, 16):
            raise ValueError(f"vector_width: {self.vector_width!r} is not 1, 4, 8 or 16")
        if self.stamp_lanes not in (0, 4, 8, 16):
            raise ValueError(f"stamp_lanes: {self.stamp_lanes!r} is not 0, 4, 8 or 16")

    @classmethod
    def for_device(cls, device: cl.Device) -> DevicePolicy:
        """A CPU's preferred float width for both (the raster at least 4: SSE, where
        the device prefers scalars); on a GPU the scalar and per-pixel kernels."""
        width = int(device.preferred_vector_width_float)
        if not device.type & cl.device_type.CPU:
            return cls(vector_width=1, stamp_lanes=0)
        return cls(vector_width=width if width in (4, 8, 16) else 1,
                   stamp_lanes=width if width in (4, 8, 16) else 4)


def _host_block(buffer: cl.Buffer) -> np.ndarray | None:
    """The host memory a buffer lives in on a CPU device (USE_HOST_PTR, or the part of
    one a sub_buffer is), else None."""
    host = getattr(buffer, "host_block", None)
    if host is None:
        host = buffer.hostbuf
    return host if isinstance(host, np.ndarray) and host.flags.c_contiguous else None


def _held_view(buffer: cl.Buffer, mapped: np.ndarray) -> np.ndarray:
    """A mapped buffer's contents as an array that holds their memory: where the buffer
    lives in host memory (USE_HOST_PTR: OpenCL maps such a buffer at that memory, the
    map made it current), a view of that memory, which keeps a recycled block
    (HostBlocks) in use for as long as the array lives; else the map."""
    host = _host_block(buffer)
    if host is None or host.nbytes < mapped.nbytes:
        return mapped
    # the array over the memory's first bytes in one call (a chain of views cost 3x)
    return np.ndarray(mapped.shape, mapped.dtype, host)


class HostBlocks:
    """Host memory for the buffers of a frame that a CPU device reads and writes in
    place, recycled: a block is free again once nothing but this pool holds it (the
    buffers over it, and the arrays a frame hands out, all refer to it).

    A large allocation is a fresh mapping from the system every time, faulted in page
    by page as the kernels first write it: at 1920x1080 that had cost a frame more
    than its shading (a frame of spot with 4 spp: 234 ms, 97 ms with the memory
    kept). Blocks are page-aligned, as a device may ask of host memory it uses."""

    # Free blocks kept per size, and sizes kept (the latest taken): a loop's frames
    # repeat their sizes; more would hold memory nothing uses (a resized viewer).
    FREE_PER_SIZE = 4
    SIZES_KEPT = 16
    PAGE = 4096

    def __init__(self) -> None:
        # per size: (allocation, the offset of its page-aligned block), the offset kept
        # as an address costs 5 us to ask numpy for
        self._blocks: dict[int, list[tuple[np.ndarray, int]]] = {}
        self.reused = 0  # blocks handed out again (tests, profiling)

    def take(self, nbytes: int) -> np.ndarray:
        """A uint8 block of `nbytes` (contents undefined)."""
        nbytes = max(int(nbytes), 1)
        owners = self._blocks.pop(nbytes, [])
        self._blocks[nbytes] = owners  # the latest size last
        if len(self._blocks) > self.SIZES_KEPT:  # the oldest sizes' free blocks go
            for size in list(self._blocks)[:len(self._blocks) - self.SIZES_KEPT]:
                kept = self._blocks[size]
                for i in reversed(self._free(kept)):
                    del kept[i]
                if not kept:
                    del self._blocks[size]
        free = self._free(owners)
        for i in reversed(free[self.FREE_PER_SIZE:]):
            del owners[i]
        if free:
            self.reused += 1
            raw, start = owners[free[0]]
        else:
            raw = np.empty(nbytes + self.PAGE, np.uint8)
            start = -raw.ctypes.data % self.PAGE
            owners.append((raw, start))
        return raw[start:start + nbytes]

    @staticmethod
    def _free(owners: list[tuple[np.ndarray, int]]) -> list[int]:
        """The indices of the allocations nothing but the pool refers to: every view of a
        block, however derived, refers to its allocation (numpy's base), so a free one
        has two references, the pool's and getrefcount's argument."""
        return [i for i in range(len(owners)) if sys.getrefcount(owners[i][0]) == 2]


class Context:
    """An OpenCL context and queue on one device, with memoized kernel programs.

    `device` is None (the `CLRASTER_DEVICE` environment variable, else the first
    device that builds kernels), an index into `list_devices()`, or a substring of
    "platform device"; a device whose compiler fails is refused (compiler_problem).
    """

    def __init__(self, device: str | int | cl.Device | None = None) -> None:
        self.device = usable_device(device if isinstance(device, cl.Device)
                                    else _pick_device(device))
        self.cl_context = cl.Context([self.device])
        # Profiling: the frame's stage times come from kernel events (frame/clock.py).
        self.queue = cl.CommandQueue(
            self.cl_context, properties=cl.command_queue_properties.PROFILING_ENABLE)
        self._programs: dict[tuple[str, tuple[str, ...]], cl.Program] = {}
        self._kernels: dict[tuple[str, tuple[str, ...], str], cl.Kernel] = {}
        self._typed_kernels: set[tuple[str, tuple[str, ...], str]] = set()
        self._work_ranges: dict[tuple, tuple[tuple[int, ...], tuple[int, ...]]] = {}
        # Caches of other stages that live as long as the context, by name (assemble
        # keeps each scene's device buffers under "scenes").
        self.caches: dict[str, dict] = {}
        self.builds: list[BuildRecord] = []
        self._placeholder: cl.Buffer | None = None
        self._scratch: dict[str, tuple[cl.Buffer, int]] = {}
        self.host_blocks = HostBlocks()
        self.policy = DevicePolicy.for_device(self.device)

    @property
    def name(self) -> str:
        return f"{self.device.platform.name.strip()} / {self.device.name.strip()}"

    def program(self, kernel_file: str, options: tuple[str, ...]) -> cl.Program:
        """The program built from `kernels/<kernel_file>` with `options`, built once.

        pyopencl keeps built binaries on disk keyed by source, included headers,
        options and device, so a second process reuses them.
        """
        key = (kernel_file, options)
        program = self._programs.get(key)
        if program is None:
            source = (KERNEL_DIR / kernel_file).read_text()
            pocl = "portable computing language" in self.device.platform.name.lower()
            before = _pocl_cache_entries() if pocl else None
            start = time.perf_counter()
            program = cl.Program(self.cl_context, source).build(
                options=[*options, "-I", str(KERNEL_DIR)])
            seconds = time.perf_counter() - start
            # pyopencl records whether its binary cache answered; for drivers that
            # cache themselves (PoCL) it leaves that to them, so look at PoCL's cache.
            info = getattr(program, "_build_duration_info", None)
            if info is not None and info[1]:
                origin = "pyopencl cache"
            elif info is not None and "ICD" in info[0]:
                after = _pocl_cache_entries() if pocl else None
                origin = "driver" if before is None or after is None else (
                    "compiled" if after > before else "driver cache")
            else:
                origin = "compiled"
            self.builds.append(BuildRecord(kernel_file, options, seconds, origin))
            self._programs[key] = program
        return program

    def kernel(self, kernel_file: str, options: tuple[str, ...], name: str) -> cl.Kernel:
        """Kernel `name` of `program(kernel_file, options)`, made once and reused."""
        key = (kernel_file, options, name)
        kernel = self._kernels.get(key)
        if kernel is None:
            kernel = cl.Kernel(self.program(kernel_file, options), name)
            self._kernels[key] = kernel
        return kernel

    def launch(self, args: KernelArgs, options: tuple[str, ...], global_size: tuple[int, ...],
               local_size: tuple[int, ...] | None = None) -> cl.Event:
        """Enqueue the kernel of `args` (built with `options`) over `global_size` (no
        global offset: PoCL builds a kernel again for launches with one)."""
        key = (args.kernel_file, options, args.kernel_name)
        kernel = self.kernel(*key)
        unused = self.placeholder
        values = [unused if v is None else v for v in args.values()]
        if key not in self._typed_kernels:
            # Declared scalar types let pyopencl pack each value directly: untyped, a
            # numpy scalar or vector argument cost about 14 us to set (a frame's
            # launches 0.3-0.5 ms), typed about 1.
            kernel.set_scalar_arg_dtypes([_scalar_dtype(v) if dtype is BY_VALUE else dtype
                                          for dtype, v in zip(args.field_dtypes, values)])
            self._typed_kernels.add(key)
        return kernel(self.queue, global_size, local_size, *values)

    def work_range(self, sizes: tuple[int, ...], local: tuple[int, ...] | None = None
                   ) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(global, local) sizes for a kernel over `sizes` work-items that returns past
        its own bounds: work-groups of `local` (None: FIXED_GROUP's, for 1 or 2
        dimensions), the first dimension narrowed where the device allows fewer, and
        `sizes` rounded up to them."""
        held = self._work_ranges.get((sizes, local))
        if held is not None:  # a frame's launches repeat the last frame's (5 us each)
            return held
        group = local or FIXED_GROUP[len(sizes)]
        rest = math.prod(group[1:])
        group = (max(1, min(group[0], self.device.max_work_group_size // rest)), *group[1:])
        held = tuple(-(-max(n, 1) // g) * g for n, g in zip(sizes, group)), group
        if len(self._work_ranges) >= 1024:  # sizes that change every frame: keep it small
            self._work_ranges.clear()
        self._work_ranges[(sizes, local)] = held
        return held

    @property
    def placeholder(self) -> cl.Buffer:
        """A one-element buffer passed for buffer arguments a variant does not read."""
        if self._placeholder is None:
            self._placeholder = self.upload(np.zeros(4, np.float32))
        return self._placeholder

    def upload(self, array: np.ndarray, *, writable: bool = False) -> cl.Buffer:
        """A device copy of `array` (read-only unless `writable`), made with the buffer:
        no queue command to wait behind."""
        # A zero-size buffer is invalid in OpenCL; one spare element is harmless.
        data = np.ascontiguousarray(array if array.size else np.zeros(1, array.dtype))
        access = cl.mem_flags.READ_WRITE if writable else cl.mem_flags.READ_ONLY
        return cl.Buffer(self.cl_context, access | cl.mem_flags.COPY_HOST_PTR, hostbuf=data)

    def lend(self, array: np.ndarray) -> cl.Buffer:
        """`array` for kernels to read, without a copy on a CPU device (the device reads
        host memory): the caller keeps it alive and unchanged until the queue has been
        waited on. A copy elsewhere."""
        if not self.device.type & cl.device_type.CPU or not array.size:
            return self.upload(array)
        data = np.ascontiguousarray(array)
        return cl.Buffer(self.cl_context, cl.mem_flags.READ_ONLY | cl.mem_flags.USE_HOST_PTR,
                         hostbuf=data)

    def lend_writable(self, array: np.ndarray) -> cl.Buffer:
        """A buffer kernels write straight into `array` on a CPU device (the caller keeps
        it alive until `sync_lent` has run); elsewhere a device buffer of its size."""
        if self.device.type & cl.device_type.CPU and array.size \
                and array.flags.c_contiguous:
            return cl.Buffer(self.cl_context, cl.mem_flags.READ_WRITE
                             | cl.mem_flags.USE_HOST_PTR, hostbuf=array)
        return self.buffer(array.nbytes)

    def sync_lent(self, pairs: list[tuple[cl.Buffer, np.ndarray]]) -> None:
        """After kernels wrote buffers from `lend_writable`: their contents in the
        arrays (mapping a host-pointer buffer makes the host copy current; where the
        map is elsewhere, or the buffer was the device's own, it is copied)."""
        mapped = [cl.enqueue_map_buffer(self.queue, buffer, cl.map_flags.READ, 0,
                                        array.shape, array.dtype, is_blocking=False)
                  for buffer, array in pairs]
        if mapped:
            cl.wait_for_events([event for _, event in mapped])
        for (view, _), (_, array) in zip(mapped, pairs):
            if view.__array_interface__["data"][0] != array.__array_interface__["data"][0]:
                array[...] = view
        # the maps end with `mapped`, on return

    def read(self, buffer: cl.Buffer, shape: tuple[int, ...], dtype) -> np.ndarray:
        """The contents of `buffer` as a numpy array, by mapping it: no copy on a CPU
        device, where device memory is host memory. The array keeps the buffer alive."""
        return self.read_all([(buffer, shape, dtype)])[0]

    def read_all(self, reads: list[tuple[cl.Buffer, tuple[int, ...], object]]
                 ) -> list[np.ndarray]:
        """Several `read`s, mapped together and waited for once."""
        mapped = [cl.enqueue_map_buffer(self.queue, buffer, cl.map_flags.READ
                                        | cl.map_flags.WRITE, 0, shape, dtype,
                                        is_blocking=False)
                  for buffer, shape, dtype in reads]
        cl.wait_for_events([event for _, event in mapped])
        return [_held_view(buffer, array) for (buffer, _, _), (array, _) in zip(reads, mapped)]

    def read_into(self, copies: list[tuple[cl.Buffer, np.ndarray]]) -> None:
        """Each buffer's contents copied into its (contiguous) array, waited for once."""
        events = [cl.enqueue_copy(self.queue, array, buffer, is_blocking=False)
                  for buffer, array in copies]
        if events:
            cl.wait_for_events(events)

    def scratch(self, name: str, nbytes: int) -> cl.Buffer:
        """A device buffer of at least `nbytes` kept under `name` and reused by every
        frame: for data that lives only within one frame (setup's triangles, the tile
        lists), so a frame does not allocate, and fault in, fresh memory each time.
        Never hand one to the caller: the next frame overwrites it."""
        held = self._scratch.get(name)
        if held is None or held[1] < nbytes:  # sizes kept here: Buffer.size asks the driver
            held = self._scratch[name] = (self.buffer(nbytes), max(int(nbytes), 1))
        return held[0]

    def buffer(self, nbytes: int) -> cl.Buffer:
        """An uninitialized read-write device buffer."""
        return cl.Buffer(self.cl_context, cl.mem_flags.READ_WRITE, max(int(nbytes), 1))

    def sub_buffer(self, buffer: cl.Buffer, offset: int, nbytes: int) -> cl.Buffer:
        """`nbytes` of `buffer` from `offset` (which the device must allow: its
        mem_base_addr_align), as a buffer; over a frame_buffer's host block, its part."""
        sub = buffer.get_sub_region(offset, nbytes)
        host = _host_block(buffer)
        if host is not None:
            sub.host_block = host.view(np.uint8)[offset:offset + nbytes]
        return sub

    def frame_buffer(self, nbytes: int) -> cl.Buffer:
        """An uninitialized read-write buffer for one frame's data that may be handed out
        (read() maps it; the arrays keep it): on a CPU device over a recycled host block
        (HostBlocks: no fresh memory to fault in each frame), else a device buffer."""
        if not self.device.type & cl.device_type.CPU:
            return self.buffer(nbytes)
        return cl.Buffer(self.cl_context, cl.mem_flags.READ_WRITE | cl.mem_flags.USE_HOST_PTR,
                         hostbuf=self.host_blocks.take(nbytes))

    def host_array(self, shape: tuple[int, ...], dtype) -> np.ndarray:
        """An uninitialized array for results handed out, in recycled host memory
        (HostBlocks: reused once nothing holds it, so a loop that drops each result
        does not fault in fresh memory for the next), page-aligned as a CPU device
        may use it in place."""
        dtype = np.dtype(dtype)
        nbytes = int(np.prod(shape)) * dtype.itemsize
        return self.host_blocks.take(nbytes).view(dtype).reshape(shape)

    def __repr__(self) -> str:
        return f"Context({self.name!r})"

