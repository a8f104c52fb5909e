"""The real camera on the EGL renderer: the identity camera is today's image, the full one runs."""

from __future__ import annotations

import numpy as np

from tubeaug.bench.render import sample_states
from tubeaug.vision.camera.formation import (
    CameraEpisodes,
    RealCamera,
    constant_velocity_states,
    subframe_offsets,
)
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.camera.rectify import PolicyView
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import WorldConfig


def test_identity_camera_is_todays_policy_image() -> None:
    cam = CameraConfig()
    x = sample_states(16, seed=3)
    model = CameraModel.ideal(cam)
    real = RealCamera(model)
    with Renderer(WorldConfig(), cam) as today, Renderer(WorldConfig(),
                                                         real.render_camera) as ours:
        expect = today.render_states(x)
        frames = CameraEpisodes(real, 16, 0.1, seed=0).capture(
            ours.render(camera_poses(x, real.render_camera))[:, None])
    assert np.array_equal(PolicyView(model.lens, cam)(frames), expect)


def test_full_camera_frames_from_subframe_renders() -> None:
    real = RealCamera(CameraModel())
    rc = real.render_camera
    x = sample_states(4, seed=1)
    states = constant_velocity_states(x, subframe_offsets(np.full(4, 0.004), 3))
    with Renderer(WorldConfig(), rc) as rend:
        renders = rend.render(camera_poses(states.reshape(-1, 8), rc)).reshape(
            4, 3, rc.height, rc.width)
    frames = CameraEpisodes(real, 4, 0.1, seed=0).capture(renders)
    policy = PolicyView(real.model.lens, CameraConfig())(frames)
    assert frames.shape == (4, 240, 320) and policy.shape == (4, 64, 64)
    assert 20 < frames.mean() < 235 and frames.std() > 5
