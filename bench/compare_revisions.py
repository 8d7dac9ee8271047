"""Time (and optionally compare the images of) this working tree against a git revision.

    python bench/compare_revisions.py REV [--rounds 3] [--images]

The revision is checked out in a temporary git worktree; the same timing script runs
in each tree in its own process, the trees alternating for `--rounds` rounds, so the
machine's noise hits both alike. It renders the benchmark's peer scenes
(configs/bench.toml) at each peer resolution, 7 frames after a warm-up, and prints the
median frame time of each tree and the speed-up. `--images` also renders every example
scene in several modes in both trees and reports the renders that are not bit for bit
equal (with the largest difference), and how closely the one-pixel and the vector
shading kernels agree in each tree. Both trees run with this checkout's virtual
environment.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Run inside a tree (its cwd and PYTHONPATH); only API that every revision has. The
# jobs come from this checkout's configs/bench.toml, so both trees time the same ones.
TIMING = r"""
import json, sys, time
import clraster as cr
ctx = cr.Context()
jobs = json.loads(sys.argv[1])
sizes = jobs["resolutions"]
out = {}
for sc in jobs["scenes"]:
    scene = cr.load_scene("configs/" + sc["file"])
    opts = {k: sc[k] for k in ("shading", "filter") if k in sc}
    for w, h in sizes:
        cr.render(ctx, scene, resolution=(h, w), **opts)
        times = []
        for _ in range(7):
            start = time.perf_counter()
            cr.render(ctx, scene, resolution=(h, w), **opts)
            times.append(time.perf_counter() - start)
        out[f"{sc['name']} {w}x{h}"] = times
print(json.dumps(out))
"""

IMAGES = r"""
import dataclasses, glob, sys, numpy as np
import clraster as cr
ctx = cr.Context()
scalar = cr.Context(ctx.device)  # the same device shading one pixel per work-item
scalar.policy = dataclasses.replace(scalar.policy, vector_width=1)
out = {}
for path in sorted(glob.glob("configs/scenes/*.toml")):
    scene = cr.load_scene(path)
    for shading in ("flat", "gouraud", "phong"):
        for opts in ({}, {"interpolation": "screen"}, {"spp": 4, "cull": "back"},
                     {"specular_model": "blinn", "tile_size": 8}):
            f = cr.render(ctx, scene, resolution=(96, 128), shading=shading, **opts)
            name = f"{path}-{shading}-{sorted(opts.items())}"
            for part in ("color", "depth", "tri_id"):
                out[f"{name}-{part}"] = getattr(f, part)
            out[f"{name}-color-one-pixel"] = cr.render(
                scalar, scene, resolution=(96, 128), shading=shading, **opts).color
np.savez(sys.argv[1], **out)
"""


def _run(tree: Path, code: str, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(tree), "POCL_MAX_PTHREAD_COUNT": "2",
           "POCL_CPU_MAX_CU_COUNT": "2"}
    return subprocess.run([sys.executable, "-c", code, *args], cwd=tree, env=env,
                          check=True, capture_output=True, text=True).stdout


def _print_form_agreement(tree: str, arrays) -> None:
    """How far the vector shading kernel's colours lie from the one-pixel kernel's."""
    import numpy as np

    pairs = [(arrays[k[:-len("-one-pixel")]], arrays[k]) for k in arrays.files
             if k.endswith("-one-pixel")]
    diff = np.concatenate([np.abs(v - s).ravel() for v, s in pairs])
    print(f"{tree}: one-pixel vs vector shading over {len(pairs)} renders: "
          f"{np.count_nonzero(diff)} of {diff.size} colour values differ, largest "
          f"{diff.max():.3g}, mean {diff.mean():.3g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revision")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--images", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old),
                        args.revision], check=True, capture_output=True)
        try:
            trees = {"before": old, "now": ROOT}
            peer = tomllib.loads((ROOT / "configs/bench.toml").read_text())["peer"]
            jobs = json.dumps({"scenes": peer["scenes"], "resolutions": peer["resolutions"]})
            runs: dict[str, list[dict]] = {name: [] for name in trees}
            for _ in range(args.rounds):
                for name, tree in trees.items():
                    runs[name].append(json.loads(_run(tree, TIMING, jobs)))
            medians = {name: {k: statistics.median(t for r in rs for t in r[k])
                              for k in rs[0]} for name, rs in runs.items()}
            for k, b in medians["before"].items():
                n = medians["now"][k]
                print(f"{k:32s} before {1e3 * b:8.1f} ms  now {1e3 * n:8.1f} ms  "
                      f"speed-up {b / n:.2f}")
            if args.images:
                import numpy as np

                files = {name: Path(tmp) / f"{name}.npz" for name in trees}
                for name, tree in trees.items():
                    _run(tree, IMAGES, str(files[name]))
                a, b = np.load(files["before"]), np.load(files["now"])
                differ = [k for k in a.files if not np.array_equal(a[k], b[k])]
                print(f"{len(a.files)} arrays compared, {len(differ)} not bit-identical")
                for k in differ[:20]:
                    print(f"   {k}: largest difference {np.abs(a[k] - b[k]).max():.3g}")
                colours = [k for k in differ if "-color" in k]
                if colours:
                    print(f"colour arrays differing: {len(colours)}, largest difference "
                          f"{max(np.abs(a[k] - b[k]).max() for k in colours):.3g}")
                print(f"depth and id arrays differing: {len(differ) - len(colours)}")
                for name, arrays in (("before", a), ("now", b)):
                    _print_form_agreement(name, arrays)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(old)], check=True, capture_output=True)


if __name__ == "__main__":
    main()
