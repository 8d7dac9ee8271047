"""Time per iteration of nvdiffrast's cube fit with clraster.torch, against the same fit
with a pure-PyTorch rasterizer: `python bench/torch_fit.py [--size 256] [--steps 30]`.

PyTorch3D, the peer the issue names, is not installable here (its PyPI release is a
source package that needs building against this torch); the peer is therefore the
same four operations with the visibility decided in PyTorch too: every pixel centre
against every triangle (perspective-correct edge weights, nearest depth wins), as a
plain PyTorch renderer would do it. interpolate, antialias and the differentiable
barycentrics are the same code in both, so the ratio is that of the rasterization.
Both run with the same threads (torch.get_num_threads(), PoCL's).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

import clraster as cr
import clraster.torch as dr


def torch_visibility(clip: torch.Tensor, tri: torch.Tensor, height: int, width: int
                     ) -> torch.Tensor:
    """(H, W) int64 triangle id at each pixel centre (rows bottom-up), -1 where none:
    every pixel against every triangle in PyTorch."""
    with torch.no_grad():
        v = clip[tri.to(torch.int64)][..., [0, 1, 3]]           # (T, 3, 3) (x, y, w)
        r = torch.stack([torch.linalg.cross(v[:, 1], v[:, 2], dim=-1),
                         torch.linalg.cross(v[:, 2], v[:, 0], dim=-1),
                         torch.linalg.cross(v[:, 0], v[:, 1], dim=-1)], dim=1)
        ys, xs = torch.meshgrid((torch.arange(height) + 0.5) * (2 / height) - 1,
                                (torch.arange(width) + 0.5) * (2 / width) - 1, indexing="ij")
        q = torch.stack([xs, ys, torch.ones_like(xs)], -1).reshape(-1, 1, 1, 3)
        s = (r[None] * q).sum(-1)                                # (P, T, 3)
        total = s.sum(-1, keepdim=True)
        inside = ((s * torch.sign(total)) >= 0).all(-1) & (total[..., 0] != 0)
        b = s / total
        z = (b * clip[tri.to(torch.int64)][None, :, :, 2]).sum(-1)
        w = (b * clip[tri.to(torch.int64)][None, :, :, 3]).sum(-1)
        depth = torch.where(inside & (w > 0), z / w, torch.inf)
        best = depth.argmin(-1)
        seen = torch.isfinite(depth.min(-1).values)
        return torch.where(seen, best, -1).reshape(height, width)


def torch_rasterize(pos: torch.Tensor, tri: torch.Tensor, size: int) -> torch.Tensor:
    """rasterize()'s rast, the visibility from torch_visibility."""
    rasts = []
    for clip in pos:
        ids = torch_visibility(clip, tri, size, size)
        rast, _ = dr._barycentrics(clip, tri.to(torch.int64), ids, size, size)
        rasts.append(torch.cat([rast, torch.where(ids >= 0, ids + 1, 0).to(rast.dtype)[..., None]],
                               -1))
    return torch.stack(rasts)


def fit(rasterize, size: int, steps: int) -> float:
    """Median seconds per step of the cube fit (two renders a step: target, guess)."""
    torch.manual_seed(1)
    cube = cr.meshes.cube_corners()
    truth = torch.tensor(cube.vertices, dtype=torch.float32)
    tri = torch.tensor(cube.faces, dtype=torch.int32)
    true_col = torch.rand(8, 3)
    topology = dr.Topology(tri)

    def image(positions, colors, eye):
        view_proj = torch.tensor(cr.Camera(eye=eye, fov_y=40).view_proj((size, size)),
                                 dtype=torch.float32)
        clip = (torch.cat([positions, torch.ones(8, 1)], 1) @ view_proj.T)[None]
        rast = rasterize(clip, tri, size)
        shaded, _ = dr.interpolate(colors[None], rast, tri)
        return dr.antialias(shaded, rast, clip, tri, topology)

    pos = (truth + 0.15 * torch.randn(8, 3)).requires_grad_(True)
    col = torch.rand(8, 3).requires_grad_(True)
    optimizer = torch.optim.Adam([pos, col], lr=0.01)
    times = []
    for _ in range(steps + 2):
        eye = torch.randn(3)
        eye = tuple((3.0 * eye / eye.norm()).tolist())
        start = time.perf_counter()
        loss = ((image(pos, col, eye) - image(truth, true_col, eye)) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        times.append(time.perf_counter() - start)
    return statistics.median(times[2:])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--steps", type=int, default=30)
    args = parser.parse_args()
    glctx = dr.RasterizeCLContext()
    ours = lambda pos, tri, size: dr.rasterize(glctx, pos, tri, (size, size))[0]  # noqa: E731
    rounds = {"clraster.torch": [], "pure PyTorch": []}
    for _ in range(3):  # the two alternating, medians of the rounds
        rounds["clraster.torch"].append(fit(ours, args.size, args.steps))
        rounds["pure PyTorch"].append(fit(torch_rasterize, args.size, args.steps))
    mine, peer = (statistics.median(rounds[k]) for k in rounds)
    print(f"cube fit at {args.size}x{args.size}, {torch.get_num_threads()} threads: "
          f"clraster.torch {1e3 * mine:.1f} ms a step, pure PyTorch {1e3 * peer:.1f} ms "
          f"({peer / mine:.2f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
