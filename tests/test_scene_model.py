"""The scene model: camera matrices against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster.frame.vertex import to_clip


def test_camera_maps_target_to_centre_and_near_far_to_depth_range():
    cam = cr.Camera(eye=(1, 2, 3), target=(0, 0, 0), near=0.5, far=20)
    vp = cam.view_proj(1.5)
    eye = np.array(cam.eye)
    forward = -eye / np.linalg.norm(eye)
    points = np.array([[0, 0, 0], eye + 0.5 * forward, eye + 20 * forward])
    clip = to_clip(points, vp)
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.allclose(ndc[:, :2], 0, atol=1e-12)
    assert np.allclose(ndc[1:, 2], [-1, 1])


def test_camera_field_of_view_and_aspect():
    cam = cr.Camera(eye=(0, 0, 0), target=(0, 0, -1), fov_y=90)
    clip = to_clip(np.array([[0, 1, -1], [2, 0, -1]]), cam.view_proj(2.0))
    assert np.allclose(clip[:, :2] / clip[:, 3:], [[0, 1], [1, 0]])


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"eye": (0, 0, 0), "target": (0, 0, 0)}, "eye and target must differ"),
    ({"eye": (0, 0, 1), "target": (0, 0, 0), "up": (0, 0, 1)}, "up must not be parallel"),
    ({"fov_y": 180}, "fov_y"),
    ({"near": 0}, "near < far"),
    ({"near": 2, "far": 1}, "near < far"),
])
def test_camera_rejects_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cr.Camera(**kwargs)
