"""Jobs files: the frames a batch renders, as plain records.

A jobs file (TOML) lists jobs; each names a scene file, render options and its
cameras: an explicit list of camera tables (as in scene files), an orbit around the
scene camera's target, or a JSON or .npy file of OpenCV world-to-camera matrices.
Every error names the file, the job and the key.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import validate
from ..io import PICTURES
from ..options import FIELDS as option_fields
from ..options import RenderOptions
from ..scene.model import Camera
from ..scene.toml import Vec3, camera_from_table, check_table, load_scene, read_toml

FORMATS = ("png", "exr")
# A job's render options: RenderOptions' fields (all but the ubershader, a benchmark's
# baseline), each of its own type.
OPTION_KEYS = {f.name: list[str] if f.name == "outputs" else
               str if f.name == "filter" else f.type for f in option_fields if f.metadata["cli"]}
JOB_KEYS = {"name": str, "scene": str, "resolution": tuple[int, int], **OPTION_KEYS,
            "format": str, "picture": str, "cameras": list[dict], "orbit": dict,
            "camera_file": str, "K": tuple[Vec3, Vec3, Vec3]}
ORBIT_KEYS = {"views": int, "elevation": float}


@dataclass(frozen=True)
class Job:
    """One job: a scene seen from each of `cameras`, rendered with `options`, each view
    written as `format` ("png" shows the channel `picture`)."""

    name: str
    scene: Path
    resolution: tuple[int, int]      # (H, W)
    options: RenderOptions
    format: str
    picture: str
    cameras: tuple[Camera, ...]


def load_jobs(path: str | Path) -> tuple[Job, ...]:
    """The jobs of a jobs file (relative paths are relative to it)."""
    path = Path(path)
    doc = read_toml(path, "jobs file")
    try:
        check_table(doc, {"jobs": list[dict]}, "")
        tables = doc.get("jobs", [])
        if not tables:
            raise ValueError("jobs: the file lists no [[jobs]]")
        jobs = tuple(_job(t, i, path.parent) for i, t in enumerate(tables))
        names = [j.name for j in jobs]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"jobs: the name '{twice[0]}' is used twice (names are the "
                             "output folders)")
        return jobs
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{path}: {exc}") from exc
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from exc


def _job(table: dict[str, Any], index: int, base: Path) -> Job:
    name = table.get("name") if isinstance(table, dict) else None
    where = f"jobs[{index}]" + (f" '{name}'" if isinstance(name, str) else "")
    check_table(table, JOB_KEYS, where)
    for key in ("name", "scene", "resolution"):
        if key not in table:
            raise ValueError(f"{where}: missing '{key}'")
    if not table["name"] or any(c in table["name"] for c in "/\\") or table["name"] in (".",
                                                                                     ".."):
        raise ValueError(f"{where}.name: {table['name']!r} must be a plain folder name")
    scene = (base / table["scene"]).resolve()
    if not scene.is_file():
        raise FileNotFoundError(f"{where}.scene: scene file not found: {scene}")
    w, h = table["resolution"]
    limit = validate.MAX_RESOLUTION
    if not (1 <= w <= limit and 1 <= h <= limit):
        raise ValueError(f"{where}.resolution: [{w}, {h}] must be from 1 to {limit} each "
                         "([width, height])")
    try:
        options = RenderOptions(**{k: table[k] for k in OPTION_KEYS if k in table})
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where}.{exc}") from exc
    fmt = validate.choice(f"{where}.format", table.get("format", "png"), FORMATS)
    picture = validate.choice(f"{where}.picture", table.get("picture", "color"), PICTURES)
    cameras = _cameras(table, where, base, scene, (h, w))
    return Job(name=table["name"], scene=scene, resolution=(h, w), options=options,
               format=fmt, picture=picture, cameras=cameras)


def _cameras(table: dict[str, Any], where: str, base: Path, scene: Path,
             resolution: tuple[int, int]) -> tuple[Camera, ...]:
    """The job's views from exactly one of `cameras`, `orbit` or `camera_file`."""
    given = [k for k in ("cameras", "orbit", "camera_file") if k in table]
    if len(given) != 1:
        raise ValueError(f"{where}: give exactly one of 'cameras', 'orbit' or 'camera_file'"
                         + (f" (got {', '.join(given)})" if given else ""))
    if "K" in table and given[0] != "camera_file":
        raise ValueError(f"{where}.K: goes with 'camera_file'")
    if "cameras" in table:
        if not table["cameras"]:
            raise ValueError(f"{where}.cameras: the list is empty")
        return tuple(_explicit(c, f"{where}.cameras[{i}]", resolution)
                     for i, c in enumerate(table["cameras"]))
    scene_camera = load_scene(scene).camera
    if "orbit" in table:
        orbit = check_table(table["orbit"], ORBIT_KEYS, f"{where}.orbit")
        if "views" not in orbit:
            raise ValueError(f"{where}.orbit: missing 'views'")
        try:
            return scene_camera.orbit(orbit["views"], orbit.get("elevation"))
        except ValueError as exc:
            raise ValueError(f"{where}.orbit.{exc}") from exc
    return _from_file(table, where, base, scene_camera, resolution)


def _explicit(table: object, where: str, resolution: tuple[int, int]) -> Camera:
    """A camera table; with `K` (no intrinsics table) its K is for the job's resolution."""
    if isinstance(table, dict) and "K" in table:
        table = dict(table)
        h, w = resolution
        table["intrinsics"] = {"K": table.pop("K"), "width": w, "height": h}
    return camera_from_table(table, where)


def _from_file(table: dict[str, Any], where: str, base: Path, scene_camera: Camera,
               resolution: tuple[int, int]) -> tuple[Camera, ...]:
    """Views from a .npy (N, 4, 4) or a JSON list of 4x4 world-to-camera matrices (OpenCV
    axes), with the job's K or else the scene camera's intrinsics at the job's size."""
    path = (base / table["camera_file"]).resolve()
    key = f"{where}.camera_file"
    if not path.is_file():
        raise FileNotFoundError(f"{key}: camera file not found: {path}")
    try:
        if path.suffix.lower() == ".npy":
            matrices = np.load(path, allow_pickle=False)
        elif path.suffix.lower() == ".json":
            matrices = np.asarray(json.loads(path.read_text()), dtype=np.float64)
        else:
            raise ValueError(f"{path.name} must be a .npy or .json file")
    except (ValueError, OSError) as exc:
        raise ValueError(f"{key}: cannot be read ({exc})") from exc
    if matrices.ndim != 3 or matrices.shape[1:] != (4, 4) or not len(matrices):
        raise ValueError(f"{key}: expected N 4x4 world-to-camera matrices, got shape "
                         f"{matrices.shape}")
    K = table.get("K")
    if K is None:
        K = scene_camera.to_intrinsics(resolution)
    cameras = []
    for i, m in enumerate(matrices):
        try:
            cameras.append(Camera.from_intrinsics(K, resolution=resolution, world_to_camera=m,
                                                  near=scene_camera.near, far=scene_camera.far))
        except ValueError as exc:
            raise ValueError(f"{key}: matrix {i}: {exc}") from exc
    return tuple(cameras)
