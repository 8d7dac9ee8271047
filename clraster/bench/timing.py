"""Timing: frames of several jobs interleaved in shuffled rounds, medians with min and
max; the Pareto front of error against time."""

from __future__ import annotations

import os
import random
import statistics
import time

from ..frame.render import render

# Frames (pairs, with a peer) a measurement takes at most, as a multiple of its runs,
# however short its frames are against its seconds.
MOST_RUNS_FACTOR = 10


def alternate(ours, theirs, runs: int, seconds: float, bar=None) -> tuple[list, list, list]:
    """Frames of clraster (`ours()`, returning a Frame) and of the peer (`theirs()`;
    None: clraster's alone) alternating: `runs` pairs, and more until `seconds` have
    passed (at most MOST_RUNS_FACTOR x runs); a 3 ms frame's 31 pairs are 0.3 s, and
    twelve such samples in a row put the textured spot at 480x270 at 1.41 to 2.74.
    Each side's frame times, and clraster's frames' stage timings; `bar` (tqdm) counts
    the pairs."""
    mine, peers, stages = [], [], []
    began = time.perf_counter()
    while len(mine) < runs or (time.perf_counter() - began < seconds
                               and len(mine) < MOST_RUNS_FACTOR * runs):
        start = time.perf_counter()
        frame = ours()
        mine.append(time.perf_counter() - start)
        stages.append(frame.timings)
        if theirs is not None:
            start = time.perf_counter()
            theirs()
            peers.append(time.perf_counter() - start)
        if bar is not None:
            bar.update(1)
    return mine, peers, stages


def set_threads(threads: int) -> None:
    """Give PoCL and llvmpipe the same number of threads (before either starts)."""
    os.environ["LP_NUM_THREADS"] = str(threads)
    os.environ["POCL_MAX_PTHREAD_COUNT"] = str(threads)
    os.environ["POCL_CPU_MAX_CU_COUNT"] = str(threads)


def time_frames(jobs: dict[str, tuple], runs: int, progress) -> dict[str, dict]:
    """Warm up every job (Context, scene, render options), then `runs` interleaved
    rounds; medians, min, max, stages."""
    results: dict[str, dict] = {}
    for name, (ctx, scene, kwargs) in jobs.items():
        builds = len(ctx.builds)
        frame = render(ctx, scene, **kwargs)
        results[name] = {"build_s": sum(b.seconds for b in ctx.builds[builds:]),
                         "builds": len(ctx.builds) - builds, "times": [], "stages": [],
                         "frame": frame}
        progress.update(1)
    order = list(jobs)
    rng = random.Random(0)
    for _ in range(runs):
        rng.shuffle(order)
        for name in order:
            ctx, scene, kwargs = jobs[name]
            start = time.perf_counter()
            frame = render(ctx, scene, **kwargs)
            results[name]["times"].append(time.perf_counter() - start)
            results[name]["stages"].append(frame.timings)
            results[name]["frame"] = frame
            progress.update(1)
    for r in results.values():
        t = r["times"]
        r["median_s"], r["min_s"], r["max_s"] = statistics.median(t), min(t), max(t)
        r["stage_median_s"] = {k: statistics.median(s[k] for s in r["stages"])
                               for k in r["stages"][0]}
    return results


def time_peer(renderer, runs: int, progress) -> dict:
    image = renderer.render()  # warm-up: shader compilation, first uploads
    progress.update(1)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        image = renderer.render()
        times.append(time.perf_counter() - start)
        progress.update(1)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "image": image}


def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats on both time and error (sorted by time)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


class NullBar:
    def update(self, n: int) -> None:
        pass
