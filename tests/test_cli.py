"""The command line, run in-process and as an installed script."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from helpers import usable_devices

import clraster as cr
from clraster import io
from clraster.cli import main


def test_render_png_and_exr(tmp_path, capsys):
    png = tmp_path / "spot.png"
    assert main(["render", "configs/scenes/spot.toml", "-o", str(png),
                 "--resolution", "64x48", "--shading", "gouraud", "--spp", "4", "-v"]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "variant: VariantKey(shading='gouraud'" in out
    pixels, _ = io.read_image(png)
    assert pixels.shape == (48, 64, 4) and pixels[..., 3].max() == 1.0
    exr = tmp_path / "spot.exr"
    assert main(["render", "configs/scenes/spot.toml", "-o", str(exr),
                 "--resolution", "32x24", "--tile-size", "8"]) == 0
    pixels, names = io.read_image(exr)
    assert names == ("R", "G", "B", "A", "Z", "id")
    assert np.isfinite(pixels[..., 4][pixels[..., 3] > 0]).all()


@pytest.mark.parametrize(("args", "message"), [
    (["--resolution", "64"], "expected WIDTHxHEIGHT"),
    (["--resolution", "0x10"], "width and height must be from 1 to 16384, got 0x10 (WxH)"),
    (["--shading", "toon"], "invalid choice: 'toon'"),
    (["--tile-size", "12"], "invalid choice: 12"),
    (["--spp", "2"], "spp: 2 is not a square number"),
    (["-o", "out.jpg"], "must end in one of .exr, .png"),
])
def test_bad_arguments_exit_2(tmp_path, capsys, args, message):
    base = ["render", "configs/scenes/spot.toml", "-o", str(tmp_path / "x.png")]
    with pytest.raises(SystemExit) as exc:
        code = main(base + args)
        raise SystemExit(code)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_missing_scene_exits_2(tmp_path, capsys):
    assert main(["render", str(tmp_path / "none.toml"), "-o", str(tmp_path / "x.png")]) == 2
    assert "scene file not found" in capsys.readouterr().err


def test_info_lists_devices(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("[0] ") and "chosen: " in out


def test_installed_script_runs():
    result = subprocess.run([sys.executable, "-m", "clraster", "info"], capture_output=True,
                            text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert "chosen:" in result.stdout


def test_no_opencl_platform_says_how_to_install_one(monkeypatch, capsys):
    import clraster.context as context

    monkeypatch.setattr(context.cl, "get_platforms", lambda: [])
    with pytest.raises(RuntimeError, match=r"pip install \"pyopencl\[pocl\]\""):
        context.Context()
    assert main(["info"]) == 1
    assert "no OpenCL platform was found" in capsys.readouterr().err


def test_device_selection(monkeypatch):
    import clraster.context as context

    first = usable_devices()[0]
    assert context.Context(first.index).name == f"{first.platform} / {first.name}"
    assert context.Context().name == f"{first.platform} / {first.name}"  # the first usable
    monkeypatch.setenv("CLRASTER_DEVICE", first.name[-6:].upper())  # any case, a substring
    assert first.name[-6:] in context.Context().name
    monkeypatch.setenv("CLRASTER_DEVICE", str(first.index))
    assert context.Context().name == f"{first.platform} / {first.name}"
    with pytest.raises(ValueError, match="no OpenCL device matches 'nonexistent-gpu'"):
        context.Context("nonexistent-gpu")
    with pytest.raises(ValueError, match="index 99 is out of range"):
        context.Context(99)


def test_a_device_that_cannot_build_is_passed_over_and_named(monkeypatch, capsys):
    """pip's PoCL 3.0 on a CPU newer than its LLVM fails every build: the default choice
    takes the next device; asked for by name, or the only one, it is refused with the
    compiler's message and the way out."""
    import types

    import clraster.context as context

    good = context._all_devices()[usable_devices()[0].index]
    broken = types.SimpleNamespace(
        name="pthread-newer-cpu", platform=types.SimpleNamespace(name="Old PoCL"),
        type=good.type, max_compute_units=1, global_mem_size=1, max_mem_alloc_size=1)
    said = "error: unknown target CPU 'generic'"
    monkeypatch.setattr(context, "compiler_problem",
                        lambda d, source=None: None if d is good else said)
    monkeypatch.setattr(context, "_all_devices", lambda: [broken, good])
    assert context.Context().device is good
    assert [d.problem for d in context.list_devices()] == [said, None]
    with pytest.raises(RuntimeError, match=r"'Old PoCL / pthread-newer-cpu' cannot build "
                                           r"kernels \(error: unknown target CPU 'generic'\); "
                                           r".*apt-get install pocl-opencl-icd"):
        context.Context("newer-cpu")
    monkeypatch.setattr(context, "_all_devices", lambda: [broken])
    with pytest.raises(RuntimeError, match="no OpenCL device here can build kernels"):
        context.Context()
    assert main(["info"]) == 1
    out = capsys.readouterr().out
    assert ("Old PoCL / pthread-newer-cpu" in out
            and "cannot build kernels: error: unknown target CPU 'generic'" in out)
    assert "chosen: none" in out


