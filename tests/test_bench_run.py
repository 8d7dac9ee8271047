"""The benchmark report: a tiny config run end to end, its pieces, and its honesty
when the peer is missing."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import clraster as cr
from clraster import load_scene
from clraster.bench import config, limits, peer, polygons, references, run, stability, timing

ROOT = Path(__file__).resolve().parents[1]

TINY = """
[settings]
resolution = [48, 27]
reference_spp = 4
runs = 2
threads = 2

[conformance]
cases = 12
seed = 3

[[scenes]]
name = "spot_textured"
file = "{root}/configs/scenes/spot_textured.toml"
groups = ["g"]

[[scenes]]
name = "teapot_two_part"
file = "{root}/configs/scenes/teapot_two_part.toml"
resolution = [40, 30]
exr = false
groups = ["m"]

[peer]
resolutions = [[64, 36], [32, 18]]
msaa = 4
seconds = 0.2

[[peer.scenes]]
name = "spot"
file = "{root}/configs/scenes/spot.toml"

[scaling]
scene = "{root}/configs/scenes/spot.toml"
subdivisions = [1, 2]
resolutions = [[32, 32], [64, 36]]
tile_sizes = [8, 16]

[batch]
scene = "{root}/configs/scenes/spot.toml"
views = 3
resolution = [32, 24]
outputs = ["color", "depth", "normal"]
runs = 1

[transparency]
scene = "{root}/configs/scenes/glass.toml"
resolution = [40, 24]
reference_spp = 1
layers = [1, 4]
runs = 1

[torch]
size = 24
steps = 2
rounds = 1
pytorch3d_steps = 1

[groups.g]
variants = [
  {{ name = "flat", render = {{ shading = "flat" }} }},
  {{ name = "aniso-4", render = {{ filter = "aniso" }}, material = {{ max_aniso = 4.0 }} }},
  {{ name = "lanczos", texture = {{ mip_filter = "lanczos" }} }},
  {{ name = "tile-8", render = {{ tile_size = 8 }}, speed_only = true }},
  {{ name = "msaa-4", render = {{ msaa = 4 }} }},
  {{ name = "spp-4", render = {{ spp = 4 }} }},
]

[groups.m]
variants = [
  {{ name = "sphere-normal", mapping = {{ surface = "sphere", ray = "normal" }} }},
  {{ name = "sph-vtx", mapping = {{ surface = "sphere", ray = "normal", per_pixel = false }} }},
]
"""


@pytest.fixture
def tiny_config(tmp_path):
    path = tmp_path / "bench.toml"
    path.write_text(TINY.format(root=ROOT))
    return path


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    """The tiny config's whole report, made once for the tests that read it."""
    folder = tmp_path_factory.mktemp("bench")
    config = folder / "bench.toml"
    config.write_text(TINY.format(root=ROOT))
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("CLRASTER_REFERENCE_CACHE", str(folder / "refs"))
        report = run.run(config, quick=False, out=folder / "out", command="test",
                         progress_bars=False)
    return report, folder / "out"


