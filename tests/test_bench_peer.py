"""The benchmark report: a tiny config run end to end, its pieces, and its honesty
when the peer is missing."""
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
    theirs = peer.LlvmpipeRenderer(gl, scene, resolution=(45, 80), shading=shading).render()
    ours = render(ctx, scene, resolution=(45, 80), shading=shading).color
    # Both rasterize with 8 sub-pixel bits and light in float32; only edge pixels whose
    # centre lies within rounding of an edge can differ.
    assert metrics.rmse(theirs, ours) < 1e-2
    assert np.median(np.abs(theirs - ours)) < 1e-5
