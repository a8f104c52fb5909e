"""The renderer agrees with the camera model, is deterministic, and fails clearly without EGL."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tubeaug.bench.render import sample_states
from tubeaug.errors import ConfigError
from tubeaug.experiments.sheets import render_along_reference
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses, project
from tubeaug.vision.render.base import ViewRenderer
from tubeaug.vision.render.pool import RendererPool
from tubeaug.vision.render.renderer import EGLUnavailableError, Renderer
from tubeaug.vision.sheets import contact_sheet, render_single
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import World, WorldConfig

# states inside the flight box with tilts up to 0.6 rad (walls and floor in view)
random_states = sample_states


def marker_world(center: tuple[float, float, float], size: float) -> World:
    """A single black square (vertex colour 0) of side ``size`` [m] on the plane z = center[2]."""
    c = np.asarray(center, dtype=np.float32)
    h = size / 2
    verts = (c + np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])).astype(np.float32)
    return World(verts, np.array([[0, 1, 2], [0, 2, 3]], np.int32), np.zeros((4, 2), np.float32),
                 np.full(4, -1, np.int32), np.zeros(4, np.float32), (), "marker")


@pytest.fixture(scope="module")
def room() -> Iterator[Renderer]:
    with Renderer(WorldConfig()) as r:
        yield r


@pytest.mark.parametrize("state", [[0.3, -0.2, 1.5, 0, 0, 0, 0.0, 0.0],
                                   [0.0, 0.4, 1.2, 0, 0, 0, 0.25, -0.35]])
def test_rendered_marker_appears_at_the_projected_pixel(state: list[float]) -> None:
    cam = CameraConfig(width=128, height=128)
    center = (0.6, -0.1, 0.0)
    x = np.array([state])
    with Renderer(marker_world(center, 0.2), cam) as r:
        img = r.render_states(x)[0]
    dark = np.argwhere(img < 128)
    assert len(dark) > 20 and np.all(img[img >= 128] == 255)  # white where there is no surface
    measured = dark[:, ::-1].mean(axis=0)  # (u, v) = (column, row)
    predicted, _ = project(np.array(center), camera_poses(x[0], cam), cam)
    assert np.linalg.norm(measured - predicted) <= 1.0


def test_moving_the_camera_shifts_the_floor_by_the_predicted_pixels(room: Renderer) -> None:
    from skimage.registration import phase_cross_correlation

    cam = room.camera
    dx, dy, h = 0.25, -0.15, 1.5
    x = np.array([[0.0, 0.0, h, 0, 0, 0, 0, 0], [dx, dy, h, 0, 0, 0, 0, 0]])
    a, b = room.render_states(x).astype(float)
    shift, _, _ = phase_cross_correlation(b, a, upsample_factor=20)  # (rows, cols), b ~ a moved
    # +x is up the image and +y to its left: moving the camera by +d moves the floor down/right
    predicted = np.array([cam.focal_px * dx / h, cam.focal_px * dy / h])
    np.testing.assert_allclose(shift, predicted, atol=0.3)


def test_same_pose_gives_identical_bytes(room: Renderer) -> None:
    x = random_states(16, seed=1)
    assert room.render_states(x).tobytes() == room.render_states(x).tobytes()


def test_batch_size_does_not_change_the_images(room: Renderer) -> None:
    x = random_states(40, seed=2)
    ref = room.render_states(x).astype(int)
    for size in (1, 3, 17):
        parts = [room.render_states(x[s:s + size]) for s in range(0, len(x), size)]
        diff = np.abs(np.concatenate(parts).astype(int) - ref)
        assert diff.max() <= 1
        if room.layout == "layers":  # every view at the same window position: exact
            assert diff.max() == 0


def test_tiled_layout_agrees_and_tiles_do_not_bleed() -> None:
    x = random_states(12, seed=3)
    x[1::2, 0] += 100.0  # every other view sees no surface at all
    with Renderer(WorldConfig(), layout="tiles", max_batch=8) as tiles, \
            Renderer(WorldConfig(), layout="layers") as layers:
        a = tiles.render_states(x).astype(int)
        b = layers.render_states(x).astype(int)
    assert np.all(a[1::2] == 255)
    # equal up to rounding: one grey level, and a rare edge pixel between two surfaces
    assert np.mean(np.abs(a - b) <= 1) > 0.999


def test_render_states_is_render_of_camera_poses(room: Renderer) -> None:
    x = random_states(5, seed=4)
    np.testing.assert_array_equal(room.render_states(x),
                                  room.render(camera_poses(x, room.camera)))


def test_large_meshes_are_culled_without_changing_the_image() -> None:
    # the room's floor texture on a 10 x 6 m floor cut into 8,000 triangles (over the threshold)
    floor = build_world(WorldConfig()).textures[0]
    nx, ny = 80, 50
    gx, gy = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="ij")
    verts = np.stack([-5 + 10 * gx.ravel(), -3 + 6 * gy.ravel(), np.zeros(gx.size)], -1)
    idx = np.arange(gx.size).reshape(nx + 1, ny + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    big = World(verts, faces, np.stack([gx.ravel(), gy.ravel()], -1), np.zeros(gx.size),
                np.ones(gx.size), (floor,))
    assert big.n_triangles == 8000
    x = random_states(6, seed=5)
    x[:, 6:] *= 0.3
    with Renderer(big, cull_min_triangles=1000) as culled, \
            Renderer(big, cull_cell_m=0.0) as full:
        assert culled._cells is not None and full._cells is None
        np.testing.assert_array_equal(culled.render_states(x), full.render_states(x))


def test_pool_matches_one_renderer_in_order(room: Renderer) -> None:
    x = random_states(50, seed=6)
    assert isinstance(room, ViewRenderer)
    with RendererPool(room.world, room.camera, workers=2, chunk=16) as pool:
        assert isinstance(pool, ViewRenderer)
        np.testing.assert_array_equal(pool.render_states(x), room.render_states(x))


def test_pool_relays_a_worker_start_failure(room: Renderer) -> None:
    with pytest.raises(EGLUnavailableError, match="renderer.device_index"):
        RendererPool(room.world, room.camera, workers=1, device_index=99)


def test_missing_egl_names_the_debian_packages(monkeypatch: pytest.MonkeyPatch) -> None:
    import moderngl

    def fail(**kwargs: object) -> None:
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    with pytest.raises(EGLUnavailableError) as info:
        Renderer(marker_world((0, 0, 0), 1.0))
    message = str(info.value)
    assert all(p in message for p in ("libegl1", "libegl-mesa0", "libgl1-mesa-dri"))
    assert isinstance(info.value, ConfigError)


def test_bad_world_fails_before_any_rendering(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    import moderngl

    def never(**kwargs: object) -> None:
        raise AssertionError("a GL context was opened for a bad world")

    monkeypatch.setattr(moderngl, "create_standalone_context", never)
    with pytest.raises(ConfigError, match="does not exist"):
        Renderer(WorldConfig(source=str(tmp_path / "nope.obj")))


def test_bad_poses_are_refused(room: Renderer) -> None:
    with pytest.raises(ConfigError, match="poses"):
        room.render(np.eye(4))
    with pytest.raises(ConfigError, match="poses"):
        room.render(np.full((1, 4, 4), np.nan))
    with pytest.raises(ConfigError, match="states"):
        room.render_states(np.zeros((2, 7)))


def test_single_view_png_and_contact_sheet(room: Renderer, tmp_path: Path) -> None:
    state = [1.0, -0.5, 1.5, 0, 0, 0, 0.1, 0.0]
    img = render_single(room, state, out=tmp_path / "view.png")
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "view.png")), img)
    np.testing.assert_array_equal(img, room.render_states(np.array([state]))[0])
    images, labels = render_along_reference(room, n=8)
    assert images.shape == (8, 64, 64) and len(labels) == 8
    # consecutive views along the figure-eight differ (the vehicle moves ~1 m between them)
    assert all(np.abs(images[i].astype(int) - images[i + 1]).mean() > 10 for i in range(7))
    sheet = contact_sheet(images, labels, cols=4, scale=2)
    assert sheet.size == (4 * (128 + 4) + 4, 2 * (128 + 12 + 4) + 4)
    with pytest.raises(ConfigError, match="state"):
        render_single(room, [0.0] * 7)


@pytest.mark.slow
def test_bench_render_reports_every_key() -> None:
    from tubeaug.bench import render as bench

    out = bench.run(n_views=64, repeats=1, n_single=8, n_pybullet=8)
    for key in ("images_per_s_64_single", "images_per_s_64_batched", "images_per_s_64_pooled",
                "images_per_s_128_batched", "images_per_s_128_pooled",
                "pybullet_images_per_s_64", "speedup_vs_pybullet"):
        assert out[key] > 0
    assert out["ncc_vs_pybullet_64"] > 0.5  # pybullet drew the same scene, the same way up
