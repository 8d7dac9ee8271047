"""RenderOptions: every render option's type, default and check in one record, and
everything that takes options (the CLI, jobs files, render, the reference) built from
it."""

from __future__ import annotations

import dataclasses

import pytest

import clraster as cr
from clraster import reference
from clraster.batch.jobs import OPTION_KEYS
from clraster.cli import _parser
from clraster.options import FIELDS, NAMES, RenderOptions


def test_defaults_and_normalized_values():
    options = RenderOptions()
    assert (options.shading, options.spp, options.tile_size, options.outputs) == (
        "phong", 1, 32, ("color", "depth", "tri_id"))
    # outputs come back distinct, in the canonical order
    assert RenderOptions(outputs=["tri_id", "color"]).outputs == ("color", "tri_id")
    assert RenderOptions(spp=9).changed() == {"spp": 9}


@pytest.mark.parametrize("kwargs, message", [
    ({"shading": "toon"}, "shading: 'toon' is not one of"),
    ({"spp": 3}, "spp: 3 is not a square number"),
    ({"tile_size": 12}, "tile_size: 12 is not a power of two"),
    ({"outputs": ["color", "color"]}, "names a channel twice"),
    ({"filter": "cubic"}, "filter: 'cubic' is not one of"),
    ({"cull": None}, "cull: None is not one of"),
])
def test_bad_values_name_the_option(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RenderOptions(**kwargs)


def test_unknown_option_names_the_allowed_ones(ctx):
    scene = cr.Scene((cr.Mesh(cr.meshes.icosphere(1)),))
    with pytest.raises(TypeError, match="render: unknown option 'shader' .allowed: shading"):
        cr.render(ctx, scene, resolution=(8, 8), shader="flat")
    with pytest.raises(TypeError, match="options: expected a clraster.RenderOptions"):
        cr.render(ctx, scene, {"shading": "flat"}, resolution=(8, 8))


def test_record_and_keywords_render_the_same(ctx):
    scene = cr.load_scene("configs/scenes/spot.toml")
    options = RenderOptions(shading="gouraud", spp=4)
    a = cr.render(ctx, scene, options, resolution=(24, 32))
    b = cr.render(ctx, scene, resolution=(24, 32), shading="gouraud", spp=4)
    c = cr.render(ctx, scene, options, resolution=(24, 32), spp=1)  # a keyword overrides
    assert (a.color == b.color).all() and c.variant.spp == 1


def test_cli_flags_are_the_record_fields():
    """Each field the CLI takes is a flag with the record's default and choices."""
    render = next(a for a in _parser()._subparsers._group_actions[0].choices.items()
                  if a[0] == "render")[1]
    flags = {a.dest: a for a in render._actions}
    for f in FIELDS:
        if not f.metadata["cli"]:
            assert f.name not in flags
            continue
        action = flags[f.name]
        assert action.help.startswith(f.metadata["help"][:20])
        if f.name == "outputs":
            assert action.type(action.default) == f.default
        else:
            assert action.default == f.default
            assert tuple(action.choices or ()) == tuple(f.metadata["choices"] or ())


def test_jobs_files_take_every_cli_option():
    assert set(OPTION_KEYS) == {f.name for f in FIELDS if f.metadata["cli"]}


def test_the_reference_takes_the_record():
    scene = cr.Scene((cr.Mesh(cr.meshes.icosphere(1)),))
    a = reference.render(scene, RenderOptions(shading="flat"), resolution=(8, 8))
    b = reference.render(scene, resolution=(8, 8), shading="flat")
    assert (a.color == b.color).all()
    assert NAMES == tuple(f.name for f in dataclasses.fields(RenderOptions))
