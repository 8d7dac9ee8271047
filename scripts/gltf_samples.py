"""A manual run over the Khronos glTF sample models (not shipped; clone them yourself:
github.com/KhronosGroup/glTF-Sample-Assets, or the older glTF-Sample-Models):

    python scripts/gltf_samples.py PATH/TO/Models [--out gltf-samples] [NAME ...]

For each model (default: the ones issue 24 was found with) it loads the GLB, else the
.gltf, through `load_gltf` and through a scene file, prints what was reported, renders
both at 512x512 from a camera framing the model's bounds, writes NAME.png, and says
whether the two images are equal. A model that fails prints its error and the run goes
on; the exit status is the number of models that failed or differed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

import clraster as cr

MODELS = ("Duck", "BoxTextured", "Avocado", "DamagedHelmet", "Fox", "CesiumMilkTruck",
          "AlphaBlendModeTest", "TextureTransformTest", "OrientationTest", "WaterBottle")


def model_file(root: Path, name: str) -> Path | None:
    for folder, suffix in (("glTF-Binary", ".glb"), ("glTF", ".gltf")):
        found = sorted((root / name / folder).glob(f"*{suffix}"))
        if found:
            return found[0]
    return None


def framing_camera(meshes: tuple[cr.Mesh, ...]) -> str:
    """A scene file's [camera] table looking at the meshes' world bounds."""
    points = np.concatenate([m.data.vertices @ m.transform[:3, :3].T + m.transform[:3, 3]
                             for m in meshes])
    low, high = points.min(axis=0), points.max(axis=0)
    centre, size = (low + high) / 2, float(np.linalg.norm(high - low))
    eye = centre + size * np.array([0.5, 0.35, 1.0])
    return (f"[camera]\neye = {eye.tolist()}\ntarget = {centre.tolist()}\nfov_y = 40.0\n"
            f"near = {size / 100}\nfar = {size * 10}\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="the folder holding the models' folders")
    parser.add_argument("names", nargs="*", default=list(MODELS))
    parser.add_argument("--out", type=Path, default=Path("gltf-samples"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    ctx, failed = cr.Context(), 0
    for name in args.names:
        path = model_file(args.root, name)
        if path is None:
            print(f"{name}: not found under {args.root}")
            failed += 1
            continue
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                meshes = cr.load_gltf(path)
            for w in caught:
                print(f"{name}: reported: {w.message}")
            scene_file = Path(tempfile.mkdtemp()) / "scene.toml"
            scene_file.write_text(framing_camera(meshes)
                                  + f'[[meshes]]\nfile = "{path.resolve()}"\n')
            scene = cr.load_scene(scene_file)
            frame = cr.render(ctx, scene, resolution=(512, 512))
            frame.write(str(args.out / f"{name}.png"))
            cli = args.out / f"{name}-cli.exr"
            subprocess.run([sys.executable, "-m", "clraster", "render", str(scene_file),
                            "--resolution", "512x512", "-o", str(cli)], check=True,
                           capture_output=True)
            pixels, _ = cr.io.read_image(cli)  # R G B A first
            same = np.array_equal(pixels[..., :4], frame.color)
            print(f"{name}: {len(meshes)} primitives, {int((frame.tri_id >= 0).sum())} "
                  f"pixels covered, CLI image {'equal' if same else 'DIFFERS'}")
            failed += not same
        except Exception as exc:  # report and go on: a manual survey
            print(f"{name}: FAILED: {type(exc).__name__}: {exc}")
            failed += 1
    return failed


if __name__ == "__main__":
    raise SystemExit(main())
