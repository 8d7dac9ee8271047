"""Golden images of the example scenes.

A run with CLRASTER_UPDATE_GOLDEN=1 rewrites them (check the new pictures by eye and
against the reference before committing). On a failure the image, the golden one and
their difference are written to tests/failures/.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from helpers import usable_devices

import clraster as cr
from clraster import io

GOLDEN = Path(__file__).parent / "golden"
FAILURES = Path(__file__).parent / "failures"
SCENES = ("spot", "teapot", "bunny", "highlight")
RESOLUTION = (90, 160)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("scene_name", SCENES)
def test_golden_image(ctx, scene_name, shading):
    scene = cr.load_scene(f"configs/scenes/{scene_name}.toml")
    frame = cr.render(ctx, scene, resolution=RESOLUTION, shading=shading, spp=4)
    golden_path = GOLDEN / f"{scene_name}_{shading}.png"
    if os.environ.get("CLRASTER_UPDATE_GOLDEN"):
        frame.write(golden_path)
    FAILURES.mkdir(exist_ok=True)
    got_path = FAILURES / f"{scene_name}_{shading}.png"
    frame.write(got_path)  # through the same 8-bit sRGB encoding as the golden file
    got, _ = io.read_image(got_path)
    golden, _ = io.read_image(golden_path)
    diff = np.abs(got - golden).max(axis=2)
    # Another OpenCL device may round float32 lighting differently (a step of 1/255
    # at most away from edges), and a pixel centre within 1/256 px of an edge may
    # change owner: up to 0.5 % of pixels may differ by more than 2/255.
    outliers = (diff > 2.5 / 255).mean()
    if outliers > 0.005:
        io.write_image(FAILURES / f"{scene_name}_{shading}_diff.png",
                       np.dstack([np.repeat(diff[..., None] * 4, 3, axis=2),
                                  np.ones(diff.shape)]))
        pytest.fail(f"{outliers:.2%} of pixels differ from {golden_path.name} by more than "
                    f"2/255; see {FAILURES}")
    got_path.unlink()


EXAMPLES = sorted(p.stem for p in (Path(__file__).parents[1] / "configs/scenes").glob("*.toml"))


@pytest.mark.parametrize("scene_name", EXAMPLES)
def test_every_device_draws_every_example_scene_alike(scene_name):
    """Every OpenCL device present renders each example scene; each image matches the
    first device's within the bound the reference tests use for float32 against float64
    (5e-3: float32 lighting and texture arithmetic compiled by another compiler, and
    another vector width); the triangle ids agree exactly, since coverage is decided
    in integers. With one device the image is checked to be finite and not empty."""
    scene = cr.load_scene(Path(__file__).parents[1] / "configs/scenes" / f"{scene_name}.toml")
    frames = [cr.render(cr.Context(d.index), scene, resolution=(36, 64))
              for d in usable_devices()]
    first = frames[0]
    assert np.isfinite(first.color).all() and (first.tri_id >= 0).any()
    for other in frames[1:]:
        same = other.tri_id == first.tri_id
        assert same.all()  # the integer edge tests and depth planes agree exactly
        assert np.abs(other.color[same] - first.color[same]).max() < 5e-3
