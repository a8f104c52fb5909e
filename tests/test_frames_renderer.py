"""Views rendered from the demonstration's own frames (tubeaug.reconstruction.frames.renderer).

Facts checked: with the true room as the "reconstruction" and frames rendered from it at known
poses, warped views reproduce the true room's own renders of nearby poses (a small grey-level
error, far below a degraded mesh's, at the same sharpness); the output is byte-identical for
equal inputs whatever the batch, chunk or thread count; a pose no frame covers is refused naming
it (or filled on request); a point hidden behind another surface in a frame is never taken from
that frame; inconsistent frames are refused; the loader reads what a reconstruction folder holds.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tubeaug.errors import ConfigError
from tubeaug.reconstruction.frames.folder import colmap_intrinsics, load_frame_renderer, read_frames
from tubeaug.reconstruction.frames.renderer import FrameRenderConfig, FrameRenderer, FrameSet
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj
from tubeaug.vision.worlds.world import Degradation, World, WorldConfig, concatenate, textured_quad

POLICY = CameraConfig()
#: The demonstration camera: 320 x 240, the policy's vertical field of view (as the main job's).
DEMO = CameraConfig(math.degrees(2 * math.atan(math.tan(math.radians(50.0)) * 4 / 3)), 320, 240)


def _states(x: np.ndarray, y: np.ndarray, z: np.ndarray, tilt: np.ndarray | None = None
            ) -> np.ndarray:
    s = np.zeros((len(x), 8))
    s[:, 0], s[:, 1], s[:, 2] = x, y, z
    if tilt is not None:
        s[:, 6:8] = tilt
    return s


@pytest.fixture(scope="module")
def room() -> World:
    return build_world(WorldConfig())


@pytest.fixture(scope="module")
def frames(room: World) -> FrameSet:
    """Five frames of the true room along x at 1.5 m, as a demonstration would see it."""
    xs = np.linspace(-0.8, 0.8, 5)
    st = _states(xs, 0.2 * np.sin(2 * xs), np.full(5, 1.5), np.full((5, 2), 0.02))
    with Renderer(room, DEMO) as r:
        images = r.render_states(st)
    return FrameSet(images, DEMO.intrinsics, camera_poses(st, DEMO))


@pytest.fixture(scope="module")
def warped(room: World, frames: FrameSet) -> Iterator[FrameRenderer]:
    with FrameRenderer(room, frames, POLICY) as fr:
        yield fr


def _near_states(n: int, seed: int) -> np.ndarray:
    """Tube-sample-like states near the frames: +-0.2 m, +-0.05 rad."""
    rng = np.random.default_rng(seed)
    return _states(rng.uniform(-0.6, 0.6, n), rng.uniform(-0.2, 0.3, n),
                   1.5 + rng.uniform(-0.2, 0.2, n), rng.uniform(-0.05, 0.05, (n, 2)))


def _sharpness(images: np.ndarray) -> float:
    return float(np.abs(np.diff(images.astype(float), axis=2)).mean())


def test_warped_views_reproduce_the_true_room(room: World, frames: FrameSet,
                                              warped: FrameRenderer) -> None:
    x = _near_states(48, 1)
    with Renderer(room, POLICY) as r:
        truth = r.render_states(x).astype(float)
    blurred = WorldConfig(degrade=Degradation(blur_m=0.04))
    with Renderer(build_world(blurred), POLICY) as r:
        degraded = r.render_states(x).astype(float)
    views = warped.render_views(camera_poses(x, POLICY))
    mae = float(np.abs(views.images - truth).mean())
    mae_degraded = float(np.abs(degraded - truth).mean())
    # measured: 2.15 grey levels (the GL renderer with and without 4x anisotropic filtering
    # differs by 1.9) against 4.7 for the texture blurred by 4 cm
    assert mae < 3.0
    assert mae < 0.6 * mae_degraded
    # prefiltered to the policy resolution: as sharp as the true room's own 64 x 64 views
    # (measured 0.96); bilinear from the full-resolution frames alone aliases (measured 1.67,
    # error 7.2)
    assert 0.9 < _sharpness(views.images) / _sharpness(truth) < 1.1
    with FrameRenderer(room, frames, POLICY, FrameRenderConfig(levels=0)) as plain:
        aliased = plain.render_states(x)
    assert _sharpness(aliased) / _sharpness(truth) > 1.3
    assert float(np.abs(aliased - truth).mean()) > 2 * mae
    assert views.stats.frame_fraction > 0.98
    assert views.stats.views == 48 and views.stats.pixels == 48 * 64 * 64
    assert views.from_frames.mean() == pytest.approx(views.stats.frame_fraction)


def test_same_inputs_give_identical_bytes_whatever_the_batching(room: World, frames: FrameSet,
                                                                 warped: FrameRenderer) -> None:
    x = _near_states(20, 2)
    first = warped.render_states(x)
    assert np.array_equal(first, warped.render_states(x))
    cfg = FrameRenderConfig(chunk=3, threads=2)
    with FrameRenderer(room, frames, POLICY, cfg) as other:
        assert np.array_equal(first, other.render_states(x))
        one_by_one = np.concatenate([other.render_states(x[i:i + 1]) for i in range(len(x))])
    assert np.array_equal(first, one_by_one)


def test_a_pose_no_frame_covers_is_refused_naming_it(room: World, frames: FrameSet,
                                                      warped: FrameRenderer) -> None:
    x = np.concatenate([_near_states(2, 3), _states(np.array([4.5]), np.array([-2.5]),
                                                     np.array([0.6]))])
    with pytest.raises(ConfigError) as err:
        warped.render_states(x)
    msg = str(err.value)
    assert "pose 2" in msg and "x = 4.50, y = -2.50, z = 0.60" in msg
    assert "on_uncovered='fill'" in msg
    with FrameRenderer(room, frames, POLICY, FrameRenderConfig(on_uncovered="fill")) as fr:
        views = fr.render_views(camera_poses(x, POLICY))
    assert views.stats.uncovered_views == 1
    assert not views.from_frames[2].any() and views.from_frames[:2].mean() > 0.9
    with Renderer(room, POLICY) as r:  # the fill: the mesh's own texture
        assert np.array_equal(views.images[2], r.render_states(x[2:])[0])


def _occlusion_scene() -> World:
    """A floor (grey 120) and, 1 m above the origin, a 0.4 m square (grey 60)."""
    floor = textured_quad(np.array([-3.0, -3.0, 0.0]), np.array([6.0, 0, 0]),
                          np.array([0, 6.0, 0]), np.full((8, 8), 120, np.uint8))
    block = textured_quad(np.array([-0.2, -0.2, 1.0]), np.array([0.4, 0, 0]),
                          np.array([0, 0.4, 0]), np.full((8, 8), 60, np.uint8))
    return concatenate([floor, block], "occlusion")


def test_a_point_hidden_in_a_frame_is_not_taken_from_it() -> None:
    scene = _occlusion_scene()
    cams = _states(np.array([0.0, 1.5]), np.zeros(2), np.full(2, 2.0))
    # frame A above the square (every pixel 40), frame B beside it (every pixel 200): the floor
    # within 0.4 m of the origin is hidden behind the square in A, seen in B
    images = np.stack([np.full((240, 320), 40, np.uint8), np.full((240, 320), 200, np.uint8)])
    both = FrameSet(images, DEMO.intrinsics, camera_poses(cams, DEMO))
    view = _states(np.zeros(1), np.zeros(1), np.array([0.8]))  # below the square
    ray = np.linalg.inv(POLICY.intrinsics) @ np.stack(
        [*np.meshgrid(np.arange(64.0), np.arange(64.0)), np.ones((64, 64))]).reshape(3, -1)
    floor = (camera_poses(view, POLICY)[0, :3, :3] @ ray * 0.8).reshape(3, 64, 64)
    hidden = (np.abs(floor[0]) < 0.35) & (np.abs(floor[1]) < 0.35)
    seen_by_a = (np.abs(floor[0]) > 0.45) | (np.abs(floor[1]) > 0.45)
    with FrameRenderer(scene, both, POLICY) as fr:
        img = fr.render_states(view)[0]
    assert hidden.sum() > 300
    assert np.all(img[hidden] == 200)  # from B alone
    assert np.all(img[seen_by_a] < 200)  # A is blended in where it sees the floor
    only_a = FrameSet(images[:1], DEMO.intrinsics, camera_poses(cams[:1], DEMO))
    with FrameRenderer(scene, only_a, POLICY) as fr:
        views = fr.render_views(camera_poses(view, POLICY))
    assert np.all(views.images[0][hidden] == 120)  # the fill (the floor's texture), not A's 40
    assert not views.from_frames[0][hidden].any()
    assert np.all(views.images[0][seen_by_a] == 40)
    assert views.stats.filled == int((~views.from_frames[0]).sum()) > 0


def test_inconsistent_frames_are_refused(frames: FrameSet, room: World) -> None:
    k, poses, images = frames.intrinsics, frames.poses, frames.images
    with pytest.raises(ConfigError, match="frames.poses.*shape"):
        FrameSet(images, k, poses[:3])
    with pytest.raises(ConfigError, match="frames.intrinsics"):
        FrameSet(images, k[:2], poses)
    with pytest.raises(ConfigError, match="frames.images.*uint8"):
        FrameSet(images.astype(float), k, poses)
    with pytest.raises(ConfigError, match="frames.images"):
        FrameSet(images[0], k, poses[:1])
    skew = poses.copy()
    skew[2, :3, :3] *= 1.1
    with pytest.raises(ConfigError, match="frame 2 is not a rigid"):
        FrameSet(images, k, skew)
    lost = poses.copy()
    lost[1] = np.nan
    with pytest.raises(ConfigError, match="frame 1 is not finite"):
        FrameSet(images, k, lost)
    with Renderer(room, POLICY.with_size(32)) as other, \
            pytest.raises(ConfigError, match="frames_render.fill"):
        FrameRenderer(room, frames, POLICY, fill=other)


def _cameras_bin(path: Path, k: np.ndarray, size: tuple[int, int]) -> None:
    """COLMAP's binary cameras file: one PINHOLE camera (principal point + 0.5 px)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(struct.pack("<QiiQQ4d", 1, 1, 1, size[0], size[1], k[0, 0], k[1, 1],
                                 k[0, 2] + 0.5, k[1, 2] + 0.5))


