"""Facts about the pinhole camera: intrinsics, mounting, projection and the GL conversion."""

from __future__ import annotations

import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.vision.camera.pinhole import (
    T_BC_DOWNWARD,
    CameraConfig,
    camera_poses,
    clip_from_camera,
    clip_from_world,
    invert_rigid,
    opengl_matrices,
    project,
)


def hover(x: float = 0.0, y: float = 0.0, z: float = 1.5, roll: float = 0.0,
          pitch: float = 0.0) -> np.ndarray:
    return np.array([x, y, z, 0.0, 0.0, 0.0, roll, pitch])


def test_intrinsics_follow_from_fov_and_resolution() -> None:
    cam = CameraConfig()
    f = 32.0 / np.tan(np.radians(50.0))
    np.testing.assert_allclose(cam.intrinsics, [[f, 0, 31.5], [0, f, 31.5], [0, 0, 1]])
    # the image border (u = -0.5 and u = W - 0.5) sits at +-fov/2
    half = np.degrees(np.arctan((cam.width / 2) / cam.focal_px))
    assert half == pytest.approx(50.0)
    assert cam.with_size(128).focal_px == pytest.approx(2 * f)


def test_downward_mounting_axes() -> None:
    t_ic = camera_poses(hover(1.0, 2.0, 1.5), CameraConfig())
    r = t_ic[:3, :3]
    np.testing.assert_allclose(r[:, 2], [0, 0, -1], atol=1e-12)  # optical axis down
    np.testing.assert_allclose(r[:, 0], [0, -1, 0], atol=1e-12)  # image right = world -y
    np.testing.assert_allclose(r[:, 1], [-1, 0, 0], atol=1e-12)  # image down = world -x
    np.testing.assert_allclose(t_ic[:3, 3], [1.0, 2.0, 1.5])
    assert np.linalg.det(np.asarray(T_BC_DOWNWARD)[:3, :3]) == pytest.approx(1.0)


def test_known_world_points_project_to_predicted_pixels() -> None:
    cam = CameraConfig()
    f, c = cam.focal_px, 31.5
    t_ic = camera_poses(hover(1.0, 2.0, 1.5), cam)
    pts = np.array([[1.0, 2.0, 0.0], [1.3, 2.0, 0.0], [1.0, 2.4, 0.0], [0.5, 1.5, 0.5]])
    uv, depth = project(pts, t_ic, cam)
    expected = np.array([[c, c], [c, c - f * 0.3 / 1.5], [c - f * 0.4 / 1.5, c],
                         [c + f * 0.5 / 1.0, c + f * 0.5 / 1.0]])
    np.testing.assert_allclose(uv, expected, atol=1e-9)
    np.testing.assert_allclose(depth, [1.5, 1.5, 1.5, 1.0])


def test_pitch_tilts_the_optical_axis_backwards() -> None:
    # positive pitch tilts thrust towards +x, so the downward camera looks towards -x
    cam = CameraConfig()
    theta, h = 0.3, 1.5
    t_ic = camera_poses(hover(0.0, 0.0, h, pitch=theta), cam)
    hit = np.array([-h * np.tan(theta), 0.0, 0.0])
    uv, _ = project(hit, t_ic, cam)
    np.testing.assert_allclose(uv, [31.5, 31.5], atol=1e-9)


def test_clip_matrix_puts_pixels_at_gl_window_coordinates() -> None:
    cam = CameraConfig(width=64, height=48, fov_deg=80.0)
    rng = np.random.default_rng(0)
    t_ic = camera_poses(hover(0.2, -0.3, 2.0, 0.2, -0.1), cam)
    pts = rng.uniform([-1, -1, 0], [1, 1, 0.5], size=(50, 3))
    uv, depth = project(pts, t_ic, cam)
    clip = np.c_[pts, np.ones(50)] @ clip_from_world(t_ic, cam).T
    ndc = clip[:, :3] / clip[:, 3:]
    np.testing.assert_allclose((ndc[:, 0] + 1) / 2 * cam.width, uv[:, 0] + 0.5, atol=1e-9)
    np.testing.assert_allclose((ndc[:, 1] + 1) / 2 * cam.height, uv[:, 1] + 0.5, atol=1e-9)
    np.testing.assert_allclose(clip[:, 3], depth)
    # depth range: near -> -1, far -> +1
    p = clip_from_camera(cam)
    for z, want in ((cam.near, -1.0), (cam.far, 1.0)):
        c = p @ np.array([0.0, 0.0, z, 1.0])
        assert c[2] / c[3] == pytest.approx(want)


def test_opengl_split_matches_clip_matrix() -> None:
    cam = CameraConfig()
    t_ic = camera_poses(hover(1.0, -1.0, 1.2, 0.1, 0.2), cam)
    view, proj = opengl_matrices(t_ic, cam)
    np.testing.assert_allclose(proj @ view, clip_from_world(t_ic, cam), atol=1e-12)
    # GL camera looks down its -z axis: a point on the optical axis has negative z
    ahead = t_ic @ np.array([0.0, 0.0, 1.0, 1.0])
    assert (view @ ahead)[2] == pytest.approx(-1.0)


def test_invert_rigid() -> None:
    cam = CameraConfig()
    t = camera_poses(np.array([hover(1, 2, 3, 0.3, -0.2), hover(-1, 0, 1, -0.5, 0.1)]), cam)
    np.testing.assert_allclose(invert_rigid(t) @ t, np.broadcast_to(np.eye(4), t.shape),
                               atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"fov_deg": 0.0}, "camera.fov_deg"),
        ({"fov_deg": 180.0}, "camera.fov_deg"),
        ({"fov_deg": -10.0}, "camera.fov_deg"),
        ({"fov_deg": 240.0}, "camera.fov_deg"),
        ({"width": 0}, "camera.width"),
        ({"height": 0}, "camera.height"),
        ({"width": 64.5}, "camera.width"),
        ({"near": 0.0}, "camera.near"),
        ({"far": 0.005}, "camera.far"),
        ({"T_BC": ((2, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))}, "camera.T_BC"),
        ({"T_BC": ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, -1, 0), (0, 0, 0, 1))}, "camera.T_BC"),
        ({"T_BC": ((1, 0, 0), (0, 1, 0), (0, 0, 1))}, "camera.T_BC"),
    ],
)
def test_bad_camera_config_names_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        CameraConfig(**kwargs)
    assert info.value.field == field
    assert field in str(info.value)