def test_compiler_problem_is_the_compilers_first_error(ctx):
    from clraster.context import compiler_problem

    assert compiler_problem(ctx.device) is None
    problem = compiler_problem(ctx.device, "__kernel void f(__global int *a) { a[0] = nope; }")
    assert "nope" in problem and "error" in problem.lower()


def test_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"clraster {cr.__version__}"
    assert cr.__version__ != "unknown"  # installed: the package's own metadata


def test_resolution_errors_speak_width_x_height(tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        main(["render", "configs/scenes/spot.toml", "-o", str(tmp_path / "x.png"),
              "--resolution", "100000x50"])
    assert done.value.code == 2
    assert "got 100000x50 (WxH)" in capsys.readouterr().err


def test_render_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    out = capsys.readouterr().out
    assert "(default: 960x540)" in out and "(default: phong)" in out


def test_a_scene_without_meshes_renders_with_a_warning(tmp_path, capsys):
    scene = tmp_path / "empty.toml"
    scene.write_text("")
    assert main(["render", str(scene), "-o", str(tmp_path / "e.png"),
                 "--resolution", "8x8"]) == 0
    assert "has no meshes" in capsys.readouterr().err


def test_a_bad_device_variable_is_named(monkeypatch, capsys):
    monkeypatch.setenv("CLRASTER_DEVICE", "99")
    assert main(["info"]) == 2
    assert "CLRASTER_DEVICE (environment variable): index 99 is out of range" in \
        capsys.readouterr().err


def test_output_is_checked_before_any_work(tmp_path, capsys, monkeypatch):
    """A folder in place of the file, a missing folder, a folder that refuses new files:
    exit 2 with a message naming the output, and nothing is rendered."""
    import clraster.cli as cli

    def no_render(*args, **kwargs):
        raise AssertionError("rendered before the output was checked")

    monkeypatch.setattr(cli, "render", no_render)
    (tmp_path / "folder.png").mkdir()
    cases = [(tmp_path / "folder.png", "is a directory"),
             (tmp_path / "absent" / "x.png", "directory does not exist")]
    for out, message in cases:
        assert main(["render", "configs/scenes/spot.toml", "-o", str(out)]) == 2
        assert message in capsys.readouterr().err

    def refuse(*args, **kwargs):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr("tempfile.mkstemp", refuse)
    assert main(["render", "configs/scenes/spot.toml", "-o", str(tmp_path / "x.png")]) == 2
    assert "cannot write in" in capsys.readouterr().err


def test_ctrl_c_is_one_line_and_exit_130(tmp_path, capsys, monkeypatch):
    import clraster.cli as cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "render", interrupted)
    assert main(["render", "configs/scenes/spot.toml", "-o", str(tmp_path / "x.png")]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "clraster: interrupted; nothing was written"
    assert not (tmp_path / "x.png").exists()


def test_ctrl_c_in_bench_says_what_it_left(tmp_path, capsys, monkeypatch):
    """bench writes each variant's images as it goes: interrupted, it says so (and
    where), not that nothing was written."""
    import clraster.bench.run as bench_run

    def part_way(config, *, out, **kwargs):
        (Path(out) / "spot_textured").mkdir(parents=True)
        (Path(out) / "spot_textured" / "default.png").write_bytes(b"made")
        raise KeyboardInterrupt

    monkeypatch.setattr(bench_run, "run", part_way)
    out = tmp_path / "bench-out"
    assert main(["bench", "--quick", "--out", str(out), "--no-progress"]) == 130
    err = capsys.readouterr().err.strip()
    assert err == (f"clraster: interrupted; 1 files written to {out} before it stopped "
                   "(images of the variants done; the report was not written)")
    # an interrupted bench that had written nothing says that
    monkeypatch.setattr(bench_run, "run", lambda *a, **k: (_ for _ in ()).throw(
        KeyboardInterrupt))
    assert main(["bench", "--quick", "--out", str(tmp_path / "empty"), "--no-progress"]) == 130
    assert capsys.readouterr().err.strip() == "clraster: interrupted; nothing was written"


def test_ctrl_c_while_frames_render_exits_130_with_one_line(tmp_path):
    """SIGINT once the frames have begun (the verbose device line comes first): exit
    130, the one line, nothing written, whatever the machine's load (no clock)."""
    out = tmp_path / "x.png"
    process = subprocess.Popen(
        [sys.executable, "-m", "clraster", "render", "configs/scenes/spot_textured.toml",
         "--resolution", "64x64", "--repeat", "1000000000", "-v", "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # a shell starts background jobs with SIGINT ignored, and Python keeps that:
        # the child gets the default, as a terminal's process has
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert process.stdout.readline().startswith("device: ")
    process.send_signal(signal.SIGINT)
    rest, err = process.communicate(timeout=600)  # guards against a hang only
    assert process.returncode == 130
    assert err.strip() == "clraster: interrupted; nothing was written"
    assert rest == ""  # no frame report: the frames stopped
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_is_seen_while_a_kernel_still_runs():
    """The render thread's wait does not hold the main thread: the interrupt reaches it
    while the work (a kernel that has not returned, here an event never set) goes on."""
    import clraster.cli as cli

    never = threading.Event()
    started = threading.Event()

    def long_kernel():
        started.set()
        never.wait()

    def interrupt():
        started.wait()
        os.kill(os.getpid(), signal.SIGINT)

    # Python's own handler, whatever the shell started this process with (a background
    # job has SIGINT ignored)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Thread(target=interrupt, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            cli._in_worker(long_kernel)
        assert not never.is_set()  # the "kernel" was still running when main saw Ctrl-C
    finally:
        never.set()
        signal.signal(signal.SIGINT, previous)


def test_verbose_announces_the_t_junction_scan_of_a_large_mesh(tmp_path, capsys, monkeypatch):
    import clraster.cli as cli

    monkeypatch.setattr(cli, "LARGE_MESH_FACES", 1)  # spot stands in for a large mesh
    assert main(["render", "configs/scenes/spot.toml", "-o", str(tmp_path / "x.png"),
                 "--resolution", "16x16", "-v"]) == 0
    assert "faces for T-junctions (--verbose only)" in capsys.readouterr().out


def test_repeated_frames_do_not_hold_each_others_memory(tmp_path, capsys, monkeypatch):
    """--repeat times frames as a loop of renders does: each frame is let go before
    the next begins, so its recycled host memory (Context.frame_buffer) is reused
    rather than every frame allocating and page-faulting fresh memory."""
    import weakref

    from clraster import cli

    alive: list[weakref.ref] = []
    held_at_start: list[int] = []

    def counted_render(*args, **kwargs):
        held_at_start.append(sum(ref() is not None for ref in alive))
        frame = cr.render(*args, **kwargs)
        alive.append(weakref.ref(frame))
        return frame

    monkeypatch.setattr(cli, "render", counted_render)
    out = tmp_path / "x.png"
    assert main(["render", "configs/scenes/spot.toml", "--resolution", "32x24",
                 "--repeat", "4", "-o", str(out)]) == 0
    assert held_at_start == [0] * 5  # the first frame, then the four timed
    assert "frame time over 4 frames" in capsys.readouterr().out
