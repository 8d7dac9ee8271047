"""The scene model: camera matrices against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import clraster as cr
from clraster.frame.vertex import to_clip


def test_camera_maps_target_to_centre_and_near_far_to_depth_range():
    cam = cr.Camera(eye=(1, 2, 3), target=(0, 0, 0), near=0.5, far=20)
    vp = cam.view_proj((2, 3))
    eye = np.array(cam.eye)
    forward = -eye / np.linalg.norm(eye)
    points = np.array([[0, 0, 0], eye + 0.5 * forward, eye + 20 * forward])
    clip = to_clip(points, vp)
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.allclose(ndc[:, :2], 0, atol=1e-12)
    assert np.allclose(ndc[1:, 2], [-1, 1])


def test_camera_field_of_view_and_aspect():
    cam = cr.Camera(eye=(0, 0, 0), target=(0, 0, -1), fov_y=90)
    clip = to_clip(np.array([[0, 1, -1], [2, 0, -1]]), cam.view_proj((1, 2)))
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


# ---------------------------------------------------------------------------
# Cameras as pipelines give them: OpenCV intrinsics and extrinsics, orthographic.

def random_rigid(rng: np.random.Generator) -> np.ndarray:
    """A world-to-camera [R | t] with the world origin in front of the camera."""
    import cv2

    rotation, _ = cv2.Rodrigues(rng.normal(size=3) * 0.6)
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rotation, [0.1, -0.2, 4.0]
    return m


def continuous_pixels(camera: cr.Camera, points: np.ndarray, resolution) -> np.ndarray:
    """Where clraster puts world points on the image, in continuous pixel coordinates
    (pixel centres at half-integers)."""
    h, w = resolution
    clip = to_clip(points, camera.view_proj(resolution))
    ndc = clip[:, :2] / clip[:, 3:]
    return np.column_stack([(ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h])


@pytest.mark.parametrize("skew", [0.0, 3.5])
def test_intrinsics_project_as_opencv_does(skew):
    import cv2

    rng = np.random.default_rng(7)
    resolution = (480, 640)
    K = np.array([[610.0, skew, 301.3], [0.0, 590.0, 255.8], [0.0, 0.0, 1.0]])  # off centre
    m = random_rigid(rng)
    camera = cr.Camera.from_intrinsics(K, resolution=resolution, world_to_camera=m)
    points = rng.uniform(-1, 1, (50, 3))
    # The pinhole model in closed form, K (R p + t) dehomogenized; cv2.projectPoints
    # agrees where there is no skew (it ignores K's skew entry).
    uvw = (points @ m[:3, :3].T + m[:3, 3]) @ K.T
    uv = uvw[:, :2] / uvw[:, 2:]
    if skew == 0:
        cv_uv, _ = cv2.projectPoints(points, cv2.Rodrigues(m[:3, :3])[0], m[:3, 3], K, None)
        assert np.allclose(cv_uv[:, 0], uv, atol=1e-9)
    # OpenCV's pixel centres are integers, clraster's half-integers
    assert np.allclose(continuous_pixels(camera, points, resolution) - 0.5, uv, atol=1e-6)
    assert np.allclose(camera.to_intrinsics(resolution), K, atol=1e-9)
    assert np.allclose(camera.world_to_camera, m, atol=1e-9)
    # at twice the resolution the intrinsics scale with the image
    doubled = camera.to_intrinsics((960, 1280))
    assert np.allclose(doubled[[0, 0, 1], [0, 1, 1]], 2 * K[[0, 0, 1], [0, 1, 1]])
    assert np.allclose(doubled[:2, 2], (K[:2, 2] + 0.5) * 2 - 0.5)


def test_a_point_projected_by_opencv_lands_in_pixel_round_u_round_v(ctx):
    import cv2

    rng = np.random.default_rng(3)
    resolution = (60, 80)
    K = np.array([[70.0, 0.0, 37.2], [0.0, 72.0, 31.9], [0.0, 0.0, 1.0]])
    m = random_rigid(rng)
    camera = cr.Camera.from_intrinsics(K, resolution=resolution, world_to_camera=m)
    corners = np.array([[-0.6, -0.5, 0.0], [0.7, -0.4, 0.1], [0.0, 0.8, -0.1]])
    uv = cv2.projectPoints(corners, cv2.Rodrigues(m[:3, :3])[0], m[:3, 3], K, None)[0][:, 0]
    mesh = cr.Mesh(cr.meshes.MeshData(corners, np.array([[0, 1, 2]])))
    frame = cr.render(ctx, cr.Scene((mesh,), camera=camera), resolution=resolution,
                      outputs=("tri_id",))
    # OpenCV's integer point (col, row) is the centre of pixel (col, row): inside the
    # projected triangle it must be covered; pixels within 0.01 px of an edge may go
    # either way (sub-pixel snapping to 1/256 px).
    cols, rows = np.meshgrid(np.arange(resolution[1]), np.arange(resolution[0]))
    q = np.stack([cols, rows], -1).astype(np.float64)
    def cross(a, b):
        return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]

    edge = [cross(uv[(i + 1) % 3] - uv[i], q - uv[i]) / np.linalg.norm(
        uv[(i + 1) % 3] - uv[i]) for i in range(3)]
    sign = np.sign(cross(uv[1] - uv[0], uv[2] - uv[0]))
    distance = np.min([sign * e for e in edge], axis=0)
    clear = np.abs(distance) > 0.01
    assert ((frame.tri_id == 0) == (distance > 0))[clear].all()
    assert (frame.tri_id == 0).sum() > 50  # the triangle is not a sliver


def test_default_camera_intrinsics_are_the_field_of_view():
    camera = cr.Camera(fov_y=60.0)
    K = camera.to_intrinsics((300, 400))
    f = 150 / np.tan(np.radians(30))
    assert np.allclose(K, [[f, 0, 199.5], [0, f, 149.5], [0, 0, 1]])


def test_orthographic_camera_keeps_sizes_at_every_depth():
    camera = cr.Camera(eye=(0, 0, 10), projection="orthographic", ortho_height=4.0)
    points = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, -5.0], [-2.0, 0.5, 3.0]])
    px = continuous_pixels(camera, points, (100, 200))
    # 4 world units over 100 rows: 25 px per unit, both axes, whatever the depth
    assert np.allclose(px, [[125, 25], [125, 25], [50, 37.5]])


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"K": np.eye(3), "world_to_camera": np.diag([2.0, 2, 2, 1])}, "rigid transform"),
    ({"K": [[1, 0, 0], [1, 1, 0], [0, 0, 1]]}, r"K: expected \[\[fx, s, cx\]"),
    ({"K": [[-5, 0, 0], [0, 1, 0], [0, 0, 1]]}, "fx: expected a finite number > 0"),
])
def test_intrinsics_reject_bad_matrices(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cr.Camera.from_intrinsics(resolution=(10, 10), **kwargs)


def test_scene_file_cameras_from_intrinsics_and_orthographic(tmp_path):
    mesh = '[[meshes]]\nprimitive = "box"\n'
    path = tmp_path / "cv.toml"
    path.write_text("[camera]\nintrinsics = { K = [[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], "
                    "[0.0, 0.0, 1.0]], width = 640, height = 480 }\nworld_to_camera = "
                    "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 5], [0, 0, 0, 1]]\nfar = 50.0\n"
                    + mesh)
    camera = cr.load_scene(path).camera
    assert np.allclose(camera.eye, [0, 0, -5]) and camera.far == 50.0
    assert np.allclose(camera.to_intrinsics((480, 640))[0], [500, 0, 319.5])
    path.write_text('[camera]\nprojection = "orthographic"\northo_height = 3.0\n' + mesh)
    assert cr.load_scene(path).camera.ortho_height == 3.0
    path.write_text("[camera]\nfov_y = 40.0\nintrinsics = { K = [[1, 0, 0], [0, 1, 0], "
                    "[0, 0, 1]], width = 4, height = 4 }\n" + mesh)
    with pytest.raises(ValueError, match="camera: 'fov_y' does not go with 'intrinsics'"):
        cr.load_scene(path)


def test_orbit_keeps_distance_and_elevation_and_starts_at_the_camera():
    camera = cr.Camera(eye=(0.0, 2.0, 4.0), target=(0.0, 1.0, 0.0))
    views = camera.orbit(8)
    assert len(views) == 8 and np.allclose(views[0].eye, camera.eye)
    offsets = np.array([v.eye for v in views]) - camera.target
    assert np.allclose(np.linalg.norm(offsets, axis=1), np.linalg.norm(np.subtract(
        camera.eye, camera.target)))
    assert np.allclose(offsets[:, 1], 1.0)  # the same height above the target
    assert np.allclose(offsets[4], [0, 1, -4])  # half way round
    high = camera.orbit(4, elevation=30.0)
    offset = np.subtract(high[1].eye, camera.target)
    assert np.isclose(np.degrees(np.arcsin(offset[1] / np.linalg.norm(offset))), 30.0)
    with pytest.raises(ValueError, match="elevation: 90.0 must lie strictly between"):
        camera.orbit(4, elevation=90.0)
