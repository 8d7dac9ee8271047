"""The benchmark's conformance section: the differential harness
(clraster.conformance) on many random cases, mismatches counted by path, with the
run's seed so any case can be replayed.

Also runs alone: `python -m clraster.bench.conformance --cases 100000 --seed 21 --out
DIR` writes DIR/conformance.json and DIR/conformance.md (the section as report.md
has it)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..conformance import FORMS, FormContexts, Verdict, draw_cases, run_case, summarize
from ..conformance.cases import make_case
from ..context import Context

CHUNK = 250  # cases per task of a worker process

_contexts: FormContexts | None = None


def _run_chunk(chunk: list[tuple[int, str, int]]) -> list[dict]:
    """Cases (index, path, seed) on the form their index picks, in a worker process
    that keeps one FormContexts."""
    global _contexts
    if _contexts is None:
        _contexts = FormContexts(Context())
    return [dataclasses.asdict(run_case(_contexts, make_case(path, seed),
                                        FORMS[i % len(FORMS)]))
            for i, path, seed in chunk]


def run_section(cases: int, seed: int, workers: int = 1) -> dict:
    """The section's figures: per path, cases, failures, pixels judged, wrong ids and
    the worst errors over their bounds; the failing cases' replay lines."""
    drawn = [(i, path, s) for i, (path, s) in enumerate(draw_cases(cases, seed))]
    chunks = [drawn[k:k + CHUNK] for k in range(0, len(drawn), CHUNK)]
    start = time.perf_counter()
    # a pool's processes start and build their kernels anew: worth it past one chunk
    workers = min(workers, len(chunks))
    if workers > 1:
        # spawned, not forked: a fork of a process whose OpenCL runtime has started
        # its threads can hang in the child (the benchmark's own Context is open)
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")
                                 ) as pool:
            rows = [row for part in pool.map(_run_chunk, chunks) for row in part]
    else:
        rows = [row for part in map(_run_chunk, chunks) for row in part]
    seconds = time.perf_counter() - start
    verdicts = [Verdict(**row) for row in rows]
    paths = [dict(dataclasses.asdict(s), first_failure=None if s.first_failure is None
                  else s.first_failure.replay()) for s in summarize(verdicts)]
    return {"cases": cases, "seed": seed, "forms": len(FORMS), "seconds": seconds,
            "workers": workers, "machine": platform.processor() or platform.machine(),
            "device": Context().name, "paths": paths,
            "failures": [v.replay() for v in verdicts if not v.ok][:50]}


def markdown(section: dict) -> list[str]:
    """The section as report.md has it."""
    if not section:
        return []
    failures = sum(p["failures"] for p in section["paths"])
    lines = ["## Stability: every path against the float64 oracle", "",
             f"{section['cases']} random cases (seed {section['seed']}: "
             f"`clraster.conformance.draw_cases({section['cases']}, {section['seed']})`), "
             f"each on one of the {section['forms']} raster forms in turn (stamps of 4, 8 "
             "and 16 pixels and the per-pixel kernel, tiles 4 to 128), judged against "
             "`clraster.reference.rasterize` at every pixel centre it calls decided: ids "
             "exact, weights and depth within their snapping bounds (docs: Testing and "
             f"stability). {failures} failing cases. Device: {section['device']}; "
             f"{section['seconds']:.0f} s in {section['workers']} processes.", "",
             "| path | cases | failing | pixel centres judged | wrong ids | worst weight "
             "or depth error / bound |", "|---|---:|---:|---:|---:|---:|"]
    for p in section["paths"]:
        worst = max(p["weight_excess"], p["depth_excess"])
        lines.append(f"| {p['path']} | {p['cases']} | {p['failures']} | {p['judged']} | "
                     f"{p['id_mismatches']} | {worst:.3f} |")
    lines.append("")
    if section["failures"]:
        lines += ["Failing cases (replay with `ctx = clraster.Context()`):", ""]
        lines += [f"- `{line}`" for line in section["failures"]] + [""]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=21)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", default="bench-out")
    args = parser.parse_args()
    section = run_section(args.cases, args.seed, args.workers)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "conformance.json").write_text(json.dumps(section, indent=1))
    (out / "conformance.md").write_text("\n".join(markdown(section)))
    print("\n".join(markdown(section)))


if __name__ == "__main__":
    main()
