"""Large inputs: a 10M-vertex OBJ parsed, its first frame, and the T-junction scan.

    python bench/large_inputs.py [--vertices 10000000] [--out bench/results/large_inputs.md]

Each measurement runs in a process of its own, so its peak memory (the process's
maximum resident set) is its own. The OBJ is a height field of `--vertices` vertices
and twice as many faces ("v x y z" with six decimals, "f a b c"; 788 MB at 10M), made
once into the temp folder. Compared: clraster's reader (scene/obj.py) and trimesh's
(what load_mesh used before: trimesh.load(process=False), then from_trimesh); the
T-junction scan against the brute-force scan it replaced (every boundary edge against
every boundary vertex), on meshes with UV seams (their boundary edges are many).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def write_height_field(path: Path, vertices: int) -> None:
    """A side x side grid of vertices z = f(x, y), two triangles per cell, written in
    slabs of rows (bounded memory)."""
    side = int(np.sqrt(vertices))
    with path.open("w") as out:
        out.write(f"# height field, {side * side} vertices\n")
        for r0 in range(0, side, 256):
            rows = np.arange(r0, min(r0 + 256, side))
            y, x = np.meshgrid(rows / side, np.arange(side) / side, indexing="ij")
            z = 0.05 * np.sin(12 * x) * np.cos(9 * y)
            np.savetxt(out, np.column_stack([x.ravel(), y.ravel(), z.ravel()]),
                       fmt="v %.6f %.6f %.6f")
        for r0 in range(0, side - 1, 256):
            rows = np.arange(r0, min(r0 + 256, side - 1))
            c = (rows[:, None] * side + np.arange(side - 1)[None, :]).ravel() + 1
            quads = np.column_stack([c, c + 1, c + side + 1, c, c + side + 1, c + side])
            np.savetxt(out, quads.reshape(-1, 3), fmt="f %d %d %d")


def measured(code: str) -> dict:
    """Run `code` (which sets `result`, a dict) in a fresh Python; its result and the
    process's peak resident memory in GB."""
    program = textwrap.dedent(code) + textwrap.dedent("""
        import json, resource
        result["peak_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        print(json.dumps(result))
    """)
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                          cwd=ROOT, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


PARSE = """
    import time
    from pathlib import Path
    import trimesh
    from clraster.scene.meshes import from_trimesh
    from clraster.scene.obj import read_obj
    start = time.perf_counter()
    {load}
    result = {{"seconds": time.perf_counter() - start, "vertices": len(mesh.vertices),
              "faces": len(mesh.faces)}}
"""
CLRASTER_PARSE = "mesh = read_obj(Path({path!r}))"
TRIMESH_PARSE = "mesh = from_trimesh(trimesh.load({path!r}, process=False), Path({path!r}))"
FIRST_FRAME = """
    import time
    import clraster as cr
    ctx = cr.Context()
    start = time.perf_counter()
    scene = cr.Scene((cr.Mesh(cr.load_mesh({path!r})),),
                     camera=cr.Camera(eye=(0.5, -0.6, 0.9), target=(0.5, 0.5, 0.0)))
    frame = cr.render(ctx, scene, resolution=(1080, 1920))
    first = time.perf_counter() - start
    start = time.perf_counter()
    cr.render(ctx, scene, resolution=(1080, 1920))
    result = {{"seconds": first, "next_frame_seconds": time.perf_counter() - start,
              "covered": int((frame.tri_id >= 0).sum())}}
"""
T_JUNCTIONS = """
    import time
    import numpy as np
    import clraster as cr
    from clraster.scene.normals import find_t_junctions
    mesh = cr.meshes.uv_sphere(1.0, {segments}, {rings})
    # every face its own vertices as well: UV-seam copies everywhere
    v = mesh.vertices[mesh.faces].reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    start = time.perf_counter()
    found = {scan}(v, f)
    result = {{"seconds": time.perf_counter() - start, "faces": len(f),
              "found": len(found)}}
"""
BRUTE_FORCE = '''
def brute_force(vertices, faces, tolerance=1e-9):
    """The scan before issue 24: every boundary edge against every boundary vertex."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1]
    candidates = np.unique(boundary)
    found = 0
    for start in range(0, len(boundary), 256):
        e = boundary[start:start + 256]
        a, b = vertices[e[:, 0]], vertices[e[:, 1]]
        p = vertices[candidates]
        ab = b - a
        length2 = (ab * ab).sum(axis=1)
        t = ((p[None] - a[:, None]) @ ab[:, :, None])[..., 0] / np.maximum(
            length2, 1e-300)[:, None]
        closest = a[:, None] + t[..., None] * ab[:, None]
        dist2 = ((p[None] - closest) ** 2).sum(axis=2)
        found += ((t > 1e-9) & (t < 1 - 1e-9) & (dist2 <= tolerance**2 * length2[:, None])
                  ).sum()
    return range(found)
'''


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=10_000_000)
    parser.add_argument("--out", type=Path, default=ROOT / "bench/results/large_inputs.md")
    parser.add_argument("--skip-trimesh", action="store_true",
                        help="do not time trimesh's reader (minutes at 10M vertices)")
    args = parser.parse_args()
    obj = Path(tempfile.gettempdir()) / f"clraster-height-field-{args.vertices}.obj"
    if not obj.is_file():
        print(f"writing {obj} ...", flush=True)
        write_height_field(obj, args.vertices)
    size_mb = obj.stat().st_size / 1e6
    rows = []
    for name, load in (("clraster (scene/obj.py)", CLRASTER_PARSE),
                       ("trimesh, then from_trimesh (before)", TRIMESH_PARSE)):
        if "trimesh" in name and args.skip_trimesh:
            continue
        print(f"parse: {name} ...", flush=True)
        r = measured(PARSE.format(load=load.format(path=str(obj))))
        rows.append(f"| parse: {name} | {r['seconds']:.1f} | {r['peak_gb']:.2f} | "
                    f"{r['vertices']:,} vertices, {r['faces']:,} faces |")
    print("first frame ...", flush=True)
    r = measured(FIRST_FRAME.format(path=str(obj)))
    rows.append(f"| load_mesh, then the first frame at 1920x1080 | {r['seconds']:.1f} | "
                f"{r['peak_gb']:.2f} | next frame {r['next_frame_seconds']:.2f} s, "
                f"{r['covered']:,} pixels covered |")
    for segments, rings in ((88, 88), (1024, 512)):
        for scan, label in (("find_t_junctions", "grid (now)"), ("brute_force", "before")):
            faces = 2 * segments * (rings - 1)
            if scan == "brute_force" and faces > 20_000:
                continue  # hours
            print(f"T-junctions: {faces} faces, {label} ...", flush=True)
            code = (BRUTE_FORCE if scan == "brute_force" else "") + textwrap.dedent(
                T_JUNCTIONS.format(segments=segments, rings=rings, scan=scan))
            r = measured(code)
            rows.append(f"| T-junction scan, {label}: a sphere of {r['faces']:,} faces, "
                        f"each its own vertices | {r['seconds']:.2f} | {r['peak_gb']:.2f} | "
                        f"{r['found']} found |")
    text = "\n".join([
        "# Large inputs", "",
        f"`python bench/large_inputs.py --vertices {args.vertices}`: the OBJ is a height "
        f"field of {args.vertices:,} vertices and about twice as many faces "
        f"({size_mb:.0f} MB). Each row runs in a process of its own; peak is that "
        "process's maximum resident memory.", "",
        "| what | seconds | peak GB | notes |", "|---|---:|---:|---|", *rows, ""])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