def test_tiny_bench_writes_the_whole_report(tiny_report):
    report, out = tiny_report
    saved = json.loads((out / "report.json").read_text())
    assert saved["settings"]["runs"] == 2
    spot = saved["scenes"][0]
    assert saved["conformance"]["cases"] == 12 and saved["conformance"]["failures"] == []
    assert "## Stability: every path against the float64 oracle" in (out / "report.md").read_text()
    # every run names the ISA and the kernels' widths (the machine may change daily)
    machine = saved["machine"]
    assert machine["isa"] in {"AVX-512", "AVX2", "AVX", "SSE2", "unknown"}
    assert machine["vector_width"] in {1, 4, 8, 16} and machine["stamp_lanes"] in {0, 4, 8, 16}
    assert f"{machine['vector_width']} pixels per work-item" in (out / "report.md").read_text()
    names = [r["variant"] for r in spot["rows"]]
    assert names == ["default", "flat", "aniso-4", "lanczos", "tile-8", "msaa-4", "spp-4"]
    for r in spot["rows"]:
        assert r["min_ms"] <= r["median_ms"] <= r["max_ms"]
        assert set(r["stages_ms"]) >= {"vertex", "clip", "bin", "raster", "shade"}
        assert (out / r["images"]["png"]).is_file() and (out / r["images"]["exr"]).is_file()
        if r["speed_only"]:
            assert "rmse" not in r
        else:
            assert r["rmse"] > 0 and np.isfinite(r["psnr"])
    assert any(r.get("pareto") for r in spot["rows"])
    assert (out / spot["chart"]).is_file() and (out / report["scaling"]["chart"]).is_file()
    # The mapping variants of the teapot each have their own reference, at the scene's own
    # size (its `resolution`), and no EXR images (`exr = false`).
    assert len(list((out / "teapot_two_part").glob("reference-*.png"))) == 2
    teapot = saved["scenes"][1]
    assert spot["resolution"] == [48, 27] and teapot["resolution"] == [40, 30]
    for r in teapot["rows"]:
        assert "exr" not in r["images"] and "diff" in r["images"]
        assert cr.io.read_image(out / r["images"]["png"])[0].shape[:2] == (30, 40)
    assert not list((out / "teapot_two_part").glob("*.exr"))
    uber = saved["ubershader"][0]
    # The ubershader rounds as the scalar kernel (tests/test_frame_variant.py's bound).
    assert uber["same_ids"] and uber["max_color_difference"] < 1e-4
    assert uber["ubershader_ms"] > 0
    assert saved["programs_built"] >= 4
    text = (out / "report.md").read_text()
    assert "## spot_textured" in text and "ubershader" in text and "## Scaling" in text
    assert "## teapot_two_part at 40x30" in text and "## spot_textured at" not in text
    by_name = {r["variant"]: r for r in spot["rows"]}
    ms, ss = by_name["msaa-4"], by_name["spp-4"]
    assert (f"msaa-4 against spp-4: frame time x{ms['median_ms'] / ss['median_ms']:.2f}, "
            f"edge RMSE x{ms['edge_rmse'] / ss['edge_rmse']:.2f}.") in text
    peer_rows = saved["peer"]["scenes"]
    assert [r["resolution"] for r in peer_rows] == [[64, 36], [32, 18]]
    for r in peer_rows:
        assert r["ours_min_ms"] <= r["ours_ms"] <= r["ours_max_ms"]
        assert 0 < r["limit_ms"] < r["ours_ms"] and r["of_limit"] > 1
        assert r["limit_ms"] == max(r["memory_ms"], r["arithmetic_ms"]) > 0
    assert saved["peer"]["bandwidth_gbs"] > 0.1 and saved["peer"]["peak_gflops"] > 0.1
    assert "arithmetic ms" in text
    forms = saved["kernel_forms"]
    assert {r["form"] for r in forms} == {"default", "scalar shading", "per-pixel raster"}
    for r in forms:  # the raster forms agree exactly; every form draws the same ids
        assert r["same_ids"] and r["median_ms"] > 0
        if r["form"] == "per-pixel raster":
            assert r["max_color_difference"] == 0.0
        else:  # the scalar shading kernel rounds differently (tests/test_frame_variant.py)
            assert r["max_color_difference"] < 1e-3
    assert {r["vector_width"] for r in forms if r["form"] == "scalar shading"} == {1}
    assert "## Vector and scalar kernels" in text
    fixed = saved["fixed_cost"]
    assert fixed["resolution"] == [480, 270] and fixed["min_ms"] <= fixed["median_ms"]
    assert "## The fixed cost of a frame" in text
    batch = saved["batch"]
    assert batch["views"] == 3 and "## Batches of views" in text
    assert {r["renderer"] for r in batch["rows"]} >= {"render_batch", "render loop"}
    assert all(r["fps"] > 0 for r in batch["rows"])
    polygons = saved["polygons"]
    spread = {m: max(v) - min(v) for m, v in polygons["values"].items()}
    assert spread["scanline"] > 5 * spread["mean_value"]  # the method's flaw, shown
    assert polygons["mach"]["gouraud"]["ratio"] > polygons["mach"]["phong"]["ratio"]
    assert "## Interpolation over polygons" in text
    glass = saved["transparency"]
    assert [r["renderer"] for r in glass["rows"]][:2] == ["clraster, layers=1",
                                                          "clraster, layers=4"]
    assert glass["glass_pixels"] > 0 and "## Transparency" in text
    four = glass["rows"][1]
    assert four["rmse"] < glass["rows"][0]["rmse"]  # one layer drops the ball's far side
    if "unavailable" not in saved["peer"]:
        llvmpipe = glass["rows"][2]
        assert llvmpipe["renderer"] == "llvmpipe, back to front per object"
        assert llvmpipe["glass_rmse"] > four["glass_rmse"]
    fit = saved["torch"]
    assert "## Differentiable rendering: the cube fit" in text
    try:
        import torch  # noqa: F401
    except ImportError:  # the section says why it did not run
        assert "PyTorch is not installed" in fit["unavailable"] and "Not run" in text
    else:
        names = ["clraster.torch", "pure PyTorch"]
        if fit["pytorch3d"] is not None:
            names += ["PyTorch3D, hard silhouettes", "PyTorch3D, soft (its tutorials')"]
        else:
            assert "easypytorch3d" in text  # how to add the peer
        assert [r["implementation"] for r in fit["rows"]] == names
        assert all(r["min_ms"] <= r["median_ms"] for r in fit["rows"])
        assert "| / clraster.torch |" in text
    assert all(r["msaa"]["samples"] == 4 and r["msaa"]["ours_ms"] > 0 for r in peer_rows)
    if "unavailable" not in saved["peer"]:
        assert all(r["msaa"]["ratio"] > 0 for r in peer_rows)
        assert "Both multisampled, 4 samples a pixel" in text
        assert spot["llvmpipe_msaa"]["samples"] == 4 and spot["llvmpipe_msaa"]["edge_rmse"] > 0
        assert "llvmpipe with GL's MSAA 4x" in text
        assert peer_rows[0]["ratio"] > 0
        for row in peer_rows + [r["msaa"] for r in peer_rows]:
            assert row["paired_q1"] <= row["paired_ratio"] <= row["paired_q3"]
            assert row["pairs"] >= 2  # the runs at least, more while the seconds last
        assert "| paired | pairs |" in text
        assert peer_rows[0]["llvmpipe_min_ms"] <= peer_rows[0]["llvmpipe_ms"]
        assert "llvmpipe" in spot and spot["llvmpipe"]["rmse"] > 0
        assert "side by side" in text and "indexed triangles" in text


