"""Throughput of `clraster batch` on this machine, for the README's cluster plan.

    python bench/batch_throughput.py [--views 64] [--resolution 512x512]

Renders one orbit job (the bunny, PNG colour) with one worker of all the cores'
threads and with one single-threaded worker per core, times a loop of render() calls
in one process beside them, and measures the scheduler's cost per task with no-op
tasks. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from pathlib import Path

import clraster as cr
from clraster.batch import engine, load_jobs

ROOT = Path(__file__).resolve().parents[1]


def _noop(i: int) -> int:
    return i


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=64)
    parser.add_argument("--resolution", default="512x512")
    args = parser.parse_args()
    w, h = (int(v) for v in args.resolution.split("x"))
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        jobs_path = Path(tmp) / "jobs.toml"
        jobs_path.write_text(f"""
[[jobs]]
name = "bunny"
scene = "{ROOT / 'configs/scenes/bunny.toml'}"
resolution = [{w}, {h}]
orbit = {{ views = {args.views}, elevation = 20.0 }}
""")
        jobs = load_jobs(jobs_path)
        rows = []
        for workers, threads in ((1, cores), (cores, 1)):
            out = Path(tmp) / f"out-{workers}"
            engine.run(jobs, out, progress=False, workers=workers,
                       threads_per_worker=threads)  # warm: kernel builds cached on disk
            summary = engine.run(jobs, out, force=True, progress=False, workers=workers,
                                 threads_per_worker=threads)
            size = statistics.mean(p.stat().st_size for p in (out / "bunny").glob("*.png"))
            rows.append((f"{workers} worker(s) x {threads} thread(s)",
                         summary.rendered / summary.seconds, size))
        os.environ["POCL_MAX_PTHREAD_COUNT"] = str(cores)
        ctx = cr.Context()
        scene = cr.load_scene(jobs[0].scene)
        cr.render(ctx, scene, resolution=(h, w))
        start = time.perf_counter()
        for i, camera in enumerate(jobs[0].cameras):
            frame = cr.render(ctx, dataclasses.replace(scene, camera=camera), resolution=(h, w))
            frame.write(Path(tmp) / f"{i}.png")
        rows.append(("one process, render() loop", len(jobs[0].cameras)
                     / (time.perf_counter() - start), None))
        from distributed import Client

        cluster = engine.local_cluster(cores, 1)
        with Client(cluster) as client:
            n = 2000
            client.gather(client.map(_noop, range(100)))
            start = time.perf_counter()
            client.gather(client.map(_noop, range(n)))
            per_task = (time.perf_counter() - start) / n
        cluster.close()
    print(f"{args.views} views of the bunny at {w}x{h}, PNG colour, {cores} cores\n")
    print("| how | frames/s | mean PNG bytes |\n|---|---:|---:|")
    for name, fps, size in rows:
        print(f"| {name} | {fps:.1f} | {'' if size is None else f'{size:.0f}'} |")
    print(f"\nscheduler: {per_task * 1e3:.2f} ms per no-op task ({cores} local workers)")


if __name__ == "__main__":
    main()
