"""Regenerate the README's pictures: python docs/make_images.py (from the repo root)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import clraster as cr

OUT = Path(__file__).parent / "images"


def shading_grid(ctx: cr.Context) -> None:
    """Each example scene (rows) in flat, Gouraud and Phong shading (columns)."""
    rows = []
    for name in ("spot", "teapot", "bunny", "highlight"):
        scene = cr.load_scene(f"configs/scenes/{name}.toml")
        row = [cr.render(ctx, scene, resolution=(180, 320), shading=s, spp=16).color
               for s in ("flat", "gouraud", "phong")]
        rows.append(np.concatenate(row, axis=1))
    image = np.concatenate(rows, axis=0)
    # Composite over white so transparent background reads as paper.
    image[..., :3] += 1.0 - image[..., 3:4]
    image[..., 3] = 1.0
    cr.io.write_image(OUT / "shading.png", image)


def main() -> None:
    OUT.mkdir(exist_ok=True)
    ctx = cr.Context()
    shading_grid(ctx)


if __name__ == "__main__":
    main()
