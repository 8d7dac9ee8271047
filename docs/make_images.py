"""Regenerate the README's pictures: python docs/make_images.py (from the repo root)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib
import numpy as np
import OpenImageIO as oiio

import clraster as cr
from clraster import reference
from clraster.modes import FILTERS, RAYS, SURFACES

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # after the headless back-end is chosen

OUT = Path(__file__).parent / "images"


def save_grid(name: str, panels: list[list[np.ndarray]], row_names: list[str],
              titles: list[list[str]]) -> None:
    """Panels (linear premultiplied RGBA) on white, one image pixel per panel pixel, with
    the row names on the left and each panel's title above it (blank titles take no
    room), so the picture names its own rows and columns."""
    h, w = panels[0][0].shape[:2]
    left = 1.1 if any(row_names) else 0.05  # inches for the row names
    title = 0.3  # inches above each row that has titles
    tops = np.cumsum([0.0] + [title if any(t) else 0.05 for t in titles]) \
        + np.arange(len(panels) + 1) * h / 100
    margin = 0.05  # inches right and below, so the last frame lines are not cut
    fig = plt.figure(figsize=(left + len(panels[0]) * w / 100 + margin, tops[-1] + margin),
                     dpi=100)
    for r, row in enumerate(panels):
        for c, panel in enumerate(row):
            ax = fig.add_axes((
                (left + c * w / 100) / fig.get_figwidth(),
                1 - tops[r + 1] / fig.get_figheight(),
                w / 100 / fig.get_figwidth(), h / 100 / fig.get_figheight()))
            ax.imshow(as_srgb(panel), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(titles[r][c], fontsize=9)
            if c == 0:
                ax.set_ylabel(row_names[r], fontsize=9)
    fig.savefig(OUT / name, dpi=100)
    plt.close(fig)


def as_srgb(image: np.ndarray) -> np.ndarray:
    """Premultiplied linear RGBA over white, as 8-bit sRGB (OpenImageIO's conversion)."""
    rgb = image[..., :3] + (1.0 - image[..., 3:4])
    srgb = oiio.ImageBufAlgo.colorconvert(oiio.ImageBuf(np.ascontiguousarray(rgb)),
                                          "linear", "sRGB")
    return np.clip(srgb.get_pixels(oiio.FLOAT), 0, 1)


def shading_grid(ctx: cr.Context) -> None:
    """Each example scene (rows) in flat, Gouraud and Phong shading (columns)."""
    names = ("spot", "teapot", "bunny", "highlight")
    shadings = ("flat", "gouraud", "phong")
    panels = [[cr.render(ctx, cr.load_scene(f"configs/scenes/{name}.toml"),
                         resolution=(180, 320), shading=s, spp=16).color for s in shadings]
              for name in names]
    save_grid("shading.png", panels, list(names),
              [[f"{s} (16 spp)" for s in shadings]] + [[""] * 3] * (len(names) - 1))


def mapping_grid(ctx: cr.Context) -> None:
    """The teapot under all sixteen two-part mappings: rows are the intermediate
    surfaces (S-mapping), columns the rays (O-mapping)."""
    base = cr.load_scene("configs/scenes/teapot_two_part.toml")
    mesh = base.meshes[0]
    panels = []
    for surface in SURFACES:
        row = []
        for ray in RAYS:
            mapping = cr.Mapping(surface=surface, ray=ray, center=(0.2, 1.5, 0.0),
                                 radius=3.0, height=3.5, size=(7.0, 3.5, 4.5))
            material = dataclasses.replace(mesh.material, mapping=mapping)
            scene = dataclasses.replace(base, meshes=(dataclasses.replace(
                mesh, material=material),))
            row.append(cr.render(ctx, scene, resolution=(150, 200), spp=4).color)
        panels.append(row)
    save_grid("mappings.png", panels, [f"S: {s}" for s in SURFACES],
              [[f"O: {r}" for r in RAYS]] + [[""] * len(RAYS)] * (len(SURFACES) - 1))


def filter_strip(ctx: cr.Context) -> None:
    """The grazing checkerboard with each texture filter, anisotropic filtering with at
    most 4 probes, and the 64-spp reference."""
    scene = cr.load_scene("configs/scenes/grazing_plane.toml")
    res = (270, 320)
    panels = [cr.render(ctx, scene, resolution=res, filter=f).color
              for f in FILTERS]
    mesh = scene.meshes[0]
    aniso4 = dataclasses.replace(scene, meshes=(dataclasses.replace(
        mesh, material=dataclasses.replace(mesh.material, max_aniso=4.0)),))
    panels.append(cr.render(ctx, aniso4, resolution=res, filter="aniso").color)
    panels.append(reference.render(scene, resolution=res, spp=64).color)
    panels = [p[80:200] for p in panels]  # the band towards the horizon
    names = [*FILTERS[:-1], "aniso (16 probes)", "aniso (4 probes)", "reference (64 spp)"]
    save_grid("filters.png", [panels[:4], panels[4:]], ["", ""], [names[:4], names[4:]])



def textured_scenes(ctx: cr.Context) -> None:
    panels = [cr.render(ctx, cr.load_scene(f"configs/scenes/{name}.toml"),
                        resolution=(270, 480), spp=16).color
              for name in ("spot_textured", "mapped_shapes", "fence")]
    save_grid("textured.png", [panels], [""], [["spot, its own texture",
                                                 "cylindrical, spherical, box mappings",
                                                 "a cut-out fence (alpha mask)"]])


def normal_mapped(ctx: cr.Context) -> None:
    scene = cr.load_scene("configs/scenes/normal_mapped.toml")
    flat = dataclasses.replace(scene, meshes=tuple(dataclasses.replace(
        m, material=dataclasses.replace(m.material, normal_texture=None))
        for m in scene.meshes))
    panels = [cr.render(ctx, s, resolution=(270, 480), spp=16).color for s in (flat, scene)]
    save_grid("normal_mapped.png", [panels], [""], [["without the normal maps",
                                                      "with them (both: the emissive checker)"]])


def fitted_cube() -> None:
    """tests/test_torch.py's cube fit, drawn: the truth, the start, the fit, from a view
    the fit never saw (needs the [torch] extra)."""
    import torch

    import clraster.torch as dr

    torch.manual_seed(1)
    glctx = dr.RasterizeCLContext()
    cube = cr.meshes.cube_corners()
    truth = torch.tensor(cube.vertices, dtype=torch.float32)
    tri = torch.tensor(cube.faces, dtype=torch.int32)
    true_col = torch.rand(8, 3)
    topology = dr.Topology(tri)

    def image(positions, colors, eye, size):
        view_proj = torch.tensor(cr.Camera(eye=eye, fov_y=40).view_proj((size, size)),
                                 dtype=torch.float32)
        clip = torch.cat([positions, torch.ones(8, 1)], 1) @ view_proj.T
        rast, _ = dr.rasterize(glctx, clip[None], tri, (size, size))
        shaded, _ = dr.interpolate(colors[None], rast, tri)
        return dr.antialias(shaded, rast, clip[None], tri, topology)[0]

    pos = (truth + 0.15 * torch.randn(8, 3)).requires_grad_(True)
    col = torch.rand(8, 3).requires_grad_(True)
    start = image(pos.detach(), col.detach(), (1.8, 1.4, 2.0), 192)
    optimizer = torch.optim.Adam([pos, col], lr=0.01)
    for _ in range(600):
        eye = torch.randn(3)
        eye = tuple((3.0 * eye / eye.norm()).tolist())
        loss = ((image(pos, col, eye, 64) - image(truth, true_col, eye, 64)) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    panels = [image(truth, true_col, (1.8, 1.4, 2.0), 192), start,
              image(pos.detach(), col.detach(), (1.8, 1.4, 2.0), 192)]
    flipped = [np.concatenate([p.detach().numpy()[::-1], np.ones((192, 192, 1))], 2)
               for p in panels]  # nvdiffrast's rows are bottom-up
    save_grid("fitted_cube.png", [flipped], [""], [["truth", "start (0.15 off)",
                                                     "fitted (600 steps)"]])


def main() -> None:
    OUT.mkdir(exist_ok=True)
    ctx = cr.Context()
    shading_grid(ctx)
    mapping_grid(ctx)
    filter_strip(ctx)
    textured_scenes(ctx)
    normal_mapped(ctx)
    fitted_cube()


if __name__ == "__main__":
    main()
