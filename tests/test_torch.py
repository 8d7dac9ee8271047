"""clraster.torch (nvdiffrast's operations): gradients against finite differences in
float64 (torch.autograd.gradcheck), the forward outputs against nvdiffrast's documented
conventions and clraster's oracle, errors, and a texture fitted through mip-mapped
lookups. Skipped without PyTorch (`pip install -e ".[torch]"`; CI installs it)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="PyTorch is the [torch] extra")
import clraster as cr  # noqa: E402
import clraster.torch as dr  # noqa: E402
from clraster import reference  # noqa: E402


@pytest.fixture(scope="module")
def glctx():
    return dr.RasterizeCLContext()


TRI = torch.tensor([[0, 1, 2]], dtype=torch.int32)


def triangle(dtype=torch.float64) -> torch.Tensor:
    return torch.tensor([[[-0.8, -0.8, 0.0, 1.0], [0.8, -0.6, 0.2, 1.2],
                          [0.1, 0.9, -0.1, 0.9]]], dtype=dtype, requires_grad=True)


def test_rasterize_follows_nvdiffrast_conventions(glctx):
    pos = triangle()
    rast, db = dr.rasterize(glctx, pos, TRI, (16, 16))
    assert rast.shape == (1, 16, 16, 4) and db.shape == (1, 16, 16, 4)
    covered = rast[0, ..., 3] > 0
    assert covered.sum() > 60 and set(rast[0, ..., 3].unique().tolist()) == {0.0, 1.0}
    # rows bottom-up: vertex 2 (y = 0.9, the top) is weighted most in the last rows
    u, v = rast[0, ..., 0], rast[0, ..., 1]
    w2 = (1 - u - v)[covered]
    rows = torch.nonzero(covered)[:, 0]
    assert w2[rows == rows.max()].mean() > w2[rows == rows.min()].mean()
    # the ids and the weights of clraster's oracle, rows flipped
    clip = pos[0].detach().numpy()
    ref = reference.rasterize(clip, TRI.numpy(), (16, 16))
    ids = ref.tri_id[::-1]
    assert np.array_equal(ids >= 0, covered.numpy())
    bary = ref.bary[::-1]
    # the oracle's weights are at snapped positions (1/256 pixel): ~1e-3 apart at most
    assert np.abs(u.detach().numpy()[ids >= 0] - (1 - bary[..., 0] - bary[..., 1])[ids >= 0]
                  ).max() < 2e-3
    # z/w of the clip-space point
    point = (u[..., None] * pos[0, 0] + v[..., None] * pos[0, 1]
             + (1 - u - v)[..., None] * pos[0, 2])
    assert torch.allclose(rast[0, ..., 2][covered], (point[..., 2] / point[..., 3])[covered])


def test_gradients_against_finite_differences(glctx):
    pos = triangle()
    for output in (0, 1):  # (u, v, z/w), then rast_db
        assert torch.autograd.gradcheck(
            lambda p, k=output: dr.rasterize(glctx, p, TRI, (12, 12))[k][..., :3 + k],
            (pos,), eps=1e-6, atol=1e-5)
    rast, db = dr.rasterize(glctx, pos, TRI, (12, 12))
    attr = torch.rand(1, 3, 2, dtype=torch.float64, requires_grad=True)
    r = rast.detach().clone().requires_grad_(True)
    d = db.detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(
        lambda a, r, d: dr.interpolate(a, r, TRI, d, diff_attrs="all"), (attr, r, d))
    tex = torch.rand(1, 8, 8, 3, dtype=torch.float64, requires_grad=True)
    uv = (torch.rand(1, 4, 4, 2, dtype=torch.float64) * 1.4 - 0.2).requires_grad_(True)
    uv_da = (torch.rand(1, 4, 4, 4, dtype=torch.float64) * 0.3).requires_grad_(True)
    for mode in ("linear", "linear-mipmap-nearest", "linear-mipmap-linear"):
        for boundary in dr.BOUNDARY_MODES:
            assert torch.autograd.gradcheck(
                lambda t, u, da, m=mode, b=boundary: dr.texture(
                    t, u, da, filter_mode=m, boundary_mode=b), (tex, uv, uv_da),
                eps=1e-6, atol=1e-4), (mode, boundary)


def test_gradients_reach_the_vertices_through_the_whole_chain(glctx):
    """A loss on a textured image moves the vertices: rasterize -> interpolate ->
    texture, each differentiable."""
    pos = triangle(torch.float32)
    rast, db = dr.rasterize(glctx, pos, TRI, (32, 32))
    uv_attr = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]]])
    uv, uv_da = dr.interpolate(uv_attr, rast, TRI, db, diff_attrs="all")
    tex = torch.rand(1, 16, 16, 3, requires_grad=True)
    image = dr.texture(tex, uv, uv_da)
    image.sum().backward()
    assert pos.grad is not None and pos.grad.abs().sum() > 0
    assert tex.grad is not None and (tex.grad != 0).sum() > 10


def test_texture_lookups_are_nvdiffrasts():
    tex = torch.arange(16, dtype=torch.float64).reshape(1, 4, 4, 1)
    centre = torch.tensor([[[[0.625, 0.375]]]], dtype=torch.float64)  # texel (row 1, col 2)
    assert dr.texture(tex, centre).item() == 6.0
    corner = torch.tensor([[[[0.0, 0.0]]]], dtype=torch.float64)  # wraps: 4 texels' mean
    assert dr.texture(tex, corner).item() == pytest.approx((0 + 3 + 12 + 15) / 4)
    assert dr.texture(tex, corner, boundary_mode="clamp").item() == 0.0
    assert dr.texture(tex, corner, boundary_mode="zero").item() == 0.0 / 4
    far = torch.full((1, 1, 1, 4), 100.0, dtype=torch.float64)  # footprint past the top
    assert dr.texture(tex, centre, far, filter_mode="linear-mipmap-linear").item() == \
        pytest.approx(tex.mean().item())
    assert dr.texture(tex, centre, far, filter_mode="linear-mipmap-linear",
                      max_mip_level=0).item() == 6.0


def test_range_mode_and_errors(glctx):
    pos = torch.tensor([[-0.9, -0.9, 0, 1], [0.9, -0.9, 0, 1], [0, 0.9, 0, 1],
                        [-0.5, -0.5, 0.5, 1], [0.5, -0.5, 0.5, 1], [0, 0.5, 0.5, 1]],
                       dtype=torch.float32)
    tri = torch.tensor([[0, 1, 2], [3, 4, 5]], dtype=torch.int32)
    rast, _ = dr.rasterize(glctx, pos, tri, (8, 8), ranges=torch.tensor([[0, 1], [1, 1]]))
    assert set(rast[0, ..., 3].unique().tolist()) == {0.0, 1.0}
    assert set(rast[1, ..., 3].unique().tolist()) == {0.0, 2.0}  # ids stay global
    with pytest.raises(ValueError, match="need `ranges`"):
        dr.rasterize(glctx, pos, tri, (8, 8))
    with pytest.raises(ValueError, match="ranges: .* lies outside"):
        dr.rasterize(glctx, pos, tri, (8, 8), ranges=torch.tensor([[1, 2]]))
    with pytest.raises(ValueError, match=r"tri: indices must lie in \[0, 6\)"):
        dr.rasterize(glctx, pos, tri + 1, (8, 8), ranges=torch.tensor([[0, 1]]))
    with pytest.raises(ValueError, match="cube maps are not supported"):
        dr.texture(torch.zeros(1, 4, 4, 1), torch.zeros(1, 1, 1, 2), boundary_mode="cube")
    with pytest.raises(ValueError, match="powers of two"):
        dr.texture(torch.zeros(1, 6, 4, 1), torch.zeros(1, 1, 1, 2),
                   torch.zeros(1, 1, 1, 4), filter_mode="linear-mipmap-linear")
    with pytest.raises(ValueError, match="diff_attrs: the derivatives need rast_db"):
        dr.interpolate(torch.zeros(6, 1), rast, tri, diff_attrs="all")


def test_a_texture_is_fitted_through_mip_mapped_lookups(glctx):
    """nvdiffrast's texture-fitting sample at a small size: images of a textured sphere
    from several views, a texture fitted to them from grey by Adam through
    linear-mipmap-linear lookups. The loss falls more than 100x."""
    torch.manual_seed(0)
    sphere = cr.meshes.uv_sphere(1.0, 32, 16)
    tri = torch.tensor(sphere.faces, dtype=torch.int32)
    uv_attr = torch.tensor(sphere.uv, dtype=torch.float32)
    target_tex = torch.tensor(cr.textures.checkerboard(32, 4), dtype=torch.float32)[None]
    views = []
    for camera in cr.Camera(eye=(0.0, 0.8, 3.0)).orbit(4):
        m = torch.tensor(camera.view_proj((48, 48)), dtype=torch.float32)
        clip = torch.cat([torch.tensor(sphere.vertices, dtype=torch.float32),
                          torch.ones(len(sphere.vertices), 1)], dim=1) @ m.T
        rast, db = dr.rasterize(glctx, clip[None], tri, (48, 48))
        uv, uv_da = dr.interpolate(uv_attr, rast, tri, db, diff_attrs="all")
        mask = (rast[..., 3:] > 0).float()
        views.append((uv, uv_da, mask, dr.texture(target_tex, uv, uv_da) * mask))
    tex = torch.full((1, 32, 32, 3), 0.5, requires_grad=True)
    optimizer = torch.optim.Adam([tex], lr=0.05)

    def loss() -> torch.Tensor:
        return sum(((dr.texture(tex, uv, uv_da) * mask - target) ** 2).mean()
                   for uv, uv_da, mask, target in views)
    first = loss().item()
    for _ in range(150):
        optimizer.zero_grad()
        value = loss()
        value.backward()
        optimizer.step()
    assert loss().item() < first / 100, (first, loss().item())


def test_antialias_gradients_and_blend(glctx):
    pos = torch.tensor([[[-0.7, -0.6, 0.1, 1.0], [0.6, -0.7, 0.2, 1.1],
                         [0.05, 0.75, -0.1, 0.95]]], dtype=torch.float64, requires_grad=True)
    rast, _ = dr.rasterize(glctx, pos, TRI, (16, 16))
    color = torch.rand(1, 16, 16, 3, dtype=torch.float64, requires_grad=True)
    topology = dr.Topology(TRI)
    out = dr.antialias(color, rast, pos, TRI, topology)
    assert 10 < (out != color).any(-1).sum() < 60  # the silhouette's pixels only
    assert torch.autograd.gradcheck(
        lambda c, p: dr.antialias(c, rast.detach(), p, TRI, topology), (color, pos),
        eps=1e-6, atol=1e-5)


def test_antialias_blends_by_where_the_edge_crosses(glctx):
    """A vertical edge at x = 4.3 pixels in an 8x4 image: the covered pixel 3 (centre
    3.5) and the empty pixel 4 (4.5) see it cross 0.8 of the way from 3's centre: pixel 4
    takes 0.3 of pixel 3's colour (0.8 - 0.5), pixel 3 stays."""
    x = 4.3 / 4 - 1  # NDC of 4.3 pixels of 8
    pos = torch.tensor([[[-1.0, -3.0, 0, 1], [x, -3.0, 0, 1], [x, 3.0, 0, 1],
                         [-1.0, 3.0, 0, 1]]], dtype=torch.float64)
    tri = torch.tensor([[0, 1, 2], [0, 2, 3]], dtype=torch.int32)
    rast, _ = dr.rasterize(glctx, pos, tri, (4, 8))
    color = (rast[..., 3:] > 0).to(torch.float64).expand(-1, -1, -1, 3).contiguous()
    out = dr.antialias(color, rast, pos, tri)
    f64 = torch.float64
    assert torch.allclose(out[0, :, 3], torch.ones(4, 3, dtype=f64))
    assert torch.allclose(out[0, :, 4], torch.full((4, 3), 0.3, dtype=f64), atol=1e-6)
    assert torch.equal(out[0, :, 5:], torch.zeros(4, 3, 3, dtype=f64))
    # an edge shared by two front-facing triangles is no silhouette: nothing blends
    assert torch.equal(out[0, :, :3], color[0, :, :3])


