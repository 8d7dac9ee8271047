"""The README's two set-up commands are the ones CI runs, and every code line of the
README and docs/ runs."""

from __future__ import annotations

import inspect
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
import trimesh

import clraster as cr

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_commands():
    readme = (ROOT / "README.md").read_text()
    setup = readme.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```sh\n(.*?)\n```", setup, re.S)
    assert len(commands) == 2
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    for command in commands:
        assert command in ci, command


# --- every code line of the README and docs/ runs ----------------------------------

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)\n```", text, re.S)


@pytest.fixture
def in_scratch(monkeypatch):
    """A working folder beside the repository's configs/ and data/ (the docs' relative
    paths), where the files they write land (out/ is ignored by git)."""
    import shutil
    import tempfile

    (ROOT / "out").mkdir(exist_ok=True)
    folder = Path(tempfile.mkdtemp(dir=ROOT / "out"))
    for name in ("configs", "data"):
        (folder / name).symlink_to(Path("..", "..", name))
    monkeypatch.chdir(folder)
    yield folder
    shutil.rmtree(folder)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_python_blocks_run_in_order(doc, in_scratch):
    """Each file's Python blocks, run one after another in one namespace, as a reader
    pastes them."""
    import importlib.util

    namespace: dict = {}
    for block in _blocks(doc.read_text(), "python"):
        if "clraster.torch" in block and importlib.util.find_spec("torch") is None:
            continue  # the [torch] extra's example: run where PyTorch is (CI's torch step)
        exec(compile(block, str(doc), "exec"), namespace)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_shell_commands_parse(doc):
    """Every `clraster ...` line of a sh block is a valid command line (its
    subcommand and flags exist); the set-up lines are CI's own (test above)."""
    from clraster.cli import _parser

    for block in _blocks(doc.read_text(), "sh"):
        for line in block.splitlines():
            command = line.split("#", 1)[0].strip().removeprefix(". .venv/bin/activate && ")
            if command.startswith("clraster "):
                _parser().parse_args(shlex.split(command)[1:])


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_toml_blocks_load(doc, in_scratch):
    """A jobs block loads as a jobs file; any other block as a scene file."""
    from clraster import load_scene
    from clraster.batch.jobs import load_jobs

    for k, block in enumerate(_blocks(doc.read_text(), "toml")):
        path = in_scratch / f"block{k}.toml"
        path.write_text(block)
        if "[[jobs]]" in block:
            assert load_jobs(path)
        else:
            load_scene(path)


def _api_cells() -> list[str]:
    """The code spans of the first column of the user guide's API table."""
    guide = (ROOT / "docs" / "user-guide.md").read_text()
    table = guide.split("### API", 1)[1].split("\n\n", 2)[1]
    cells = []
    for row in table.splitlines()[2:]:
        first = row.split(" | ", 1)[0]
        for code in re.findall(r"`([^`]+)`", first):
            head, _, tail = code.partition("(")
            base, _, names = head.rpartition(".")
            # meshes.plane/box/...(...): one cell per name
            cells += [f"{base + '.' if base else ''}{n}({tail}" for n in names.split("/")]
    return cells


def _resolve(dotted: str, namespace: dict):
    import importlib

    obj = cr
    for part in dotted.split("."):
        if hasattr(obj, part):
            obj = getattr(obj, part)
        elif inspect.ismodule(obj):
            try:
                obj = importlib.import_module(f"{obj.__name__}.{part}")
            except ModuleNotFoundError:
                obj = None
        else:
            obj = None
        if obj is None:
            break
    if obj is None:  # a value's method: camera.to_intrinsics
        root, _, rest = dotted.partition(".")
        obj = namespace[root]
        for part in rest.split("."):
            obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize("cell", _api_cells())
def test_api_table_cells_call_what_exists(cell, ctx, tmp_path):
    """A cell with concrete arguments runs; a signature (with `*`, `...` or `name=`)
    names a callable whose parameters include every keyword shown."""
    import ast

    camera = cr.Camera()
    scene = cr.load_scene(ROOT / "configs" / "scenes" / "spot.toml")
    mesh = cr.meshes.icosphere(1)
    fragments = cr.rasterize(ctx, cr.frame.vertex.to_clip(mesh.vertices, camera.view_proj(
        (24, 32))).astype(np.float32), mesh.faces, (24, 32))
    namespace = dict(ctx=ctx, camera=camera, scene=scene, H=24, W=32,
                     points=mesh.vertices, vertices=mesh.vertices, faces=mesh.faces,
                     fragments=fragments, attributes=mesh.vertices,
                     path=ROOT / "configs" / "scenes" / "spot.toml")
    # load_mesh and load_gltf read other files than a scene
    glb = tmp_path / "sphere.glb"
    trimesh.creation.icosphere(1).export(glb)
    paths = {"load_mesh": ROOT / "data" / "spot" / "spot_triangulated.obj", "load_gltf": glb}
    for name, file in paths.items():
        if cell.startswith(name + "("):
            namespace["path"] = file
    concrete = "..." not in cell and "*," not in cell and not re.search(r"\w=[,)]", cell)
    if concrete:
        call = ast.parse(cell, mode="eval").body
        func = _resolve(ast.unparse(call.func), namespace)
        args = [eval(ast.unparse(a), namespace) for a in call.args]
        kwargs = {k.arg: eval(ast.unparse(k.value), namespace) for k in call.keywords}
        if cell.endswith(".view_proj((H, W)))"):
            assert func(*args, **kwargs).shape[1] == 4
        else:
            func(*args, **kwargs)
        return
    cleaned = re.sub(r"\*,\s*", "", cell)
    cleaned = re.sub(r"(\w+)=(?=[,)])", r"\1=None", cleaned)
    call = ast.parse(cleaned, mode="eval").body
    func = _resolve(ast.unparse(call.func), namespace)
    params = inspect.signature(func).parameters
    takes_any = any(p.kind is p.VAR_KEYWORD for p in params.values())
    for keyword in call.keywords:
        assert keyword.arg is None or takes_any or keyword.arg in params, (cell, keyword.arg)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_relative_links_resolve(doc):
    """Every link and picture to a file of the repository names one that exists."""
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text()):
        if "://" in target:
            continue
        assert (doc.parent / target).exists(), f"{doc.name}: {target}"
