"""The differential harness against the float64 oracle: every path of the pipeline,
every raster form (stamps of 4, 8 and 16 pixels, the per-pixel kernel, tile sizes 4
to 128), judged pixel by pixel where the oracle says the answer is decided."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster import conformance, reference
from clraster.conformance.harness import SNAP_MARGIN_PX, judge, oracle, raster_case
from clraster.frame.clip import _all_inside
from clraster.frame.vertex import DEVICE_PROJECTION_MIN_VERTICES

# Issue 21: a triangle crossing the eye plane whose clipped piece reaches 2^16 pixels
# off-screen; a depth plane through that far vertex lost the visible part's depth.
ISSUE_21_TRIANGLE = np.array([[2.833169, 1.93515, 2.7630553, -1.5435148],
                              [-1.0189475, -0.18114403, 1.1337404, 1.5736946],
                              [2.8995135, 1.9822989, 2.903492, 1.8923064]], np.float32)

# Every form (24) meets 50 cases; every path is drawn at least once and by its weight
# (seed 21: the mesh paths 10 to 14 times, mesh-device once, the others 31 to 129);
# about 45 s on 2 cores. The benchmark's report runs 100,000.
CI_CASES = 1200
CI_SEED = 21


@pytest.fixture(scope="module")
def forms(ctx) -> conformance.FormContexts:
    return conformance.FormContexts(ctx)


@pytest.mark.parametrize("form", conformance.FORMS, ids=lambda f: f.name)
def test_issue_21_near_plane_triangle_on_every_form(forms, form):
    case = conformance.RasterCase("issue-21", 0, (64, 80), clip=ISSUE_21_TRIANGLE,
                                  faces=np.array([[0, 1, 2]], np.int32))
    ref = oracle(case)
    assert (ref.tri_id == 0).sum() == 28
    tri_id, bary, depth = raster_case(forms[form], case, form.tile_size)
    assert (tri_id == 0).sum() == 28
    assert np.array_equal(tri_id[ref.decided], ref.tri_id[ref.decided])
    verdict = judge(case, form, (tri_id, bary, depth), ref)
    assert verdict.ok, verdict


def test_every_path_on_every_form_matches_the_oracle(forms):
    verdicts = list(conformance.run_cases(forms, conformance.draw_cases(CI_CASES, CI_SEED)))
    assert {v.path for v in verdicts} == set(conformance.PATHS)
    assert {v.form for v in verdicts} == {f.name for f in conformance.FORMS}
    failures = [v for v in verdicts if not v.ok]
    assert not failures, "\n".join(v.replay() + f"  # {v}" for v in failures[:10])
    for summary in conformance.summarize(verdicts):
        # each path judged on many pixel centres, covered ones among them
        assert summary.judged > 20 * summary.cases, summary


def test_the_judge_fails_a_wrong_raster(forms):
    """The harness can fail: one pixel's id, a weight or a depth moved past its
    bound is a failure."""
    case = conformance.make_case("inside", 3)
    form = conformance.FORMS[0]
    ref = oracle(case)
    tri_id, bary, depth = raster_case(forms[form], case, form.tile_size)
    assert judge(case, form, (tri_id, bary, depth), ref).ok
    covered = np.argwhere(ref.decided & (ref.tri_id >= 0))
    assert len(covered)
    y, x = covered[len(covered) // 2]
    wrong_id = tri_id.copy()
    wrong_id[y, x] = -1
    assert judge(case, form, (wrong_id, bary, depth), ref).id_mismatches == 1
    wrong_depth = depth.copy()
    wrong_depth[y, x] += 2 * ref.depth_bound[y, x]
    assert not judge(case, form, (tri_id, bary, wrong_depth), ref).ok
    wrong_bary = bary.copy()
    wrong_bary[y, x, 0] += 2 * ref.bary_bound[y, x]
    assert not judge(case, form, (tri_id, wrong_bary, depth), ref).ok


def test_cases_replay_from_their_seed():
    for path in conformance.PATHS:
        a, b = conformance.make_case(path, 77), conformance.make_case(path, 77)
        if a.scene is None:
            assert np.array_equal(a.clip, b.clip) and np.array_equal(a.faces, b.faces)
        else:
            assert np.array_equal(a.scene.meshes[0].data.vertices,
                                  b.scene.meshes[0].data.vertices)
            assert a.scene.camera == b.scene.camera
    assert conformance.draw_cases(50, 1) == conformance.draw_cases(50, 1)


def test_mesh_device_cases_take_the_device_vertex_path():
    """Enough vertices, all inside the clip planes: project_on_device's conditions."""
    for seed in range(3):
        case = conformance.make_case("mesh-device", seed)
        clip, _ = conformance.harness.case_geometry(case)
        assert len(clip) >= DEVICE_PROJECTION_MIN_VERTICES
        assert _all_inside(clip, *case.resolution)


