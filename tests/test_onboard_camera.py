"""The vehicle's camera in flight (EGL renders through the real camera model): the identity
camera is today's image, latency is exact, motion blur is the sub-frames' mean, episodes are
independent, filmed frames are the flown ones, the photogrammetry input is flat and pinhole."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from tubeaug.bench.render import sample_states
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError
from tubeaug.eval.expert import fly_expert
from tubeaug.vision.camera.formation import RealCamera
from tubeaug.vision.camera.lens import Lens
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.camera.rectify import Undistortion
from tubeaug.vision.camera.sensor import SensorConfig
from tubeaug.vision.onboard.camera import CameraSession, OnboardCamera
from tubeaug.vision.onboard.config import CameraModelConfig, shipped_cameras
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import WorldConfig

POLICY = CameraConfig()


def moving(n: int, seed: int = 0) -> np.ndarray:
    """n states of one straight flight at constant velocity (10 Hz), level."""
    x0 = sample_states(1, seed)[0]
    x0[6:8] = 0.0
    x0[3:6] = (2.0, -1.0, 0.0)
    t = 0.1 * np.arange(n)
    x = np.repeat(x0[None], n, axis=0)
    x[:, 0:3] += t[:, None] * x0[3:6]
    return x


def ideal_with(**sensor: object) -> CameraModel:
    model = CameraModel.ideal(POLICY)
    return dataclasses.replace(model, sensor=dataclasses.replace(SensorConfig.ideal(), **sensor))


def test_ideal_camera_is_todays_policy_image() -> None:
    x = sample_states(16, seed=3)
    with Renderer(WorldConfig(), POLICY) as r:
        cam = OnboardCamera(r, CameraModel.ideal(POLICY), POLICY, 0.1, subframes=1)
        expect = r.render_states(x)
        assert np.array_equal(cam(x), expect)
        assert np.array_equal(cam.start(range(16))(x, np.arange(16)), expect)
    with CameraSession(WorldConfig(), CameraModelConfig(), POLICY, 0.1) as session:
        assert session.onboard is None and np.array_equal(session.source(x), expect)


def test_latency_shows_the_room_as_it_was_the_latency_before() -> None:
    # 130 ms at 10 Hz: one step in the FIFO and 30 ms earlier in the render
    x = moving(5)
    with Renderer(WorldConfig(), POLICY) as r:
        cam = OnboardCamera(r, ideal_with(latency_s=0.13), POLICY, 0.1, subframes=1)
        capture = cam.start([0])
        got = np.stack([capture(x[k:k + 1], np.zeros(1, int))[0] for k in range(5)])
        back = x.copy()
        back[:, 0:3] -= 0.03 * x[:, 3:6]
        seen = r.render_states(back)
    assert np.array_equal(got[0], seen[0])  # the first frame stands in for the older one
    assert np.array_equal(got[1:], seen[:-1])


def test_motion_blur_is_the_mean_of_the_subframe_renders() -> None:
    x = moving(1)
    with Renderer(WorldConfig(), POLICY) as r:
        cam = OnboardCamera(r, ideal_with(exposure_s=0.02, white_rate_e_per_s=255 / 0.02), POLICY,
                            0.1, subframes=4)
        got = cam.start([0])(x, np.zeros(1, int))[0]
        t = (np.arange(4) + 0.5) / 4 * 0.02 - 0.01
        sub = np.repeat(x, 4, axis=0)
        sub[:, 0:3] += t[:, None] * x[:, 3:6]
        renders = r.render_states(sub).astype(np.float32)
    expect = np.rint(renders.mean(axis=0)).astype(np.uint8)
    assert np.abs(got.astype(int) - expect).max() <= 1  # float32 mean, rounded once
    assert not np.array_equal(got, renders[0].astype(np.uint8))  # it did blur


def test_episodes_fly_independently_and_film_gives_the_flown_frames() -> None:
    x = moving(6)
    model = dataclasses.replace(CameraModelConfig("downward_wide").load(),
                                sensor=dataclasses.replace(
                                    CameraModelConfig("downward_wide").load().sensor,
                                    latency_s=0.0))
    real = RealCamera(model)
    with Renderer(WorldConfig(), real.render_camera) as r:
        cam = OnboardCamera(r, model, POLICY, 0.1, subframes=2)
        both = cam.start([11, 12])
        alone = cam.start([12])
        pair, single = [], []
        for k in range(6):
            xs = np.stack([x[k], x[k]])
            rows = np.arange(2) if k < 3 else np.array([1])  # episode 11 ends after 3 steps
            pair.append(both(xs[rows], rows)[-1])
            single.append(alone(x[k:k + 1], np.zeros(1, int))[0])
        raw, exposure = cam.film(x, 12)
    assert all(np.array_equal(a, b) for a, b in zip(pair, single, strict=True))
    assert np.array_equal(cam.view(raw), np.stack(single))
    assert raw.shape == (6, 240, 320) and raw.std() > 5
    assert exposure.shape == (6,) and exposure[0] == model.sensor.exposure_s
    assert len(set(exposure.tolist())) > 1  # the auto-exposure moved


def test_undistortion_flattens_the_fall_off_and_is_a_pinhole() -> None:
    model = dataclasses.replace(CameraModel(), sensor=dataclasses.replace(
        SensorConfig(), shot_noise="none", read_noise_e=0.0, dark_current_e_per_s=0.0,
        adc_bits=12))
    real = RealCamera(model)
    rc = real.render_camera
    flat = np.full((1, 1, rc.height, rc.width), 150, np.uint8)
    raw, _ = real.expose(flat, None)
    und = Undistortion(model.lens, real.gain_map, real.lut)
    out = und(raw)[0].astype(int)
    assert np.ptp(raw[0].astype(int)) > 40  # the corners are darker
    # flat again, within the 8-bit rounding of the raw frame's dark corners (0.5 DN there is
    # 0.5 / gain DN once the gain is divided out: 1.1 DN at the corners' 0.45)
    assert np.ptp(out) <= 3
    # the same scene exposed 2x longer reads as the same surface once compensated
    longer, _ = real.expose(flat, None, np.array([2 * model.sensor.exposure_s]))
    both = und(np.concatenate([raw, longer]), np.array([1.0, 2.0]))
    assert np.abs(both[0].astype(int) - both[1]).max() <= 2 < abs(int(longer.mean())
                                                                  - int(raw.mean()))
    # a dot seen through the lens lands where the new pinhole K projects its ray
    ray = np.array([0.4, -0.3])
    f = rc.focal_px
    img = np.zeros((rc.height, rc.width), np.uint8)
    cx, cy = rc.principal_point
    cv2.circle(img, (int(round((f * ray[0] + cx) * 16)), int(round((f * ray[1] + cy) * 16))),
               4 * 16, 255, -1, shift=4)
    seen = und(real.expose(img[None, None], None)[0])[0].astype(float)
    jj, ii = np.meshgrid(np.arange(320), np.arange(240))
    centre = np.array([(seen * jj).sum(), (seen * ii).sum()]) / seen.sum()
    np.testing.assert_allclose(centre, und.K[:2, :2] @ ray + und.K[:2, 2], atol=0.6)


def test_rollout_flies_through_the_camera_episode_by_episode() -> None:
    task = build_task(TaskConfig())
    flown = fly_expert(task, "noise", [1_000_000])[0].episode
    with CameraSession(WorldConfig(), CameraModelConfig("downward_wide"), POLICY,
                       task.flight.dt) as session:
        assert session.onboard is not None
        from tubeaug.sim.loop import rollout

        class Replay:  # flies the expert's commands again, keeping the camera's images
            def __init__(self) -> None:
                self.k = 0

            def reset(self, obs: object) -> None:
                self.k = 0

            def act(self, obs: object) -> np.ndarray:
                self.k += 1
                return flown.u[self.k - 1]

        flight = dataclasses.replace(task.flight.in_domain("noise"), episode_steps=8)
        ep = rollout([Replay()], [1_000_000], flight, task.windows, session.source,
                     keep_images=True)[0]
        again = session.onboard.start([1_000_000])
        expect = np.stack([again(ep.x[k:k + 1], np.zeros(1, int))[0] for k in range(8)])
    assert ep.images is not None and np.array_equal(ep.images[:, 0], expect)


def test_camera_model_config_errors_name_the_field(tmp_path: object) -> None:
    assert "downward_wide" in shipped_cameras()
    with pytest.raises(ConfigError, match="camera_model.file"):
        CameraModelConfig("no_such_camera")
    with pytest.raises(ConfigError, match="camera_model.subframes"):
        CameraModelConfig("downward_wide", subframes=0)
    from tubeaug.vision.camera.model import save_camera
    narrow = Path(str(tmp_path)) / "narrow.yaml"
    save_camera(dataclasses.replace(CameraModel(), lens=Lens(
        48, 48, ((20.0, 0.0, 23.5), (0.0, 20.0, 23.5), (0.0, 0.0, 1.0)))), narrow)
    with pytest.raises(ConfigError) as err:  # before any work, naming the file and its field
        CameraModelConfig(str(narrow)).check(POLICY)
    assert err.value.field == f"camera_model.file {narrow}: image_width"
    CameraModelConfig("downward_wide").check(POLICY)
    small = dataclasses.replace(CameraModel(), lens=Lens(
        48, 48, ((20.0, 0.0, 23.5), (0.0, 20.0, 23.5), (0.0, 0.0, 1.0))))
    with pytest.raises(ConfigError, match="image_width"):
        with Renderer(WorldConfig(), RealCamera(small).render_camera) as r:
            OnboardCamera(r, small, POLICY, 0.1)


def test_fill_puts_texture_where_no_surface_is_before_the_lens() -> None:
    from tubeaug.vision.textures.unseen import fill_unseen

    near_sighted = dataclasses.replace(CameraModel(), far=0.8)  # most of the floor is beyond
    real = RealCamera(near_sighted)
    x = sample_states(3, seed=2)
    with Renderer(WorldConfig(), real.render_camera) as r:
        cam = OnboardCamera(r, near_sighted, POLICY, 0.1, subframes=1)
        white = cam(x)
        filled = cam(x, fill=np.random.default_rng(4))
        renders = r.render_states(x)
    assert (renders == 255).mean() > 0.3
    direct = fill_unseen(renders, np.random.default_rng(4))  # what the camera was given
    assert not np.array_equal(filled, white)
    assert np.percentile(filled, 90) < np.percentile(white, 90)  # no white floor any more
    assert (direct == 255).mean() == 0