def test_a_reconstruction_folder_loads_its_registered_frames(tmp_path: Path, frames: FrameSet
                                                               ) -> None:
    scene = _occlusion_scene()
    export_obj(scene, tmp_path / "mesh", "reconstruction")
    poses = np.concatenate([frames.poses[:2], np.full((1, 4, 4), np.nan), frames.poses[2:3]])
    np.savez(tmp_path / "sparse.npz", poses=poses, registered=np.array([1, 1, 0, 1], bool),
             points=np.zeros((0, 3)))
    with pytest.raises(ConfigError, match="cameras.bin"):
        read_frames(tmp_path)
    _cameras_bin(tmp_path / "colmap" / "sparse" / "0" / "cameras.bin", frames.intrinsics,
                 frames.size)
    k, size = colmap_intrinsics(tmp_path / "colmap" / "sparse" / "0" / "cameras.bin")
    assert size == frames.size and np.allclose(k, frames.intrinsics, atol=1e-12)
    (tmp_path / "colmap" / "images").mkdir()
    for i, im in zip((0, 1, 3), frames.images[:3], strict=True):
        Image.fromarray(im).save(tmp_path / "colmap" / "images" / f"{i:05d}.png")
    got = read_frames(tmp_path)  # image 2 is unregistered: neither read nor needed
    assert len(got) == 3 and np.array_equal(got.images, frames.images[:3])
    assert np.array_equal(got.poses, frames.poses[:3])
    np.savez(tmp_path / "frames.npz", images=frames.images[:2], intrinsics=frames.intrinsics,
             poses=frames.poses[:2], registered=np.array([True, True]))
    assert len(read_frames(tmp_path)) == 2  # frames.npz, when written, takes precedence
    with load_frame_renderer(tmp_path, POLICY) as fr:
        assert fr.mesh.n_triangles == 4 and len(fr.frames) == 2
