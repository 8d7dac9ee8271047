"""The benchmark's llvmpipe peer draws the scenes clraster draws, the way an expert
would: indexed, one program per variant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clraster.bench import peer

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(("name", "shading"), [("spot", "phong"), ("highlight", "gouraud"),
                                               ("spot", "flat")])
def test_llvmpipe_renders_the_same_scene(ctx, name, shading):
    """The peer draws what clraster draws: same camera, lights, materials, shading."""
    from clraster import load_scene, render
    from clraster.bench import metrics

    try:
        gl = peer.open_llvmpipe()
    except peer.PeerUnavailable as exc:  # then the benchmark reports it, as tested above
        assert "apt-get install" in str(exc)
        return
    scene = load_scene(ROOT / "configs" / "scenes" / f"{name}.toml")
    renderer = peer.LlvmpipeRenderer(gl, scene, resolution=(45, 80), shading=shading)
    theirs = renderer.render()
    frame = render(ctx, scene, resolution=(45, 80), shading=shading)
    ours = frame.color
    faces = sum(len(m.data.faces) for m in scene.meshes)
    if shading == "flat":  # flat needs each face's centroid and normal at its corners
        assert not renderer.indexed and renderer.vertex_count == 3 * faces
    else:  # smooth modes share vertices between faces through an index buffer
        assert renderer.indexed and renderer.vertex_count < 3 * faces
    covered = frame.tri_id >= 0
    # Depth is read back as clraster returns it; both are window z in [0, 1].
    assert np.median(np.abs(renderer.depth[covered] - frame.depth[covered])) < 1e-5
    # Both rasterize with 8 sub-pixel bits and light in float32; only edge pixels whose
    # centre lies within rounding of an edge can differ.
    assert metrics.rmse(theirs, ours) < 1e-2
    assert np.median(np.abs(theirs - ours)) < 1e-5


def test_llvmpipe_multisamples_as_clraster_does(ctx):
    """GL's MSAA 4x on llvmpipe: edge pixels take fractions of the samples, as clraster's
    msaa=4 does (the same standard positions: the same coverage, within rounding)."""
    from clraster import load_scene, render

    try:
        gl = peer.open_llvmpipe()
    except peer.PeerUnavailable as exc:
        assert "apt-get install" in str(exc)
        return
    scene = load_scene(ROOT / "configs" / "scenes" / "spot.toml")
    renderer = peer.LlvmpipeRenderer(gl, scene, resolution=(45, 80), shading="phong",
                                     samples=4)
    theirs = renderer.render()
    ours = render(ctx, scene, resolution=(45, 80), msaa=4).color
    levels = np.unique(np.round(theirs[..., 3] * 4))
    assert list(levels) == [0, 1, 2, 3, 4]
    # coverage: the share of pixels whose alpha differs (a sample within rounding of an
    # edge) is small
    assert np.mean(np.abs(theirs[..., 3] - ours[..., 3]) > 1e-3) < 0.02
    with pytest.raises(ValueError, match="samples"):
        peer.LlvmpipeRenderer(gl, scene, resolution=(8, 8), shading="phong", samples=64)
