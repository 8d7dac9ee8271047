"""Batch rendering on dask.distributed: one task per frame, outputs that survive faults.

The client hashes every input that decides a frame (the scene file and the files it
names, the render options, the camera, the format, clraster's version), skips frames
whose output already exists under the same hash (DIR/manifest.jsonl says so), and
submits the rest. Each worker holds one Context and its loaded scenes (a worker
plugin), renders, and writes its frame atomically to DIR/<job>/<view>.<ext>; the
client appends one manifest line per finished or failed frame. A worker that dies
has its frames run again elsewhere: they overwrite nothing but their own file, with
the same bytes, and the manifest gets each frame once.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from distributed import Client, LocalCluster, Security, WorkerPlugin, as_completed, get_worker
from tqdm import tqdm

from ..frame.render import render_batch
from ..options import RenderOptions
from ..scene.model import Camera, Scene
from ..scene.toml import load_scene, scene_files
from .jobs import Job

PLUGIN = "clraster"


@dataclass(frozen=True)
class FrameTask:
    """Everything a worker needs for one frame (plain data: it travels pickled)."""

    job: str
    view: int
    scene: str              # a path the worker can read, or its name inside `bundle`
    camera: Camera
    resolution: tuple[int, int]
    options: RenderOptions
    picture: str
    path: str               # the output file
    input_hash: str


@dataclass(frozen=True)
class FrameResult:
    job: str
    view: int
    input_hash: str
    path: str
    seconds: float
    worker: str


@dataclass(frozen=True)
class Summary:
    """What a run did: frames rendered, skipped (already done) and failed (job, view,
    error), and the seconds the run took."""

    rendered: int
    skipped: int
    failed: tuple[tuple[str, int, str], ...]
    seconds: float

    @property
    def ok(self) -> bool:
        return not self.failed


class WorkerState:
    """A worker's Context and loaded scenes, made once per worker process."""

    def __init__(self) -> None:
        from ..context import Context

        self.ctx = Context()
        self.scenes: dict[tuple[str, float], Scene] = {}
        self.unpacked: dict[str, Path] = {}

    def scene(self, path: str, bundle: dict[str, bytes] | None) -> Scene:
        if bundle is not None:
            path = str(self._unpack(bundle) / path)
        key = (path, os.path.getmtime(path))
        if key not in self.scenes:
            self.scenes[key] = load_scene(path)
        return self.scenes[key]

    def _unpack(self, bundle: dict[str, bytes]) -> Path:
        """A shipped scene's files in a folder of their own (once per bundle)."""
        digest = hashlib.sha256(b"".join(bundle[k] for k in sorted(bundle))).hexdigest()[:16]
        if digest not in self.unpacked:
            root = Path(tempfile.mkdtemp(prefix=f"clraster-{digest}-"))
            for name, data in bundle.items():
                target = root / name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
            self.unpacked[digest] = root
        return self.unpacked[digest]


class ClrasterPlugin(WorkerPlugin):
    """Gives each worker process one WorkerState as it starts (workers that join or
    restart later get theirs too)."""

    def setup(self, worker) -> None:
        worker.clraster = WorkerState()


def render_frames(tasks: tuple[FrameTask, ...], bundle: dict[str, bytes] | None = None
                  ) -> list[FrameResult]:
    """Render and write frames of one job (runs on a worker): one render, or one
    render_batch call for a group of views."""
    worker = get_worker()
    state: WorkerState = worker.clraster
    start = time.perf_counter()
    first = tasks[0]
    scene = state.scene(first.scene, bundle)
    frames = render_batch(state.ctx, scene, [t.camera for t in tasks],
                          first.options, resolution=first.resolution).frames
    for task, frame in zip(tasks, frames):
        frame.write(task.path, task.picture)
    seconds = (time.perf_counter() - start) / len(tasks)
    return [FrameResult(job=t.job, view=t.view, input_hash=t.input_hash, path=t.path,
                        seconds=seconds, worker=worker.address) for t in tasks]


def _groups(tasks: list[FrameTask], size: int) -> list[tuple[FrameTask, ...]]:
    """Consecutive frames of the same job, at most `size` to a group."""
    groups: list[tuple[FrameTask, ...]] = []
    for task in tasks:
        if groups and len(groups[-1]) < size and groups[-1][0].job == task.job:
            groups[-1] = (*groups[-1], task)
        else:
            groups.append((task,))
    return groups


def frame_tasks(jobs: tuple[Job, ...], out: Path, *, shipped: bool = False
                ) -> list[FrameTask]:
    """Every frame of the jobs, with the hash of its inputs."""
    from .. import __version__

    tasks = []
    for job in jobs:
        files = scene_files(job.scene)
        scene_hash = hashlib.sha256(__version__.encode())
        for f in files:
            scene_hash.update(f.read_bytes())
        digits = max(4, len(str(len(job.cameras) - 1)))
        options = job.options.changed()  # what the job set: its hash
        for view, camera in enumerate(job.cameras):
            h = scene_hash.copy()
            h.update(json.dumps([options, job.resolution, job.format, job.picture,
                                 repr(camera)], sort_keys=True, default=str).encode())
            tasks.append(FrameTask(
                job=job.name, view=view, scene=job.scene.name if shipped else str(job.scene),
                camera=camera, resolution=job.resolution, options=job.options,
                picture=job.picture,
                path=str(out / job.name / f"{view:0{digits}d}.{job.format}"),
                input_hash=h.hexdigest()[:32]))
    return tasks


