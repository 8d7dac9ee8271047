"""Command line: `clraster render SCENE.toml -o OUT.png`, `clraster info`."""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from . import validate
from .context import Context, list_devices
from .frame.render import render
from .io import FORMATS, PICTURES, check_output
from .modes import OUTPUTS
from .options import FIELDS as option_fields
from .options import RenderOptions
from .scene.normals import find_t_junctions
from .scene.toml import load_scene

T = TypeVar("T")
# Meshes from this many faces up are announced before --verbose scans them.
LARGE_MESH_FACES = 100_000


def _outputs(text: str) -> tuple[str, ...]:
    """'color,depth,normal' -> the channel names, each checked."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in OUTPUTS]
    if not names or unknown:
        raise argparse.ArgumentTypeError(
            f"expected channel names from {', '.join(OUTPUTS)}, got '{text}'")
    return names


def _resolution(text: str) -> tuple[int, int]:
    """'WxH' -> (H, W)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 1920x1080, "
                                         f"got '{text}'") from None
    limit = validate.MAX_RESOLUTION
    if not (1 <= w <= limit and 1 <= h <= limit):
        raise argparse.ArgumentTypeError(f"width and height must be from 1 to {limit}, "
                                         f"got {w}x{h} (WxH)")
    return h, w


def _option_flags(parser: argparse.ArgumentParser) -> None:
    """A flag for each RenderOptions field the CLI takes, its default, choices and help
    from the record."""
    for f in option_fields:
        if not f.metadata["cli"]:
            continue
        flag = "--" + f.name.replace("_", "-")
        choices = f.metadata["choices"]
        if f.name == "outputs":
            parser.add_argument(flag, type=_outputs, default=",".join(f.default),
                                metavar="NAMES", help=f.metadata["help"] + ", comma-separated "
                                "(an EXR gets them all)")
        elif f.type in ("int", int):
            parser.add_argument(flag, type=int, default=f.default, choices=choices,
                                metavar="N" if choices is None else None,
                                help=f.metadata["help"])
        else:
            parser.add_argument(flag, choices=choices, default=f.default,
                                help=f.metadata["help"])


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(prog="clraster", description=__doc__)
    parser.add_argument("--version", action="version", version=f"clraster {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    defaults = argparse.ArgumentDefaultsHelpFormatter

    r = sub.add_parser("render", help="render a TOML scene to an image",
                       formatter_class=defaults)
    r.add_argument("scene", help="scene file (.toml)")
    r.add_argument("-o", "--output", required=True,
                   help=f"output image ({', '.join(FORMATS)})")
    r.add_argument("--output-png-of", choices=PICTURES, default="color", metavar="CHANNEL",
                   help=f"the channel a PNG shows: {', '.join(PICTURES)} (a normal map: "
                        "n / 2 + 0.5)")
    r.add_argument("--resolution", type=_resolution, default="960x540", metavar="WxH",
                   help="image size, width x height")
    _option_flags(r)
    r.add_argument("--device", default=None,
                   help="OpenCL device: index or name substring (None: CLRASTER_DEVICE, "
                        "else the first)")
    r.add_argument("--repeat", type=int, default=1, metavar="N",
                   help="render a warm-up frame, then N frames, and report the median, "
                        "min and max frame time; 1 renders a single frame, no warm-up")
    r.add_argument("--verbose", "-v", action="store_true",
                   help="print the kernel variant, builds and per-stage times")

    v = sub.add_parser("view", help="a live viewer in the browser: orbit the scene, switch "
                       "shading, filters and channels, compare two variants",
                       formatter_class=defaults)
    v.add_argument("scene", help="scene file (.toml); read again when it changes")
    v.add_argument("--resolution", type=_resolution, default="960x540", metavar="WxH",
                   help="frame size at rest (moving, half of each side)")
    v.add_argument("--port", type=int, default=8765,
                   help="port to listen on (0: any free one, printed)")
    v.add_argument("--host", default="127.0.0.1",
                   help="address to listen on; another than this machine's loopback lets "
                        "anyone who can reach it view the scene (warned)")
    v.add_argument("--no-browser", action="store_true",
                   help="do not open the page in the browser")
    v.add_argument("--device", default=None,
                   help="OpenCL device: index or name substring (None: CLRASTER_DEVICE, "
                        "else the first)")

    sub.add_parser("info", help="list OpenCL devices, the one chosen, and how to check it")

    c = sub.add_parser("check", help="a conformance self-check of an OpenCL device: every "
                                     "kernel against its float64 or numpy form",
                       formatter_class=defaults)
    c.add_argument("--device", default=None,
                   help="OpenCL device: index or name substring (see `clraster info`; "
                        "default: CLRASTER_DEVICE, else the first)")
    c.add_argument("--quick", action="store_true",
                   help="fewer cases and tile sizes: under a minute on two cores")

    j = sub.add_parser("batch", help="render the frames of a jobs file on dask.distributed",
                       formatter_class=defaults)
    j.add_argument("jobs", help="jobs file (.toml)")
    j.add_argument("--out", required=True, help="output folder: <job>/<view>.<ext> and "
                                                "manifest.jsonl")
    where = j.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of a local cluster (None: cores / threads)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running dask scheduler, e.g. tls://head:8786 (see cluster security)")
    j.add_argument("--threads-per-worker", type=int, default=1, metavar="T",
                   help="PoCL threads in each local worker")
    j.add_argument("--views-per-task", type=int, default=1, metavar="K",
                   help="views of a job rendered by one task (one render_batch call): "
                        "fewer tasks for the scheduler when frames are small")
    j.add_argument("--force", action="store_true",
                   help="render every frame again, even those already done")
    j.add_argument("--ship-scenes", action="store_true",
                   help="send scene files and the files they name to the workers (no "
                        "shared file system needed)")
    j.add_argument("--no-progress", action="store_true", help="no progress bar")
    _cluster_security_flags(j)

    b = sub.add_parser("bench", help="the benchmark report: error against time, llvmpipe, "
                                     "scaling", formatter_class=defaults)
    b.add_argument("--quick", action="store_true",
                   help="a smoke test that finishes in under two minutes")
    b.add_argument("--config", default=str(Path(__file__).resolve().parents[1] / "configs"
                                           / "bench.toml"),
                   help="benchmark config")
    b.add_argument("--out", default="bench-out", help="folder for the report (its files "
                                                      "are overwritten)")
    b.add_argument("--no-progress", action="store_true", help="no progress bars")
    refs = b.add_mutually_exclusive_group()
    refs.add_argument("--workers", type=int, default=None, metavar="N",
                      help="render the float64 references on a local dask cluster of N "
                           "workers (timings stay local)")
    refs.add_argument("--scheduler", default=None, metavar="ADDRESS",
                      help="render the references on the dask cluster at ADDRESS")
    _cluster_security_flags(b)
    return parser


def _cluster_security_flags(parser: argparse.ArgumentParser) -> None:
    """How a command that uses dask reaches its cluster (clraster/batch/security.py)."""
    group = parser.add_argument_group(
        "cluster security", "a dask scheduler runs the code its clients send: tls:// "
        "schedulers need the cluster's CA and a certificate it signed; plain tcp:// only "
        "to loopback, unless --insecure")
    group.add_argument("--tls-ca-file", default=None, metavar="PEM",
                       help="the cluster's certificate authority (default: dask's "
                            "distributed.comm.tls.ca-file)")
    group.add_argument("--tls-cert", default=None, metavar="PEM",
                       help="this client's certificate, signed by that CA (default: "
                            "distributed.comm.tls.client.cert)")
    group.add_argument("--tls-key", default=None, metavar="PEM",
                       help="its private key (default: distributed.comm.tls.client.key)")
    group.add_argument("--tls", action="store_true",
                       help="the local cluster over TLS with temporary credentials")
    group.add_argument("--insecure", action="store_true",
                       help="allow a plain tcp:// scheduler on another machine (a trusted "
                            "network only; warned on every run)")


def _cluster_client(args: argparse.Namespace):
    """The client to args.scheduler (None without one), by the security flags."""
    from .batch.security import ClusterCredentials, connect

    if args.tls and args.scheduler:
        raise ValueError("--tls: makes temporary credentials for the local cluster; a "
                         "scheduler's are given with --tls-ca-file, --tls-cert, --tls-key")
    if not args.scheduler:
        if args.insecure or args.tls_ca_file or args.tls_cert or args.tls_key:
            raise ValueError("--insecure, --tls-ca-file, --tls-cert and --tls-key apply "
                             "to --scheduler (the local cluster listens on loopback; "
                             "--tls secures it)")
        return None
    return connect(args.scheduler, ClusterCredentials(args.tls_ca_file, args.tls_cert,
                                                      args.tls_key), args.insecure)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    started = time.time()
    try:
        return _run(args)
    except KeyboardInterrupt:
        print(f"clraster: interrupted; {_left_behind(args, started)}", file=sys.stderr)
        if any(t.name == RENDER_THREAD and t.is_alive() for t in threading.enumerate()):
            # A kernel is still running and cannot be stopped; leaving through the
            # interpreter's shutdown would wait for it (seconds on a large frame).
            sys.stderr.flush()
            sys.stdout.flush()
            os._exit(130)
        return 130


def _left_behind(args: argparse.Namespace, started: float) -> str:
    """What an interrupted command leaves: the files it wrote (bench and batch write
    theirs as they go), or that nothing was written."""
    target = getattr(args, "out", None) or getattr(args, "output", None)
    if target is None or not Path(target).exists():
        return "nothing was written"
    target = Path(target)
    files = [p for p in target.rglob("*") if p.is_file()] if target.is_dir() else [target]
    made = [p for p in files if p.stat().st_mtime >= started - 1]
    if not made:
        return "nothing was written"
    if args.command == "bench":
        return (f"{len(made)} files written to {target} before it stopped (images of the "
                "variants done; the report was not written)")
    if args.command == "batch":
        return (f"{len(made)} files written to {target} before it stopped (the same "
                "command resumes: finished frames are skipped)")
    return f"{target} was being written and may be incomplete"


def _run(args: argparse.Namespace) -> int:
    try:
        if args.command == "info":
            return _info()
        if args.command == "bench":
            return _bench(args)
        if args.command == "check":
            from .conformance import selfcheck

            return _in_worker(lambda: selfcheck.main(args.device, args.quick))
        if args.command == "batch":
            return _batch(args)
        if args.command == "view":
            return _view(args)
        return _render(args)
    except (ValueError, TypeError, FileNotFoundError, MemoryError, PermissionError,
            IsADirectoryError) as exc:
        print(f"clraster: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the disk filled or vanished while the image was written
        print(f"clraster: error: output: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # no OpenCL platform, kernel build failures
        print(f"clraster: {exc}", file=sys.stderr)
        return 1


def _view(args: argparse.Namespace) -> int:
    try:
        from .view.server import serve
    except ImportError as exc:  # aiohttp is the [view] extra
        raise RuntimeError(f"view needs {exc.name}: pip install \"clraster[view]\"") from None
    scene = Path(args.scene)
    if not scene.is_file():
        raise FileNotFoundError(f"scene file not found: {scene}")
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port: {args.port} must be from 0 to 65535")
    try:
        return serve(scene, args.resolution, args.host, args.port, not args.no_browser,
                     args.device)
    except OSError as exc:  # the port is taken, the address is not this machine's
        raise ValueError(f"--host/--port: cannot listen on {args.host}:{args.port} "
                         f"({exc.strerror or exc})") from None


def _bench(args: argparse.Namespace) -> int:
    from .bench import run as bench

    for module in ("matplotlib", "tqdm"):
        try:
            __import__(module)
        except ImportError:
            raise RuntimeError(f"bench needs {module}: pip install \"clraster[bench]\"") from None
    command = "clraster " + " ".join(sys.argv[1:]) if sys.argv[1:] else "clraster bench"
    client, cluster = _cluster_client(args), None
    if args.workers is not None:
        from distributed import Client

        from .batch.engine import local_cluster

        cluster = local_cluster(validate.positive_int("--workers", args.workers), 1,
                                tls=args.tls)
        client = Client(cluster)
    elif args.tls and client is None:
        raise ValueError("--tls: secures the local cluster of --workers N")
    try:
        report = bench.run(args.config, quick=args.quick, out=args.out, command=command,
                           progress_bars=not args.no_progress, client=client)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    print(f"wrote {Path(args.out) / 'report.md'}, report.html and report.json "
          f"({len(report['scenes'])} scenes)")
    if "unavailable" in report["peer"]:
        print(f"llvmpipe not measured: {report['peer']['unavailable']}")
    return 0


RENDER_THREAD = "clraster-render"


def _in_worker(work: Callable[[], T]) -> T:
    """`work()` on a helper thread while the main thread waits in short slices: a
    blocking OpenCL wait does not return to Python until its kernel ends, so Ctrl-C
    would otherwise be seen only then."""
    outcome: dict[str, Any] = {}

    def target() -> None:
        try:
            outcome["value"] = work()
        except BaseException as exc:  # re-raised on the main thread below
            outcome["error"] = exc

    worker = threading.Thread(target=target, name=RENDER_THREAD, daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.05)
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


def _batch(args: argparse.Namespace) -> int:
    try:
        from .batch import engine
    except ImportError as exc:
        raise RuntimeError(f"batch needs {exc.name}: pip install \"clraster[batch]\"") from None
    from .batch.jobs import load_jobs

    jobs = load_jobs(args.jobs)
    threads = validate.positive_int("--threads-per-worker", args.threads_per_worker)
    workers = None if args.workers is None else validate.positive_int("--workers",
                                                                       args.workers)
    client = _cluster_client(args)

    def announce(cluster_client) -> None:
        if engine.dashboard_available() and not args.no_progress:
            print(f"dask dashboard: {cluster_client.dashboard_link}", file=sys.stderr)

    summary = engine.run(jobs, args.out, client, force=args.force, ship_scenes=args.ship_scenes,
                         progress=not args.no_progress, workers=workers,
                         threads_per_worker=threads, tls=args.tls, on_start=announce,
                         views_per_task=validate.positive_int("--views-per-task",
                                                              args.views_per_task))
    total = summary.rendered + summary.skipped + len(summary.failed)
    rate = summary.rendered / summary.seconds if summary.seconds else 0.0
    print(f"{total} frames: {summary.rendered} rendered ({rate:.1f} frames/s), "
          f"{summary.skipped} already done, {len(summary.failed)} failed; "
          f"manifest: {Path(args.out) / 'manifest.jsonl'}")
    for job, view, error in summary.failed:
        print(f"clraster: failed: {job} view {view}: {error}", file=sys.stderr)
    return 0 if summary.ok else 1


def _info() -> int:
    """The devices, and the one chosen; 1 where none can build kernels."""
    for dev in list_devices():
        print(dev.describe())
    try:
        print(f"chosen: {Context().name}")
    except RuntimeError as exc:
        print(f"chosen: none: {exc}")
        return 1
    print("check that a device renders correctly: clraster check [--device SEL] [--quick]")
    return 0


def _with_picture(outputs: tuple[str, ...], args: argparse.Namespace) -> tuple[str, ...]:
    """The channels to render: those asked, and the one a PNG output shows."""
    wanted = args.output_png_of if Path(args.output).suffix.lower() == ".png" else None
    return outputs if wanted is None or wanted in outputs else (*outputs, wanted)


def _render(args: argparse.Namespace) -> int:
    check_output(args.output)  # before any work: a bad output fails at once
    repeat = validate.positive_int("--repeat", args.repeat)
    scene = load_scene(args.scene)
    if not scene.meshes:
        print(f"clraster: warning: {args.scene} has no meshes; the image is the background",
              file=sys.stderr)
    options = RenderOptions(**{f.name: getattr(args, f.name) for f in option_fields
                               if f.metadata["cli"]})
    options = dataclasses.replace(options, outputs=_with_picture(options.outputs, args))
    ctx = Context(args.device)
    if args.verbose:  # first, so a watcher knows the frames have begun
        print(f"device: {ctx.name}", flush=True)

    def one_frame():
        start = time.perf_counter()
        frame = render(ctx, scene, options, resolution=args.resolution)
        return frame, time.perf_counter() - start

    frame, first = _in_worker(one_frame)
    # Only each frame's timings are kept, not the frame: a frame's arrays hold its
    # buffers' host memory, and frames kept alive would make every later frame
    # allocate (and page-fault) fresh memory instead of reusing it.
    runs = []
    for _ in range(repeat if repeat > 1 else 0):  # after the first, which builds kernels
        del frame
        frame, seconds = _in_worker(one_frame)
        runs.append((frame.timings, seconds))
    runs = runs or [(frame.timings, first)]
    frame.write(args.output, args.output_png_of)
    h, w = args.resolution
    times = sorted(t for _, t in runs)
    msaa = f", msaa {options.msaa}" if options.msaa > 1 else ""
    print(f"wrote {args.output} ({w}x{h}, {options.shading}, {options.spp} spp{msaa})")
    if repeat > 1:
        print(f"frame time over {repeat} frames after a warm-up: median "
              f"{statistics.median(times) * 1000:.1f} ms, min {times[0] * 1000:.1f} ms, "
              f"max {times[-1] * 1000:.1f} ms (first frame {first * 1000:.1f} ms)")
    else:
        print(f"frame time: {first * 1000:.1f} ms (first frame: includes kernel builds)")
    if args.verbose:
        print(f"variant: {frame.variant}")
        for build in ctx.builds:
            print(f"built {build.kernel_file} {' '.join(build.options)} "
                  f"in {build.seconds * 1000:.0f} ms ({build.source})")
        print(f"scene buffers reused from an earlier frame: {frame.scene_cached}")
        for mesh in scene.meshes:
            faces = len(mesh.data.faces)
            if faces >= LARGE_MESH_FACES:  # the scan takes seconds on a million faces
                print(f"mesh '{mesh.name}': checking {faces} faces for T-junctions "
                      "(--verbose only)...", flush=True)
            junctions = find_t_junctions(mesh.data.vertices, mesh.data.faces)
            if len(junctions):
                print(f"mesh '{mesh.name}': {len(junctions)} T-junctions (vertices inside "
                      "another face's edge: cracks; "
                      "clraster.scene.normals.split_t_junctions mends them)")
        label = "median per stage" if repeat > 1 else "per stage"
        print(f"{label}:")
        for stage in runs[0][0]:
            median = statistics.median(timings[stage] for timings, _ in runs)
            print(f"  {stage:>18}: {median * 1000:8.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