def test_near_plane_cases_cross_the_near_plane_or_the_eye():
    for path, count in (("near-1", 1), ("near-2", 2)):
        case = conformance.make_case(path, 5)
        tris = case.clip.reshape(-1, 3, 4).astype(np.float64)
        outside = (tris[..., 2] < -tris[..., 3]) | (tris[..., 3] <= 0)
        assert (outside.sum(axis=1) == count).all()


def test_margins_leave_only_pixels_near_edges_undecided():
    """A triangle with vertices on pixel corners: the undecided pixel centres are
    those within SNAP_MARGIN_PX of its edges (here: none lie so close), so every
    pixel is judged."""
    res = (16, 16)
    pos = np.array([[-0.75, -0.75, 0, 1], [0.75, -0.75, 0, 1], [0.0, 0.75, 0, 1]], np.float32)
    ref = reference.rasterize(pos, [[0, 1, 2]], res, snap_px=SNAP_MARGIN_PX)
    assert ref.decided.all()
    # an edge a quarter of the margin beside column 3's pixel centres (x = 3.5)
    x = 3.5 + SNAP_MARGIN_PX / 4
    pixels = np.array([[x, 1.0], [12.0, 8.0], [x, 15.0]])
    pos = np.column_stack([pixels[:, 0] / 8 - 1, 1 - pixels[:, 1] / 8, np.zeros(3),
                           np.ones(3)]).astype(np.float32)
    ref = reference.rasterize(pos, [[0, 1, 2]], res, snap_px=SNAP_MARGIN_PX)
    assert not ref.decided[2:14, 3].any() and ref.decided[:, :3].all()
    assert (ref.tri_id[2:14, 3] < 0).all()  # outside by a hair: not judged either way


def test_rasterize_on_the_per_pixel_kernel_matches_stamps(ctx):
    """The two kernels agree bit for bit on a near-plane case (depth as well)."""
    case = conformance.make_case("near-2", 11)
    a = cr.rasterize(conformance.FormContexts(ctx)[conformance.FORMS[-1]], case.clip,
                     case.faces, case.resolution)
    b = cr.rasterize(conformance.FormContexts(ctx)[conformance.FORMS[6]], case.clip,
                     case.faces, case.resolution)
    assert np.array_equal(a.tri_id, b.tri_id) and np.array_equal(a.depth, b.depth) \
        and np.array_equal(a.bary, b.bary)


def test_check_passes_on_this_device(ctx):
    from clraster.conformance import selfcheck

    results = selfcheck.run_check(ctx, quick=True)
    assert {r.group for r in results} == {"fill rule", "raster", "vertex kernel", "sampler",
                                          "shading"}
    assert {r.name for r in results if r.group == "raster"} == set(conformance.PATHS)
    failed = [r.line() for r in results if not r.passed]
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize("passed", [True, False])
def test_check_command_prints_each_case_and_exits_0_only_if_all_pass(monkeypatch, capsys,
                                                                    passed):
    from clraster.cli import main
    from clraster.conformance import selfcheck

    canned = [selfcheck.CheckResult("fill rule", "shared edges", True, 0, 0, "ok"),
              selfcheck.CheckResult("sampler", "bilinear", passed, 3e-5, 2e-5, "500 lookups")]

    def fake(ctx, *, quick, on_result):
        for r in canned:
            on_result(r)
        return canned

    monkeypatch.setattr(selfcheck, "run_check", fake)
    assert main(["check", "--quick"]) == (0 if passed else 1)
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("PASS  fill rule: shared edges")
    assert out[2].startswith(("PASS" if passed else "FAIL") + "  sampler: bilinear")
    assert out[-1].startswith(f"clraster check: {1 + passed} passed, {1 - passed} failed on ")


def test_info_names_the_check_command(capsys):
    from clraster.cli import main

    assert main(["info"]) == 0
    assert "clraster check" in capsys.readouterr().out


def test_bench_section_counts_by_path_and_lists_failures():
    from clraster.bench import conformance as section

    result = section.run_section(len(conformance.PATHS), 4)
    assert {p["path"] for p in result["paths"]} == set(conformance.PATHS)
    assert sum(p["cases"] for p in result["paths"]) == len(conformance.PATHS)
    assert result["failures"] == [] and result["seed"] == 4
    text = "\n".join(section.markdown(result))
    assert "0 failing cases" in text and "| near-1 | 1 | 0 |" in text
    broken = dict(result, failures=["clraster.conformance.run_case(ctx, ...)"])
    assert "- `clraster.conformance.run_case(ctx, ...)`" in "\n".join(section.markdown(broken))