def test_a_cube_is_fitted_with_moving_silhouettes(glctx):
    """nvdiffrast's cube sample at 64x64: vertex positions (perturbed) and colours
    (random) fitted to images of the true cube from random views, through interpolate
    and antialias: only the antialias gradients move the silhouettes."""
    torch.manual_seed(1)
    cube = cr.meshes.cube_corners()
    true_pos = torch.tensor(cube.vertices, dtype=torch.float32)
    tri = torch.tensor(cube.faces, dtype=torch.int32)
    true_col = torch.rand(8, 3)
    view_proj = torch.tensor(cr.Camera(eye=(0.0, 0.0, 3.0), fov_y=40).view_proj((64, 64)),
                             dtype=torch.float32)
    topology = dr.Topology(tri)

    def rotation() -> torch.Tensor:
        q = torch.randn(4)
        a, b, c, d = q / q.norm()
        return torch.stack([
            torch.stack([a*a + b*b - c*c - d*d, 2*(b*c - a*d), 2*(b*d + a*c)]),
            torch.stack([2*(b*c + a*d), a*a - b*b + c*c - d*d, 2*(c*d - a*b)]),
            torch.stack([2*(b*d - a*c), 2*(c*d + a*b), a*a - b*b - c*c + d*d])])

    def image(positions, colors, rot):
        clip = torch.cat([positions @ rot.T, torch.ones(8, 1)], 1) @ view_proj.T
        rast, _ = dr.rasterize(glctx, clip[None], tri, (64, 64))
        shaded, _ = dr.interpolate(colors[None], rast, tri)
        return dr.antialias(shaded, rast, clip[None], tri, topology)

    held_out = [rotation() for _ in range(8)]

    def loss_now(pos, col):
        with torch.no_grad():
            return sum(((image(pos, col, r) - image(true_pos, true_col, r)) ** 2).mean()
                       for r in held_out).item() / len(held_out)
    pos = (true_pos + 0.15 * torch.randn(8, 3)).requires_grad_(True)
    col = torch.rand(8, 3).requires_grad_(True)
    first = loss_now(pos, col)
    optimizer = torch.optim.Adam([pos, col], lr=0.01)
    for _ in range(400):
        r = rotation()
        loss = ((image(pos, col, r) - image(true_pos, true_col, r)) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert loss_now(pos, col) < first / 100
    # perturbed by 0.15 (a side is 1); fitted within 0.05 at every corner
    assert (pos - true_pos).norm(dim=1).max() < 0.05


def test_the_kernels_agree_in_float32_and_float64(glctx):
    """clraster.diff's kernels are one source for both precisions (REAL): the float32
    results within float32 rounding of the float64 ones."""
    pos = triangle().detach()
    results = []
    for dtype in (torch.float32, torch.float64):
        rast, db = dr.rasterize(glctx, pos.to(dtype), TRI, (16, 16))
        attr = torch.tensor([[[0.0, 1.0], [1.0, 0.5], [0.25, 2.0]]], dtype=dtype)
        out, out_da = dr.interpolate(attr, rast, TRI, db, diff_attrs="all")
        color = torch.linspace(0, 1, 16 * 16 * 3, dtype=dtype).reshape(1, 16, 16, 3)
        results.append([rast, db, out, out_da, dr.antialias(color, rast, pos.to(dtype), TRI)])
    for single, double in zip(*results):
        # values of order 1 (db: a few per pixel), each through a few dozen float32 ops
        assert torch.allclose(single.to(torch.float64), double, atol=1e-5, rtol=1e-5)


def test_antialias_boost_scales_only_the_position_gradient(glctx):
    pos = triangle()
    rast, _ = dr.rasterize(glctx, pos, TRI, (16, 16))
    color = torch.rand(1, 16, 16, 3, dtype=torch.float64, requires_grad=True)
    grads = []
    for boost in (1.0, 2.5):
        out = dr.antialias(color, rast.detach(), pos, TRI, pos_gradient_boost=boost)
        grads.append(torch.autograd.grad(out.sum(), (color, pos)))
    assert torch.equal(grads[0][0], grads[1][0])
    assert grads[0][1].abs().sum() > 0
    assert torch.allclose(grads[1][1], 2.5 * grads[0][1])


def test_ids_beyond_tri_are_refused(glctx):
    rast, _ = dr.rasterize(glctx, triangle(), TRI, (8, 8))
    none = torch.zeros((0, 3), dtype=torch.int32)
    with pytest.raises(ValueError, match="rast: triangle ids up to 1 for the 0 triangles"):
        dr.interpolate(torch.zeros(3, 1, dtype=torch.float64), rast, none)
    with pytest.raises(ValueError, match="rast: triangle ids up to 1 for the 0 triangles"):
        dr.antialias(torch.zeros(1, 8, 8, 3, dtype=torch.float64), rast, triangle(), none)
