"""Time per iteration of nvdiffrast's cube fit with clraster.torch, against the same fit
in PyTorch3D (the peer the issue names, where it is installed) and with the four
operations written in plain PyTorch: the benchmark report's section, or alone
`python -m clraster.bench.torch_fit [--size 256] [--steps 30]` (needs the [torch]
extra; PyTorch3D's wheels are built against one torch release: `pip install
torch==2.11.0 easypytorch3d==0.7.9.post1`, a CUDA build of torch that runs on the CPU).

PyTorch3D renders the fit the way its tutorials fit a mesh: `MeshRasterizer` and a
soft shader over vertex colours (`SoftGouraudShader` with white ambient light only, so
the colours are the interpolated vertex colours as in the other two), in two settings:
hard silhouettes (blur radius 0, one face a pixel: its cheapest) and the tutorials'
soft ones (sigma 1e-4, blur radius log(1 / 1e-4 - 1) sigma, 4 faces a pixel, enough for
every layer of a cube). The plain-PyTorch peer does without a rasterizer: the
visibility by every pixel centre against every triangle (perspective-correct edge
weights, nearest depth wins), the barycentrics and their screen derivatives from the
clip positions, interpolation and the silhouette antialiasing (Laine et al. 2020) of
clraster.torch's semantics, vectorized over the covered pixels and the pairs of
neighbours (this is what clraster.torch itself did before its OpenCL kernels). All run
with the same threads (torch.get_num_threads(), PoCL's).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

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
        rast, _ = _barycentrics(clip, tri.to(torch.int64), ids, size, size)
        rasts.append(torch.cat([rast, torch.where(ids >= 0, ids + 1, 0).to(rast.dtype)[..., None]],
                               -1))
    return torch.stack(rasts)


def _barycentrics(clip: torch.Tensor, faces: torch.Tensor, ids: torch.Tensor,
                  height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(H, W, 3) (u, v, z/w) and (H, W, 4) their screen derivatives, at the pixel
    centres of the covered pixels (rows bottom-up), from the clip positions: the
    perspective-correct weights are 2D-homogeneous, b_i ~ r_i . (x, y, 1) with r_i the
    rows of adj([v0 v1 v2]) over (x, y, w)."""
    dtype = clip.dtype if clip.dtype.is_floating_point else torch.float32
    covered = torch.nonzero(ids.reshape(-1) >= 0).reshape(-1)    # flat pixel indices
    if not covered.numel():
        return (torch.zeros((height, width, 3), dtype=dtype),
                torch.zeros((height, width, 4), dtype=dtype))
    rows, cols = covered // width, covered % width
    corners = _rows(clip, faces.index_select(0, ids.reshape(-1)[covered]))  # (N, 3, 4)
    v = corners[..., [0, 1, 3]]                                  # (x, y, w)
    r = torch.stack([torch.linalg.cross(v[:, 1], v[:, 2], dim=-1),
                     torch.linalg.cross(v[:, 2], v[:, 0], dim=-1),
                     torch.linalg.cross(v[:, 0], v[:, 1], dim=-1)], dim=1)  # (N, 3, 3)
    x = (cols.to(dtype) + 0.5) * (2.0 / width) - 1.0
    y = (rows.to(dtype) + 0.5) * (2.0 / height) - 1.0          # bottom-up rows: y up
    s = r[..., 0] * x[:, None] + r[..., 1] * y[:, None] + r[..., 2]   # (N, 3)
    total = s.sum(dim=1, keepdim=True)
    b = s / total
    point = (b[..., None] * corners).sum(dim=1)                 # the clip-space point
    zw = point[:, 2] / point[:, 3]
    # d b_i / d x = (r_ix - b_i sum_j r_jx) / S; per pixel: times 2 / W (2 / H for y)
    dbx = (r[..., 0] - b * r[..., 0].sum(dim=1, keepdim=True)) / total * (2.0 / width)
    dby = (r[..., 1] - b * r[..., 1].sum(dim=1, keepdim=True)) / total * (2.0 / height)
    rast = _scattered(torch.stack([b[:, 0], b[:, 1], zw], dim=1), covered, height * width)
    db = _scattered(torch.stack([dbx[:, 0], dby[:, 0], dbx[:, 1], dby[:, 1]], dim=1), covered,
                    height * width)
    return rast.view(height, width, 3), db.view(height, width, 4)