def test_references_are_cached_under_their_key(tiny_config, tmp_path):
    settings = config.load_config(tiny_config, quick=False)
    sc = settings.scenes[1]
    path = Path(sc["file"])
    scene = cr.load_scene(path)
    v1, v2 = settings.groups["m"]
    key = references.reference_key
    assert key(path, v1, (9, 16), 4) == key(path, v2, (9, 16), 4)
    assert references.reference_key(path, v1, (9, 16), 4) != references.reference_key(
        path, config.BASELINE, (9, 16), 4)
    first, hit = references.cached_reference(path, scene, v1, (9, 16), 4, tmp_path)
    assert not hit
    second, hit = references.cached_reference(path, scene, v2, (9, 16), 4, tmp_path)
    assert hit and np.allclose(first, second, atol=1e-6)


def test_missing_peer_is_reported_not_hidden(tmp_path, monkeypatch):
    def unavailable():
        raise peer.PeerUnavailable("moderngl is not installed; " + peer.INSTALL_HINT)

    monkeypatch.setattr(peer, "open_llvmpipe", unavailable)
    monkeypatch.setenv("CLRASTER_REFERENCE_CACHE", str(tmp_path / "refs"))
    # the tiny config less what never meets the peer: the harness, a second scene and
    # the stability cases (tests/test_bench_stability.py runs those)
    monkeypatch.setattr(stability, "CASES", ())
    text = TINY.format(root=ROOT)
    for part in ("[conformance]\ncases = 12\nseed = 3\n",
                 '[[scenes]]\nname = "teapot_two_part"\n'
                 f'file = "{ROOT}/configs/scenes/teapot_two_part.toml"\n'
                 'resolution = [40, 30]\nexr = false\ngroups = ["m"]\n'):
        assert part in text
        text = text.replace(part, "")
    config_path = tmp_path / "bench.toml"
    config_path.write_text(text)
    out = tmp_path / "out"
    run.run(config_path, quick=False, out=out, command="test", progress_bars=False)
    text = (out / "report.md").read_text()
    assert "**llvmpipe: not measured**" in text and "apt-get install" in text


