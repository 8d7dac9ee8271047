"""Batch rendering on dask.distributed: jobs files, a two-worker LocalCluster giving the
same bytes as one process, resume, a worker killed mid-batch, a failing job."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest

import clraster as cr
from clraster.batch import engine, load_jobs
from clraster.cli import main

distributed = pytest.importorskip("distributed")  # the `batch` extra; dev installs it

ROOT = Path(__file__).resolve().parents[1]
SPOT = ROOT / "configs" / "scenes" / "spot.toml"


@pytest.fixture(scope="module")
def client():
    cluster = engine.local_cluster(2, 1)
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def write_jobs(folder: Path, text: str) -> Path:
    path = folder / "jobs.toml"
    path.write_text(text)
    return path


W2C = "world_to_camera = [[1, 0, 0, 0], [0, -1, 0, 0.5], [0, 0, -1, 2.5], [0, 0, 0, 1]]"
JOBS = f"""
[[jobs]]
name = "spot"
scene = "{SPOT}"
resolution = [40, 30]
orbit = {{ views = 4, elevation = 10.0 }}

[[jobs]]
name = "spot-exr"
scene = "{SPOT}"
resolution = [24, 24]
format = "exr"
outputs = ["color", "depth", "normal"]
spp = 4
cameras = [
  {{ eye = [0.5, 0.8, 2.5] }},
  {{ K = [[30.0, 0.0, 11.5], [0.0, 30.0, 11.5], [0.0, 0.0, 1.0]], {W2C} }},
]
"""


def single_process(job, view: int, path: Path) -> bytes:
    """The frame as one process renders and writes it."""
    ctx = cr.Context()
    scene = dataclasses.replace(cr.load_scene(job.scene), camera=job.cameras[view])
    frame = cr.render(ctx, scene, job.options, resolution=job.resolution)
    frame.write(path, job.picture)
    return path.read_bytes()


def manifest(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


def test_a_batch_writes_the_bytes_of_a_single_process_render(client, tmp_path):
    jobs = load_jobs(write_jobs(tmp_path, JOBS))
    out = tmp_path / "out"
    summary = engine.run(jobs, out, client, progress=False)
    assert summary.ok and summary.rendered == 6 and summary.skipped == 0
    lines = manifest(out)
    assert sorted((e["job"], e["view"]) for e in lines) == [
        ("spot", 0), ("spot", 1), ("spot", 2), ("spot", 3), ("spot-exr", 0), ("spot-exr", 1)]
    assert all(e["status"] == "ok" and e["worker"].startswith("tcp://") for e in lines)
    assert len({e["worker"] for e in lines}) == 2  # both workers took frames
    for job in jobs:
        for view in range(len(job.cameras)):
            written = out / job.name / f"{view:04d}.{job.format}"
            assert written.read_bytes() == single_process(job, view, tmp_path / f"x.{job.format}")
    assert not list(out.rglob(".*"))  # no temporary files left behind


def test_a_rerun_skips_finished_frames_and_resumes_an_interrupted_one(client, tmp_path):
    path = write_jobs(tmp_path, JOBS)
    out = tmp_path / "out"
    engine.run(load_jobs(path), out, client, progress=False)
    again = engine.run(load_jobs(path), out, client, progress=False)
    assert (again.rendered, again.skipped) == (0, 6)
    # An interrupted run: the last two frames never finished.
    lines = (out / "manifest.jsonl").read_text().splitlines()
    (out / "manifest.jsonl").write_text("\n".join(lines[:4]) + "\n")
    for entry in map(json.loads, lines[4:]):
        Path(entry["path"]).unlink()
    resumed = engine.run(load_jobs(path), out, client, progress=False)
    assert (resumed.rendered, resumed.skipped) == (2, 4)
    assert len(manifest(out)) == 6
    # Changed inputs change the hash: those frames are redone; --force redoes all.
    path.write_text(JOBS.replace("resolution = [40, 30]", "resolution = [40, 32]"))
    changed = engine.run(load_jobs(path), out, client, progress=False)
    assert (changed.rendered, changed.skipped) == (4, 2)
    forced = engine.run(load_jobs(path), out, client, force=True, progress=False)
    assert (forced.rendered, forced.skipped) == (6, 0)


def test_a_failing_frame_is_recorded_and_the_others_go_on(client, tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text('[[meshes]]\nprimitive = "box"\nmaterial = { base_color = "red" }\n')
    text = JOBS + f"""