def _rows(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """table[index] for an integer index tensor of any shape, as one index_select: its
    gradient is an index_add, where advanced indexing's was a sorted index_put (most of
    a fitting step's time)."""
    return table.index_select(0, index.reshape(-1)).view(*index.shape, *table.shape[1:])


def _scattered(values: torch.Tensor, where: torch.Tensor, count: int) -> torch.Tensor:
    """(count, ...) zeros with values at the rows `where` (distinct), differentiably."""
    return values.new_zeros((count, *values.shape[1:])).index_copy(0, where, values)


def torch_interpolate(attr: torch.Tensor, rast: torch.Tensor, tri: torch.Tensor) -> torch.Tensor:
    """interpolate()'s image (B, H, W, A) of per-view attributes (B, V, A)."""
    b_count, height, width = rast.shape[:3]
    ids = rast[..., 3].detach().round().to(torch.int64).reshape(-1) - 1
    covered = torch.nonzero(ids >= 0).reshape(-1)
    corner = tri.to(torch.int64).index_select(0, ids[covered])
    batch = covered // (height * width)
    a = _rows(attr.reshape(-1, attr.shape[-1]), batch[:, None] * attr.shape[1] + corner)
    at = _rows(rast.reshape(-1, 4), covered)
    u, v = at[:, 0:1], at[:, 1:2]
    values = u * a[:, 0] + v * a[:, 1] + (1 - u - v) * a[:, 2]
    return _scattered(values, covered, len(ids)).view(b_count, height, width, -1)


def torch_antialias(color: torch.Tensor, rast: torch.Tensor, pos: torch.Tensor,
                    tri: torch.Tensor, topology: dr.Topology) -> torch.Tensor:
    """antialias() in PyTorch ops: each pair of neighbours that see different
    triangles, blended by where the front one's silhouette edge crosses between them."""
    tri = tri.to(torch.int64)
    height, width = color.shape[1:3]
    ids = rast[..., 3].detach().round().to(torch.int64) - 1
    depth = rast[..., 2].detach()
    n_channels = color.shape[-1]
    colors = color.reshape(-1, n_channels)                      # flat (b, y, x) rows
    clips = pos.reshape(-1, 4)                                  # flat (b, vertex) rows
    out = colors
    for down in (0, 1):
        a_ids = ids[:, :-1, :] if down else ids[:, :, :-1]
        b_ids = ids[:, 1:, :] if down else ids[:, :, 1:]
        bb, yy, xx = torch.nonzero(a_ids != b_ids, as_tuple=True)
        if not bb.numel():
            continue
        y1, x1 = yy + down, xx + 1 - down
        t0, t1 = ids[bb, yy, xx], ids[bb, y1, x1]
        front = torch.where((t1 < 0) | ((t0 >= 0) & (depth[bb, yy, xx] < depth[bb, y1, x1])),
                            t0, t1)
        ds = torch.where(front == t0, 1.0, -1.0).to(color.dtype)
        ox = torch.where(front == t0, xx, x1)  # the pixel the front triangle covers
        oy = torch.where(front == t0, yy, y1)
        corner = tri.index_select(0, front)                     # (N, 3)
        opposite = topology.opposite.index_select(0, front)
        opposite = torch.where(opposite >= 0, opposite, corner)  # none: always a silhouette
        rows = torch.arange(len(bb))[:, None]
        first_vertex = (bb * pos.shape[1])[:, None] if pos.ndim == 3 else 0
        v = _rows(clips, first_vertex + corner)                  # (N, 3, 4)
        o = _rows(clips, first_vertex + opposite)
        fx = (ox.to(color.dtype) + 0.5 - width / 2)[:, None]
        fy = (oy.to(color.dtype) + 0.5 - height / 2)[:, None]
        px, py = v[..., 0] / v[..., 3] * (width / 2) - fx, v[..., 1] / v[..., 3] * (height / 2) - fy
        qx, qy = o[..., 0] / o[..., 3] * (width / 2) - fx, o[..., 1] / o[..., 3] * (height / 2) - fy
        k1, k2 = [1, 2, 0], [2, 0, 1]
        area = (px[:, 1] - px[:, 0]) * (py[:, 2] - py[:, 0]) - \
            (px[:, 2] - px[:, 0]) * (py[:, 1] - py[:, 0])
        # the wing of edge k: the triangle with its own vertex k swapped for the one
        # across; the same winding as the triangle: the neighbour folds away, a silhouette
        wing = (px[:, k1] - qx) * (py[:, k2] - qy) - (px[:, k2] - qx) * (py[:, k1] - qy)
        silhouette = (wing > 0) == (area[:, None] > 0)
        if down:  # the segment runs along y: swap the axes
            px, py = py, px
        ex, ey = px[:, k2] - px[:, k1], py[:, k2] - py[:, k1]
        crosses = (py[:, k1] > 0) != (py[:, k2] > 0)
        # where edge k meets the segment's line, along it (from the front pixel)
        at = ds[:, None] * (px[:, k1] * ey - py[:, k1] * ex) / torch.where(crosses, ey, 1.0)
        at = torch.where(crosses, at, torch.full_like(at, -math.inf))
        k = torch.argmax(at.detach(), dim=1)
        chosen = at[rows[:, 0], k]
        steep = ey.abs()[rows[:, 0], k] >= ex.abs()[rows[:, 0], k]
        eps = 1.0 / 16  # no more than 1/16 pixel of error expected
        valid = silhouette[rows[:, 0], k] & steep & (chosen > -eps) & (chosen < 1 + eps)
        if not valid.any():
            continue
        crossing = chosen[valid].clamp(0.0, 1.0)
        alpha = ds[valid] * (0.5 - crossing)
        b, ya, xa, yb, xb = bb[valid], yy[valid], xx[valid], y1[valid], x1[valid]
        pixel_a, pixel_b = (b * height + ya) * width + xa, (b * height + yb) * width + xb
        change = alpha[:, None] * (_rows(colors, pixel_b) - _rows(colors, pixel_a))
        # the pixel the edge leaves less of its own surface takes the change
        out = out.index_add(0, torch.where(alpha > 0, pixel_a, pixel_b), change)
    return out.view(color.shape)



class Ops:
    """The three operations a fit calls."""

    def __init__(self, rasterize, interpolate, antialias) -> None:
        self.rasterize, self.interpolate, self.antialias = rasterize, interpolate, antialias


def clraster_ops() -> Ops:
    glctx = dr.RasterizeCLContext()
    return Ops(lambda pos, tri, size: dr.rasterize(glctx, pos, tri, (size, size))[0],
               lambda attr, rast, tri: dr.interpolate(attr, rast, tri)[0], dr.antialias)


PYTORCH_OPS = Ops(torch_rasterize, torch_interpolate, torch_antialias)

# An image of the cube: (positions (8, 3), colours (8, 3), eye) -> (1, H, W, 3).
Image = Callable[[torch.Tensor, torch.Tensor, tuple], torch.Tensor]


def ops_image(ops: Ops) -> Callable[[int, torch.Tensor], Image]:
    """nvdiffrast's cube render with `ops`: rasterize, interpolate, antialias."""
    def make(size: int, tri: torch.Tensor) -> Image:
        topology = dr.Topology(tri)

        def image(positions, colors, eye):
            view_proj = torch.tensor(cr.Camera(eye=eye, fov_y=40).view_proj((size, size)),
                                     dtype=torch.float32)
            clip = (torch.cat([positions, torch.ones(len(positions), 1)], 1) @ view_proj.T)[None]
            rast = ops.rasterize(clip, tri, size)
            return ops.antialias(ops.interpolate(colors[None], rast, tri), rast, clip, tri,
                                 topology)
        return image
    return make


def pytorch3d_image(soft: bool) -> Callable[[int, torch.Tensor], Image]:
    """The cube rendered by PyTorch3D (see the module's docstring for the settings)."""
    from pytorch3d import renderer as p3d
    from pytorch3d.structures import Meshes

    def make(size: int, tri: torch.Tensor) -> Image:
        sigma = 1e-4
        settings = p3d.RasterizationSettings(
            image_size=size, blur_radius=math.log(1 / 1e-4 - 1) * sigma if soft else 0.0,
            faces_per_pixel=4 if soft else 1)
        blend = p3d.BlendParams(sigma=sigma, gamma=1e-4, background_color=(0.0, 0.0, 0.0))
        lights = p3d.AmbientLights()
        faces = tri.to(torch.int64)

        def image(positions, colors, eye):
            rotation, translation = p3d.look_at_view_transform(eye=[eye])
            camera = p3d.FoVPerspectiveCameras(fov=40, R=rotation, T=translation)
            mesh = Meshes([positions], [faces], textures=p3d.TexturesVertex([colors]))
            render = p3d.MeshRenderer(
                p3d.MeshRasterizer(cameras=camera, raster_settings=settings),
                p3d.SoftGouraudShader(cameras=camera, lights=lights, blend_params=blend))
            return render(mesh)[..., :3]
        return image
    return make


def fit(make_image: Callable[[int, torch.Tensor], Image], size: int, steps: int) -> float:
    """Median seconds per step of the cube fit (two renders a step: target, guess)."""
    torch.manual_seed(1)
    cube = cr.meshes.cube_corners()
    truth = torch.tensor(cube.vertices, dtype=torch.float32)
    tri = torch.tensor(cube.faces, dtype=torch.int32)
    true_col = torch.rand(8, 3)
    image = make_image(size, tri)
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


def _pytorch3d_version() -> str | None:
    try:
        import pytorch3d
    except ImportError:
        return None
    return pytorch3d.__version__


def measure(settings: dict) -> dict:
    """The cube fit with clraster.torch and plain PyTorch, `rounds` times alternating
    (each round's median step), then PyTorch3D's two settings once each over
    `pytorch3d_steps` steps (seconds a step: one round says enough)."""
    size, steps = int(settings["size"]), int(settings["steps"])
    contenders = {"clraster.torch": ops_image(clraster_ops()),
                  "pure PyTorch": ops_image(PYTORCH_OPS)}
    rounds: dict[str, list[float]] = {name: [] for name in contenders}
    for _ in range(int(settings["rounds"])):
        for name, make_image in contenders.items():
            rounds[name].append(fit(make_image, size, steps))
    p3d_version = _pytorch3d_version()
    if p3d_version is not None:
        for soft, name in ((False, "PyTorch3D, hard silhouettes"),
                           (True, "PyTorch3D, soft (its tutorials')")):
            rounds[name] = [fit(pytorch3d_image(soft), size, int(settings["pytorch3d_steps"]))]
    return {"size": size, "steps": steps, "threads": torch.get_num_threads(),
            "torch": torch.__version__, "pytorch3d": p3d_version,
            "pytorch3d_steps": int(settings["pytorch3d_steps"]),
            "rows": [{"implementation": name, "median_ms": 1e3 * statistics.median(t),
                      "min_ms": 1e3 * min(t), "max_ms": 1e3 * max(t)}
                     for name, t in rounds.items()]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--pytorch3d-steps", type=int, default=5)
    args = parser.parse_args()
    section = measure({"size": args.size, "steps": args.steps, "rounds": 3,
                       "pytorch3d_steps": args.pytorch3d_steps})
    print(f"cube fit at {args.size}x{args.size}, {section['threads']} threads:")
    mine = section["rows"][0]["median_ms"]
    for row in section["rows"]:
        print(f"  {row['implementation']}: {row['median_ms']:.1f} ms a step "
              f"({row['median_ms'] / mine:.1f}x clraster.torch's)")
    if section["pytorch3d"] is None:
        print("  PyTorch3D: not installed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