def test_pareto_front():
    points = [(1.0, 5.0), (2.0, 3.0), (3.0, 4.0), (4.0, 1.0), (0.5, 9.0)]
    assert timing.pareto_front(points) == [4, 0, 1, 3]


def test_bad_config(tmp_path):
    with pytest.raises(FileNotFoundError, match="bench config not found"):
        config.load_config(tmp_path / "none.toml", quick=False)
    bad = tmp_path / "b.toml"
    bad.write_text('[[scenes]]\nname = "x"\nfile = "x.toml"\ngroups = ["nope"]\n')
    with pytest.raises(ValueError, match="unknown group 'nope'"):
        config.load_config(bad, quick=False)
    for line, message in (
            ("resolution = [640]", r"scenes\.x\.resolution: expected \[width, height\]"),
            ("resolution = [640, 0]", r"scenes\.x\.resolution: height and width"),
            ('exr = "no"', r"scenes\.x\.exr: expected true or false, got 'no'")):
        bad.write_text(f'[[scenes]]\nname = "x"\nfile = "x.toml"\n{line}\ngroups = []\n')
        with pytest.raises(ValueError, match=message):
            config.load_config(bad, quick=False)




def test_render_only_variants_share_the_scenes_cached_buffers():
    """A variant that changes only render options keeps the Mesh objects, so the
    renderer's scene cache (keyed by mesh identity) serves every such variant and the
    tables time frames, not re-assembly after evictions."""
    scene = load_scene(ROOT / "configs/scenes/spot_textured.toml")
    same = config.apply_variant(scene, config.Variant("flat", "g", render={"shading": "flat"}))
    assert all(a is b for a, b in zip(same.meshes, scene.meshes))
    other = config.apply_variant(scene, config.Variant("dull", "g", material={"specular": 0.0}))
    assert other.meshes[0] is not scene.meshes[0]
    assert other.meshes[0].material.specular == 0.0


def test_frame_bytes_counts_outputs_vertices_faces_and_texels():
    scene = load_scene(ROOT / "configs/scenes/spot_textured.toml")
    mesh = scene.meshes[0]
    expected = (10 * 20 * 24 + 24 * len(mesh.data.vertices) + 12 * len(mesh.data.faces)
                + 16 * mesh.material.texture.texel_count)
    assert limits.frame_bytes(scene, (10, 20)) == expected


def test_variants_that_make_the_same_frame_share_one_row():
    scene = load_scene("configs/scenes/spot_textured.toml")  # phong, trilinear, area normals
    variants = [config.BASELINE,
                config.Variant("phong", "shading", render={"shading": "phong"}),
                config.Variant("flat", "shading", render={"shading": "flat"}),
                config.Variant("trilinear", "filter", render={"filter": "trilinear"}),
                config.Variant("bilinear", "filter", render={"filter": "bilinear"}),
                config.Variant("normals-area", "normals", mesh={"normal_weighting": "area"}),
                config.Variant("normals-mean", "normals", mesh={"normal_weighting": "mean"}),
                config.Variant("mip-box", "mip_filter", render={"filter": "trilinear"},
                              texture={"mip_filter": "box"}),
                config.Variant("mip-lanczos", "mip_filter", texture={"mip_filter": "lanczos"}),
                config.Variant("tile-16", "tile_size", render={"tile_size": 16},
                              speed_only=True)]
    assert config.distinct_variants(scene, variants) == {
        "default": ["phong", "trilinear", "normals-area", "mip-box"], "flat": [],
        "bilinear": [], "normals-mean": [], "mip-lanczos": [], "tile-16": []}