[[jobs]]
name = "broken"
scene = "{broken}"
resolution = [16, 16]
cameras = [{{ eye = [0.0, 0.0, 4.0] }}]
"""
    out = tmp_path / "out"
    summary = engine.run(load_jobs(write_jobs(tmp_path, text)), out, client, progress=False)
    assert summary.rendered == 6 and not summary.ok
    assert summary.failed[0][:2] == ("broken", 0)
    assert "base_color: expected an array of 3 numbers" in summary.failed[0][2]
    failed = [e for e in manifest(out) if e["status"] == "failed"]
    assert len(failed) == 1 and "base_color" in failed[0]["error"]


def test_shipped_scenes_need_no_shared_files(client, tmp_path):
    folder = tmp_path / "scene"
    folder.mkdir()
    (folder / "box.toml").write_text('[[meshes]]\nfile = "box.obj"\n[camera]\neye = [2, 2, 3]\n')
    cr_box = cr.meshes.box()
    lines = [f"v {x} {y} {z}" for x, y, z in cr_box.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in cr_box.faces]
    (folder / "box.obj").write_text("\n".join(lines) + "\n")
    path = write_jobs(tmp_path, f"""
[[jobs]]
name = "box"
scene = "{folder / 'box.toml'}"
resolution = [20, 20]
orbit = {{ views = 2 }}
""")
    jobs = load_jobs(path)
    out = tmp_path / "out"
    summary = engine.run(jobs, out, client, ship_scenes=True, progress=False)
    assert summary.ok and summary.rendered == 2
    assert (out / "box" / "0001.png").read_bytes() == single_process(jobs[0], 1,
                                                                      tmp_path / "x.png")


def test_a_frame_lost_after_it_finished_is_waited_for_not_failed(client, tmp_path,
                                                                 monkeypatch):
    """A worker that dies after as_completed saw its frame finish takes the result with
    it: the future says "lost" while the scheduler computes it again. The engine waits
    for it (a kill in test_a_worker_killed_mid_batch_loses_no_frame had, rarely, a frame
    reported failed with no error). Here every future says "lost" as the engine gets
    it from as_completed."""
    real, status = engine.as_completed, distributed.Future.status
    lost = {"now": False}
    monkeypatch.setattr(distributed.Future, "status", property(
        lambda future: "lost" if lost["now"] else status.fget(future)))

    def completed(futures):
        for future in real(futures):
            lost["now"] = True
            yield future
            lost["now"] = False
    monkeypatch.setattr(engine, "as_completed", completed)
    jobs = load_jobs(write_jobs(tmp_path, JOBS))
    summary = engine.run(jobs, tmp_path / "out", client, progress=False)
    assert summary.ok and summary.rendered == 6
    assert all(e["status"] == "ok" for e in manifest(tmp_path / "out"))


def test_a_worker_killed_mid_batch_loses_no_frame(tmp_path):
    text = f"""
