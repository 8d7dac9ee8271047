"""Regenerate the README's pictures: python docs/make_images.py (from the repo root)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

import clraster as cr
from clraster import io, reference
from clraster.modes import FILTERS, RAYS, SURFACES

OUT = Path(__file__).parent / "images"


def shading_grid(ctx: cr.Context) -> None:
    """Each example scene (rows) in flat, Gouraud and Phong shading (columns)."""
    rows = []
    for name in ("spot", "teapot", "bunny", "highlight"):
        scene = cr.load_scene(f"configs/scenes/{name}.toml")
        row = [cr.render(ctx, scene, resolution=(180, 320), shading=s, spp=16).color
               for s in ("flat", "gouraud", "phong")]
        rows.append(np.concatenate(row, axis=1))
    io.write_image(OUT / "shading.png", on_paper(np.concatenate(rows, axis=0)))


def on_paper(image: np.ndarray) -> np.ndarray:
    """Composite premultiplied RGBA over white."""
    image = image.copy()
    image[..., :3] += 1.0 - image[..., 3:4]
    image[..., 3] = 1.0
    return image


def mapping_grid(ctx: cr.Context) -> None:
    """The teapot under all sixteen two-part mappings: rows are the intermediate
    surfaces (S-mapping), columns the rays (O-mapping)."""
    base = cr.load_scene("configs/scenes/teapot_two_part.toml")
    mesh = base.meshes[0]
    rows = []
    for surface in SURFACES:
        row = []
        for ray in RAYS:
            mapping = cr.Mapping(surface=surface, ray=ray, center=(0.2, 1.5, 0.0),
                                 radius=3.0, height=3.5, size=(7.0, 3.5, 4.5))
            material = dataclasses.replace(mesh.material, mapping=mapping)
            scene = dataclasses.replace(base, meshes=(dataclasses.replace(
                mesh, material=material),))
            row.append(cr.render(ctx, scene, resolution=(150, 200), spp=4).color)
        rows.append(np.concatenate(row, axis=1))
    io.write_image(OUT / "mappings.png", on_paper(np.concatenate(rows, axis=0)))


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
    top = np.concatenate(panels[:4], axis=1)
    bottom = np.concatenate(panels[4:], axis=1)
    io.write_image(OUT / "filters.png", on_paper(np.concatenate([top, bottom], axis=0)))


def textured_scenes(ctx: cr.Context) -> None:
    panels = [cr.render(ctx, cr.load_scene(f"configs/scenes/{name}.toml"),
                        resolution=(270, 480), spp=16).color
              for name in ("spot_textured", "mapped_shapes")]
    io.write_image(OUT / "textured.png", on_paper(np.concatenate(panels, axis=1)))


def main() -> None:
    OUT.mkdir(exist_ok=True)
    ctx = cr.Context()
    shading_grid(ctx)
    mapping_grid(ctx)
    filter_strip(ctx)
    textured_scenes(ctx)


if __name__ == "__main__":
    main()