def test_mach_band_measure_sees_a_kink_at_an_edge():
    x = np.linspace(0, 1, 40)
    kinked = np.tile(np.where(x < 0.5, x, 0.5 + 3 * (x - 0.5)), (5, 1))  # slope 1, then 3
    ids = np.tile(np.where(x < 0.5, 0, 1), (5, 1))
    smooth = np.tile(x ** 2, (5, 1))
    assert polygons.mach_band_ratio(kinked, ids)["ratio"] > 100
    assert polygons.mach_band_ratio(smooth, ids)["ratio"] < 2


def test_frame_flops_counts_a_full_screen_quad():
    """Two triangles exactly covering the frame: W x H fragments, each pixel shaded."""
    h, w = 30, 40
    cam = cr.Camera(eye=(0, 0, 2), target=(0, 0, 0), fov_y=90.0)
    # At distance 2 with a 90 degree field, the frame spans y in [-2, 2], x in [-8/3, 8/3].
    quad = cr.MeshData(np.array([[-8 / 3, -2, 0], [8 / 3, -2, 0], [8 / 3, 2, 0], [-8 / 3, 2, 0]]),
                       np.array([[0, 1, 2], [0, 2, 3]]))
    scene = cr.Scene((cr.Mesh(quad),), camera=cam,
                     lights=(cr.Light(kind="directional", direction=(0, 0, -1)),))
    expected = (limits.FLOPS_PER_VERTEX * 4 + limits.FLOPS_PER_TRIANGLE * 2
                + limits.FLOPS_PER_FRAGMENT * w * h
                + (limits.FLOPS_PER_SHADED_PIXEL + limits.FLOPS_PER_LIGHT) * 100)
    assert limits.frame_flops(scene, (h, w), shaded_pixels=100) == pytest.approx(expected)


def test_report_html_opens_from_disk_with_charts_sorting_and_sliders(tiny_report):
    """report.html in a real browser (Debian's chromium; skipped without it): it asks
    for nothing past its own folder, its charts name their variants, a table sorts, a
    slider moves the edge between a variant and its reference."""
    import shutil

    sync_api = pytest.importorskip("playwright.sync_api")
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("the browser tests need Debian's chromium: apt-get install chromium")
    _, out = tiny_report
    page_file = out / "report.html"
    assert page_file.is_file()
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page()
        errors, requests = [], []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: requests.append(r.url))
        page.goto(page_file.as_uri())
        page.wait_for_load_state("load")
        titles = page.eval_on_selector_all("svg.chart circle title",
                                           "els => els.map(e => e.textContent)")
        assert any(t.startswith("flat: ") for t in titles) and len(titles) >= 4
        # a point links its variant's image
        link = page.get_attribute("svg.chart a", "href")
        assert (out / link).is_file()
        # the first scene table sorted by its time column, both ways
        table = page.locator("table").first
        times = "els => els.map(r => r.children[2].textContent)"
        table.locator("th").nth(2).click()
        up = table.locator("tbody tr").evaluate_all(times)
        table.locator("th").nth(2).click()
        down = table.locator("tbody tr").evaluate_all(times)
        assert [float(t) for t in up] == sorted(float(t) for t in up) and down == up[::-1]
        # the slider moves the edge between a variant and its reference
        over = page.locator(".comparer img.over").first
        before = over.evaluate("e => getComputedStyle(e).clipPath")
        page.locator(".comparer input[type=range]").first.fill("20")
        assert over.evaluate("e => getComputedStyle(e).clipPath") != before
        page.locator(".comparer select").first.select_option(label="flat")
        assert over.get_attribute("src").endswith("flat.png")
        browser.close()
    assert errors == []
    assert all(url.startswith(("file://", "data:")) for url in requests)