def scene_bundle(scene: Path) -> dict[str, bytes]:
    """A scene file and the files it names, by path relative to the scene's folder (the
    files a worker without the shared file system needs)."""
    root = scene.parent.resolve()
    bundle = {}
    for f in scene_files(scene):
        try:
            name = str(f.resolve().relative_to(root))
        except ValueError:
            raise ValueError(f"{scene}: ship-scenes needs every file it names inside its "
                             f"folder; {f} is not") from None
        bundle[name] = f.read_bytes()
    return bundle


def read_manifest(path: Path) -> dict[tuple[str, int], dict]:
    """The last line recorded for each (job, view)."""
    done: dict[tuple[str, int], dict] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                entry = json.loads(line)
                done[(entry["job"], entry["view"])] = entry
    return done


def local_cluster(workers: int | None, threads_per_worker: int, tls: bool = False):
    """A LocalCluster of worker processes, workers x threads = the cores, each worker's
    PoCL given its threads. It listens on loopback only (the scheduler, the workers and
    the dashboard): a dask scheduler runs whatever code its clients send. With `tls`
    every connection is TLS with temporary credentials made for this cluster."""
    cores = os.cpu_count() or 1
    workers = workers or max(1, cores // threads_per_worker)
    threads = str(threads_per_worker)
    tls_options = {"protocol": "tls://", "security": Security.temporary()} if tls else {}
    # Any free port: the scheduler's HTTP server runs even without the dashboard.
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address="127.0.0.1:0",
                        silence_logs=logging.ERROR, **tls_options,
                        env={"POCL_MAX_PTHREAD_COUNT": threads, "POCL_CPU_MAX_CU_COUNT": threads,
                             "LP_NUM_THREADS": threads, "OMP_NUM_THREADS": "1"})


def dashboard_available() -> bool:
    """Whether the dask dashboard can be shown (it needs bokeh)."""
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def run(jobs: tuple[Job, ...], out: str | Path, client=None, *, force: bool = False,
        ship_scenes: bool = False, progress: bool = True, workers: int | None = None,
        threads_per_worker: int = 1, views_per_task: int = 1, tls: bool = False,
        on_start: Callable[[Any], None] | None = None) -> Summary:
    """Render every frame of `jobs` into `out` on a dask cluster (`client`; None: a
    LocalCluster of `workers` processes with `threads_per_worker` PoCL threads each,
    on loopback, over TLS with temporary credentials where `tls`).
    Frames already in the manifest with the same input hash and an output file are
    skipped unless `force`. Each task renders up to `views_per_task` views of one job
    (one render_batch call: fewer tasks for the scheduler when frames are small).
    `on_start(client)` is called once the frames are submitted (the dashboard address
    is printed then)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for job in jobs:
        (out / job.name).mkdir(exist_ok=True)
    manifest = out / "manifest.jsonl"
    done = read_manifest(manifest)
    tasks = frame_tasks(jobs, out, shipped=ship_scenes)
    todo = [t for t in tasks if force or not (
        done.get((t.job, t.view), {}).get("input_hash") == t.input_hash
        and done[(t.job, t.view)].get("status") == "ok" and Path(t.path).is_file())]
    if not todo:
        return Summary(rendered=0, skipped=len(tasks), failed=(), seconds=0.0)
    own_cluster = local_cluster(workers, threads_per_worker, tls) if client is None else None
    client = client or Client(own_cluster)
    try:
        client.register_plugin(ClrasterPlugin(), name=PLUGIN)
        start = time.perf_counter()  # the frames' time, not the cluster's start-up
        bundles = {}
        if ship_scenes:
            for job in jobs:
                if str(job.scene) not in bundles:
                    bundles[str(job.scene)] = client.scatter(scene_bundle(job.scene),
                                                             broadcast=True)
        scene_of = {job.name: str(job.scene) for job in jobs}
        futures = {client.submit(render_frames, group, bundles.get(scene_of[group[0].job]),
                                 key=f"frames-{group[0].job}-{group[0].view}-"
                                     f"{len(group)}-{group[0].input_hash[:12]}",
                                 pure=False): group
                   for group in _groups(todo, views_per_task)}
        if on_start is not None:
            on_start(client)
        failed: list[tuple[str, int, str]] = []
        with manifest.open("a") as log, tqdm(total=len(todo), unit="frame",
                                               disable=not progress) as bar:
            for future in as_completed(futures):
                group = futures[future]
                # result(), not the status: a frame whose result lived on a worker that
                # died after as_completed saw it finish is lost, then recomputed, and
                # result() waits for that (its status said "lost": a frame reported
                # failed with no error, "NoneType: None")
                try:
                    results, message = future.result(), None
                except Exception as error:  # the frame's own, or the cluster's
                    results, message = None, f"{type(error).__name__}: {error}".splitlines()[0]
                for i, task in enumerate(group):
                    entry: dict[str, Any] = {"job": task.job, "view": task.view,
                                             "input_hash": task.input_hash, "path": task.path}
                    if results is not None:
                        entry.update(status="ok", seconds=round(results[i].seconds, 4),
                                     worker=results[i].worker)
                    else:
                        failed.append((task.job, task.view, message))
                        entry.update(status="failed", error=message)
                    log.write(json.dumps(entry) + "\n")
                log.flush()
                bar.update(len(group))
                bar.set_postfix_str(f"{bar.n / (time.perf_counter() - start):.1f} frames/s")
        return Summary(rendered=len(todo) - len(failed), skipped=len(tasks) - len(todo),
                       failed=tuple(failed), seconds=time.perf_counter() - start)
    finally:
        if own_cluster is not None:
            client.close()
            own_cluster.close()