[[jobs]]
name = "many"
scene = "{SPOT}"
resolution = [160, 120]
spp = 16
orbit = {{ views = 12 }}
"""
    jobs = load_jobs(write_jobs(tmp_path, text))
    out = tmp_path / "out"
    cluster = engine.local_cluster(2, 1)
    with distributed.Client(cluster) as c:
        result: dict = {}
        runner = threading.Thread(target=lambda: result.update(
            summary=engine.run(jobs, out, c, progress=False)))
        runner.start()
        deadline = time.monotonic() + 120
        while not (out / "manifest.jsonl").is_file() or not manifest(out):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        pids = c.run(os.getpid)
        victim = next(iter(pids.values()))
        os.kill(victim, signal.SIGKILL)  # mid-batch: its frames go to the other worker
        finished_before = len(manifest(out))
        runner.join(timeout=300)
        assert victim not in c.run(os.getpid).values()  # the nanny started a new worker
    assert finished_before < 12  # the kill did land mid-batch
    cluster.close()
    summary = result["summary"]
    assert summary.ok and summary.rendered == 12
    views = sorted(e["view"] for e in manifest(out))
    assert views == list(range(12))  # every frame exactly once
    for view in (0, 11):
        assert (out / "many" / f"{view:04d}.png").read_bytes() == single_process(
            jobs[0], view, tmp_path / "x.png")


@pytest.mark.parametrize(("text", "message"), [
    ("[[jobs]]\nname = 'a'\n", r"jobs\[0\] 'a': missing 'scene'"),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\n",
     r"jobs\[0\] 'a': give exactly one of 'cameras', 'orbit' or 'camera_file'"),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\norbit = {{ views = 2 }}\n"
     "shadng = 'flat'\n", r"jobs\[0\] 'a': unknown key 'shadng' \(allowed: "),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\norbit = {{ views = 0 }}\n",
     r"jobs\[0\] 'a'.orbit.views: expected a positive integer, got 0"),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = 'big'\norbit = {{ views = 1 }}\n",
     r"jobs\[0\] 'a'.resolution: expected an array of 2 integers"),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\nformat = 'jpg'\n"
     "orbit = { views = 1 }\n", r"jobs\[0\] 'a'.format: 'jpg' is not one of"),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\n"
     "cameras = [{ eye = [0, 0, 0], target = [0, 0, 0] }]\n",
     r"jobs\[0\] 'a'.cameras\[0\]: eye and target must differ"),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\ncamera_file = 'p.npy'\n",
     r"jobs\[0\] 'a'.camera_file: camera file not found"),
    (f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\norbit = {{ views = 1 }}\n"
     f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\nresolution = [8, 8]\norbit = {{ views = 1 }}\n",
     "the name 'a' is used twice"),
])
def test_jobs_file_errors_name_the_job_and_the_key(tmp_path, text, message):
    with pytest.raises((ValueError, FileNotFoundError), match=message):
        load_jobs(write_jobs(tmp_path, text))


def test_cameras_from_a_matrix_file(tmp_path):
    import numpy as np

    scene_camera = cr.load_scene(SPOT).camera
    poses = np.stack([c.world_to_camera for c in scene_camera.orbit(3)])
    np.save(tmp_path / "poses.npy", poses)
    (tmp_path / "poses.json").write_text(json.dumps(poses.tolist()))
    for name in ("poses.npy", "poses.json"):
        job = load_jobs(write_jobs(tmp_path, f"[[jobs]]\nname = 'a'\nscene = '{SPOT}'\n"
                                             f"resolution = [32, 24]\ncamera_file = '{name}'\n"))[0]
        assert len(job.cameras) == 3
        assert np.allclose(job.cameras[1].world_to_camera, poses[1], atol=1e-9)
        # without K: the scene camera's own intrinsics at the job's size
        assert np.allclose(job.cameras[0].to_intrinsics((24, 32)),
                           scene_camera.to_intrinsics((24, 32)))


def test_the_command_line_ends_with_a_summary_and_exit_code(tmp_path, capsys):
    broken = tmp_path / "broken.toml"
    shutil.copy(SPOT, tmp_path / "spot.toml")
    broken.write_text("[[meshes]]\nprimitive = 'box'\nparams = { radius = 2 }\n")
    path = write_jobs(tmp_path, f"""
[[jobs]]
name = "ok"
scene = "{SPOT}"
resolution = [16, 12]
orbit = {{ views = 2 }}

[[jobs]]
name = "bad"
scene = "{broken}"
resolution = [16, 12]
cameras = [{{ eye = [0.0, 0.0, 3.0] }}]
""")
    code = main(["batch", str(path), "--out", str(tmp_path / "out"), "--workers", "1",
                 "--no-progress"])
    captured = capsys.readouterr()
    assert code == 1
    assert "3 frames: 2 rendered" in captured.out and "1 failed" in captured.out
    assert "failed: bad view 0: ValueError" in captured.err


def test_bench_references_render_on_the_cluster(client, tmp_path):
    from clraster.bench import run as bench

    config = tmp_path / "bench.toml"
    config.write_text(f"""
[settings]
resolution = [24, 16]
reference_spp = 4

[[scenes]]
name = "spot"
file = "{SPOT}"
groups = ["g"]

[[scenes]]
name = "spot_small"
file = "{SPOT}"
resolution = [20, 12]
groups = ["g"]

[groups.g]
variants = [{{ name = "flat", render = {{ shading = "flat" }} }}]
""")
    settings = bench.load_config(config, quick=False)
    cache = tmp_path / "refs"
    # flat shares the default's; a scene of its own size has its own
    assert bench.prefetch_references(settings, cache, client) == 2
    sizes = {cr.io.read_image(p)[0].shape[:2] for p in cache.glob("*.exr")}
    assert sizes == {(16, 24), (12, 20)}
    assert bench.prefetch_references(settings, cache, client) == 0


def test_groups_of_views_per_task_write_the_same_files(client, tmp_path):
    jobs = load_jobs(write_jobs(tmp_path, JOBS))
    one, grouped = tmp_path / "one", tmp_path / "grouped"
    engine.run(jobs, one, client, progress=False)
    summary = engine.run(jobs, grouped, client, progress=False, views_per_task=3)
    assert summary.ok and summary.rendered == 6
    assert len(manifest(grouped)) == 6
    for f in sorted(one.rglob("0*.*")):
        assert (grouped / f.relative_to(one)).read_bytes() == f.read_bytes(), f.name