def test_edge_mask_marks_the_silhouette_and_what_lies_within_its_radius():
    from clraster.bench import metrics

    ids = -np.ones((12, 12), int)
    ids[4:8, 4:8] = 0
    depth = np.where(ids >= 0, 0.5, np.inf)
    mask = metrics.edge_mask(ids, depth, radius=2)
    assert mask[3:9, 3:9].all()  # both sides of the rim
    assert mask[1, 5] and not mask[0, 5] and not mask[11, 11]  # two pixels out, no wrap
    # a depth step inside the coverage is an edge too; a smooth ramp is not
    ids[:] = 0
    ramp = np.tile(np.linspace(0.2, 0.21, 12), (12, 1))
    assert not metrics.edge_mask(ids, ramp).any()
    ramp[:, 6:] += 0.05
    assert metrics.edge_mask(ids, ramp)[:, 4:8].all()
    image, truth = np.zeros((12, 12, 4)), np.zeros((12, 12, 4))
    image[0, 0, :3] = 1.0  # an error away from the edge counts only in the whole frame
    assert metrics.rmse(image, truth, mask) == 0.0 < metrics.rmse(image, truth)


@pytest.mark.parametrize("name, quick", [("bench.toml", False), ("bench.toml", True),
                                         ("bench_antialiasing.toml", False)])
def test_the_committed_config_loads_with_every_file_it_names(name, quick):
    """configs/bench.toml as `clraster bench` (and --quick) reads it, and its
    antialiasing subset: every scene and peer scene file there, quick's scenes among
    the full run's, and those load."""
    settings = config.load_config(ROOT / "configs" / name, quick=quick)
    assert settings.scenes and settings.peer_scenes
    named = [Path(settings.config_dir) / sc["file"]
             for sc in (*settings.scenes, *settings.peer_scenes)]
    for section in (settings.scaling, settings.batch, settings.transparency):
        if section:  # a subset may leave them out
            named.append(Path(settings.config_dir) / section["scene"])
    missing = [str(p) for p in named if not p.is_file()]
    assert not missing, missing
    if quick:
        assert [sc["name"] for sc in settings.scenes] == ["spot_textured", "grazing_plane"]
        for sc in settings.scenes:
            assert load_scene(Path(settings.config_dir) / sc["file"]).meshes


def test_the_antialiasing_subset_keeps_the_full_configs_group_and_settings():
    full = config.load_config(ROOT / "configs" / "bench.toml", quick=False)
    subset = config.load_config(ROOT / "configs" / "bench_antialiasing.toml", quick=False)
    assert subset.groups == {"spp": full.groups["spp"]}
    for name in ("resolution", "reference_spp", "runs", "threads", "peer_runs", "peer_msaa"):
        assert getattr(subset, name) == getattr(full, name), name
    assert set(subset.peer_resolutions) <= set(full.peer_resolutions)
    full_peers = {sc["name"]: sc for sc in full.peer_scenes}
    assert all(full_peers[sc["name"]] == sc for sc in subset.peer_scenes)


def test_peer_frames_alternate_for_the_runs_and_the_seconds():
    from clraster.bench.timing import MOST_RUNS_FACTOR, alternate

    calls = []

    class Bar:
        def update(self, n):
            calls.append(n)

    def ours():
        calls.append("ours")
        return SimpleNamespace(timings={"shade": 0.0})

    def theirs():
        calls.append("theirs")

    mine, peers, stages = alternate(ours, theirs, 3, 0.0, Bar())
    assert calls == ["ours", "theirs", 1] * 3  # alternating, no seconds to fill
    assert len(mine) == len(peers) == len(stages) == 3
    # frames that take no time fill a long span only up to the cap
    mine, peers, _ = alternate(ours, None, 2, 3600.0, Bar())
    assert len(mine) == MOST_RUNS_FACTOR * 2 and peers == []


def test_peer_row_gives_the_ratio_of_medians_and_of_each_pair():
    from clraster.bench.peer_section import times_row

    row = times_row([1.0, 2.0, 3.0], [6.0, 2.0, 3.0])
    assert row["ratio"] == pytest.approx(1.5)  # median 3 over median 2
    # each pair's ratio: 6, 1, 1 -> median 1, quartiles (exclusive) 1 and 6
    assert (row["paired_q1"], row["paired_ratio"], row["paired_q3"]) == (1.0, 1.0, 6.0)
    assert row["pairs"] == 3 and row["ours_min_ms"] == 1000.0
    assert "ratio" not in times_row([1.0], [])  # clraster alone: no peer figures
