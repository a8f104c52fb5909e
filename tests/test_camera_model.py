"""The real camera model: OpenCV geometry, the EMVA sensor statistics, blur, auto-exposure,
vignetting, JPEG, latency, the camera file and its bad input (no GL: renders are arrays)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.vision.camera.exposure import AutoExposure
from tubeaug.vision.camera.families import CAMERA_FAMILIES
from tubeaug.vision.camera.formation import (
    CameraEpisodes,
    RealCamera,
    constant_velocity_states,
    subframe_offsets,
)
from tubeaug.vision.camera.latency import FrameDelay, delay_steps, latency_remainder
from tubeaug.vision.camera.lens import Lens
from tubeaug.vision.camera.look import CameraLook
from tubeaug.vision.camera.model import CameraModel, load_camera, save_camera
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.camera.rectify import PolicyView
from tubeaug.vision.camera.sensor import AutoExposureConfig, SensorConfig, jpeg_roundtrip

K = ((105.0, 0.0, 158.0), (0.0, 107.0, 121.0), (0.0, 0.0, 1.0))
LENSES = [
    Lens(320, 240, K, "plumb_bob", (-0.1, 0.01, 0.002, -0.001, 0.001)),
    Lens(320, 240, K, "rational_polynomial", (-0.2, 0.05, 0.001, 0.0005, 0.0, 0.1, 0.0, 0.0)),
    Lens(320, 240, ((150.0, 0.0, 159.5), (0.0, 150.0, 119.5), (0.0, 0.0, 1.0)), "equidistant",
         (0.05, -0.01, 0.002, 0.0)),
]


def flat_sensor(**kw: object) -> SensorConfig:
    """A sensor without vignetting, for statistics on flat fields."""
    kw.setdefault("vignetting", 0.0)
    return dataclasses.replace(SensorConfig(), **kw)  # type: ignore[arg-type]


def texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    """A smooth random grey image (h, w) uint8 (blurred noise, full range)."""
    x = np.random.default_rng(seed).uniform(0, 255, (h, w)).astype(np.float32)
    x = cv2.GaussianBlur(x, (0, 0), 3.0)
    x = (x - x.min()) / (x.max() - x.min()) * 255
    return np.rint(x).astype(np.uint8)


# -- geometry ------------------------------------------------------------------------------------

@pytest.mark.parametrize("lens", LENSES, ids=lambda lens: lens.distortion_model)
def test_distortion_equals_opencv(lens: Lens) -> None:
    rng = np.random.default_rng(0)
    pts = np.stack([rng.uniform(-1.5, 1.5, 500), rng.uniform(-1.1, 1.1, 500), np.ones(500)], 1)
    if lens.fisheye:
        ref, _ = cv2.fisheye.projectPoints(pts[:, None], np.zeros(3), np.zeros(3), lens.K,
                                           lens.D)
    else:
        ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), lens.K, lens.D)
    np.testing.assert_allclose(lens.project(pts), ref.reshape(-1, 2), atol=1e-9, rtol=0)


@pytest.mark.parametrize("lens", LENSES, ids=lambda lens: lens.distortion_model)
def test_undistort_inverts_distort(lens: Lens) -> None:
    u, v = np.meshgrid(np.linspace(-0.5, 319.5, 41), np.linspace(-0.5, 239.5, 31))
    uv = np.stack([u, v], -1)
    np.testing.assert_allclose(lens.distort(lens.undistort_pixels(uv)), uv, atol=1e-6, rtol=0)


def test_policy_view_of_a_distortion_free_camera_is_todays_image() -> None:
    cam = CameraConfig()
    model = CameraModel.ideal(cam)
    view = PolicyView(model.lens, cam)
    img = texture(64, 64)[None]
    assert view(img) is img or np.array_equal(view(img), img)
    assert RealCamera(model).render_camera == cam


def test_policy_view_undistorts_the_wide_lens() -> None:
    """A point seen by the wide raw camera lands where the policy's pinhole projects it."""
    model = CameraModel()
    policy = CameraConfig()
    view = PolicyView(model.lens, policy)
    assert view.scale == 4
    rng = np.random.default_rng(1)
    for _ in range(5):
        a, b = rng.uniform(-0.8, 0.8, 2)  # inside the 100 deg view (tan 50 deg = 1.19)
        uv = model.lens.distort(np.array([a, b]))
        raw = np.zeros((1, 240, 320), np.uint8)
        cv2.circle(raw[0], (int(round(uv[0] * 16)), int(round(uv[1] * 16))), 3 * 16, 255, -1,
                   shift=4)
        out = view(raw)[0].astype(float)
        jj, ii = np.meshgrid(np.arange(64), np.arange(64))
        centre = np.array([(out * jj).sum(), (out * ii).sum()]) / out.sum()
        k = policy.intrinsics
        expect = np.array([k[0, 0] * a + k[0, 2], k[1, 1] * b + k[1, 2]])
        np.testing.assert_allclose(centre, expect, atol=0.35)


def test_raw_frame_from_the_wide_render_follows_the_distortion() -> None:
    """A dot at a ray in the ideal wide render appears at that ray's distorted pixel."""
    model = dataclasses.replace(CameraModel(), sensor=SensorConfig.ideal())
    cam = RealCamera(model)
    rc = cam.render_camera
    f, (cx, cy) = rc.focal_px, rc.principal_point
    for a, b in [(0.0, 0.0), (1.2, -0.7), (-1.6, 0.9)]:
        img = np.zeros((rc.height, rc.width), np.uint8)
        cv2.circle(img, (int(round((f * a + cx) * 16)), int(round((f * b + cy) * 16))), 4 * 16,
                   255, -1, shift=4)
        raw, _ = cam.expose(img[None], None)
        jj, ii = np.meshgrid(np.arange(320), np.arange(240))
        w = raw[0].astype(float)
        centre = np.array([(w * jj).sum(), (w * ii).sum()]) / w.sum()
        np.testing.assert_allclose(centre, model.lens.distort(np.array([a, b])), atol=0.5)


# -- identity ------------------------------------------------------------------------------------

def test_identity_camera_reproduces_the_render_bit_for_bit() -> None:
    cam = RealCamera(CameraModel.ideal(CameraConfig(fov_deg=100.0, width=64, height=48)))
    renders = np.random.default_rng(0).integers(0, 256, (7, 1, 48, 64), dtype=np.uint8)
    frames, _ = cam.expose(renders, None)
    assert frames.dtype == np.uint8 and np.array_equal(frames, renders[:, 0])
    episodes = CameraEpisodes(cam, range(7), 0.1)
    assert np.array_equal(episodes.capture(renders), renders[:, 0])


# -- sensor statistics ---------------------------------------------------------------------------

@pytest.mark.parametrize("shot", ["gaussian", "poisson"])
def test_noise_mean_and_variance_follow_the_emva_model(shot: str) -> None:
    sensor = flat_sensor(shot_noise=shot, read_noise_e=3.0, dark_current_e_per_s=200.0,
                         analog_gain=2.0, adc_bits=12, exposure_s=0.002)
    cam = RealCamera(dataclasses.replace(CameraModel(), lens=Lens(
        320, 240, ((300.0, 0.0, 159.5), (0.0, 300.0, 119.5), (0.0, 0.0, 1.0))), sensor=sensor))
    rc = cam.render_camera
    grey = 60
    renders = np.full((4, 1, rc.height, rc.width), grey, np.uint8)
    frames, mean = cam.expose(renders, np.random.default_rng(3))
    # linear response: grey = rint(255 DN / 4095); read DN back from the linear signal's mean
    mu_e = grey / 255 * sensor.white_rate_e_per_s * sensor.exposure_s \
        + sensor.dark_current_e_per_s * sensor.exposure_s
    k = float(sensor.system_gain(sensor.analog_gain))
    assert mean.mean() * sensor.dn_max == pytest.approx(k * mu_e, rel=2e-3)
    # the DN themselves: rerun the read-out without the response table
    from tubeaug.vision.camera.sensor import read_out
    lut16 = np.arange(sensor.dn_max + 1).astype(np.uint16)
    dn, _ = read_out(np.full((4, 240, 320), grey, np.float32), None, sensor,
                     np.full(4, sensor.exposure_s), np.full(4, sensor.analog_gain),
                     np.random.default_rng(4), lut16)
    dn = dn.astype(float)
    n = dn.size
    var_model = k * k * (mu_e + sensor.read_noise_e ** 2) + 1 / 12
    assert dn.mean() == pytest.approx(k * mu_e, abs=5 * np.sqrt(var_model / n))
    # the sample variance's standard error is about var sqrt(2 / n): allow 5 of them
    assert dn.var() == pytest.approx(var_model, rel=5 * np.sqrt(2 / n))
    assert frames.dtype == np.uint8


def test_saturation_and_gain() -> None:
    sensor = flat_sensor(shot_noise="none", read_noise_e=0.0, dark_current_e_per_s=0.0,
                         analog_gain=1.0, adc_bits=10)
    cam = RealCamera(dataclasses.replace(CameraModel(), sensor=sensor))
    rc = cam.render_camera
    white = np.full((2, 1, rc.height, rc.width), 255, np.uint8)
    long = np.array([1.0, sensor.full_well_e / sensor.white_rate_e_per_s / 2])
    frames, mean = cam.expose(white, None, exposure_s=long, gain=np.array([1.0, 2.0]))
    assert mean[0] == pytest.approx(1.0)  # saturated at the full well
    assert mean[1] == pytest.approx(1.0, abs=1e-3)  # half the full well at gain 2
    assert frames.max() == 255


def test_response_gamma_and_table() -> None:
    gam = SensorConfig(response_gamma=2.2, adc_bits=8).response_lut()
    x = np.arange(256) / 255
    assert np.array_equal(gam, np.rint(255 * x ** (1 / 2.2)).astype(np.uint8))
    tab = SensorConfig(response_table=(0.0, 0.8, 1.0), adc_bits=8).response_lut()
    assert tab[0] == 0 and tab[255] == 255 and tab[128] == round(255 * (0.8 + 0.2 * (128 / 255 - .5)
                                                                       / .5))


# -- vignetting, blur, JPEG ----------------------------------------------------------------------

def test_vignetting_follows_cos4_at_the_corners() -> None:
    sensor = flat_sensor(shot_noise="none", read_noise_e=0.0, dark_current_e_per_s=0.0,
                         vignetting=1.0, adc_bits=16)
    model = dataclasses.replace(CameraModel(), sensor=sensor)
    cam = RealCamera(model)
    rc = cam.render_camera
    frames, _ = cam.expose(np.full((1, 1, rc.height, rc.width), 200, np.uint8), None)
    lens = model.lens
    for u, v in [(0, 0), (319, 0), (0, 239), (319, 239), (160, 120)]:
        ab = lens.undistort_pixels(np.array([u, v], float))
        expect = np.cos(np.arctan(np.hypot(*ab))) ** 4
        centre = lens.undistort_pixels(np.array([lens.K[0, 2], lens.K[1, 2]]))
        assert np.allclose(centre, 0, atol=1e-9)
        # linear read-out: grey = 255 mu_e / full_well, mu_e = (200 / 255) rate t_e cos^4
        mu_e = 200 / 255 * sensor.white_rate_e_per_s * sensor.exposure_s * expect
        assert abs(int(frames[0, v, u]) - 255 * mu_e / sensor.full_well_e) <= 0.51
    assert frames[0, 0, 0] < 0.1 * frames[0, 120, 160]  # cos^4 of 68 deg: 0.02


def test_motion_blur_is_the_mean_of_the_subframes() -> None:
    cam = RealCamera(CameraModel.ideal(CameraConfig(width=64, height=64)))
    base = texture(64, 80)
    shifts = [0, 3, 6, 9]  # a known translation of 3 px per sub-frame
    subs = np.stack([base[:, s:s + 64] for s in shifts])[None]
    frames, _ = cam.expose(subs, None)
    expect = np.rint(subs[0].astype(np.float32).mean(axis=0)).astype(np.uint8)
    assert np.array_equal(frames[0], expect)
    assert not np.array_equal(frames[0], subs[0, 0])
    offsets = subframe_offsets(np.array([0.004]), 4)
    np.testing.assert_allclose(offsets, [[-0.0015, -0.0005, 0.0005, 0.0015]])
    x = np.array([[0.0, 0.0, 1.5, 3.5, 0.0, 0.0, 0.0, 0.0]])
    xs = constant_velocity_states(x, offsets)
    np.testing.assert_allclose(xs[0, :, 0], 3.5 * offsets[0])


def test_jpeg_is_lossy_by_a_bounded_amount() -> None:
    img = texture(240, 320)[None]
    for q, bound in [(95, 1.0), (75, 2.0), (30, 4.0)]:
        out = jpeg_roundtrip(img, q)
        err = np.abs(out.astype(float) - img).mean()
        assert 0 < err < bound, (q, err)
    errs = [np.abs(jpeg_roundtrip(img, q).astype(float) - img).mean() for q in (95, 75, 30)]
    assert errs == sorted(errs)


def test_same_seed_same_frames() -> None:
    cam = RealCamera(CameraModel())
    rc = cam.render_camera
    renders = np.stack([texture(rc.height, rc.width, s) for s in range(3)])[:, None]
    a = CameraEpisodes(cam, [5, 6, 7], 0.1).capture(renders)
    b = CameraEpisodes(cam, [5, 6, 7], 0.1).capture(renders)
    c = CameraEpisodes(cam, [8, 6, 7], 0.1).capture(renders)
    assert np.array_equal(a, b) and not np.array_equal(a[0], c[0])
    # an episode's frames depend on its own seed only, not on the episodes beside it
    assert np.array_equal(a[1:], c[1:])
    alone = CameraEpisodes(cam, [6], 0.1).capture(renders[1:2])
    assert np.array_equal(alone[0], a[1])


# -- auto-exposure and latency -------------------------------------------------------------------

def test_auto_exposure_converges_with_its_time_constant() -> None:
    ae_cfg = AutoExposureConfig(enabled=True, target_mean=0.4, time_constant_s=0.3,
                                exposure_min_s=1e-5, exposure_max_s=0.05)
    sensor = flat_sensor(shot_noise="none", read_noise_e=0.0, dark_current_e_per_s=0.0,
                         adc_bits=16, exposure_s=0.0005, auto_exposure=ae_cfg)
    cam = RealCamera(dataclasses.replace(CameraModel(), sensor=sensor))
    rc = cam.render_camera
    dt = 0.05
    episodes = CameraEpisodes(cam, [0], dt)
    renders = np.full((1, 1, rc.height, rc.width), 128, np.uint8)
    errors = []
    for _ in range(60):
        _, mean = cam.expose(renders, None, episodes.exposure.exposure_s, episodes.exposure.gain)
        errors.append(float(np.log(mean[0] / 0.4)))
        episodes.capture(renders)
    k = np.arange(60)
    expect = errors[0] * np.exp(-k * dt / 0.3)
    np.testing.assert_allclose(errors, expect, atol=2e-3)
    assert abs(errors[-1]) < 1e-3 < abs(errors[0])  # converged to the target


def test_auto_exposure_limits_then_gain() -> None:
    ae = AutoExposure(AutoExposureConfig(enabled=True, exposure_max_s=0.01, gain_max=4.0),
                      0.005, 1.0, 1, 1023)
    for _ in range(200):
        ae.update(np.array([0.001]), 0.1)  # a dark scene: wants ever more
    assert ae.exposure_s[0] == pytest.approx(0.01) and ae.gain[0] == pytest.approx(4.0)


def test_latency_fifo_delays_by_whole_steps() -> None:
    assert delay_steps(0.03, 0.1) == 0 and delay_steps(0.1, 0.1) == 1
    assert delay_steps(0.25, 0.1) == 2 and delay_steps(0.3, 0.1) == 3
    assert latency_remainder(0.25, 0.1) == pytest.approx(0.05)
    assert latency_remainder(0.3, 0.1) == 0.0 and latency_remainder(0.03, 0.1) == 0.03
    fifo = FrameDelay(2)
    frames = [np.full((1, 2, 2), i, np.uint8) for i in range(5)]
    out = [int(fifo.push(f)[0, 0, 0]) for f in frames]
    assert out == [0, 0, 0, 1, 2]


def test_latency_fifo_keeps_one_stream_per_episode() -> None:
    fifo = FrameDelay(1, n=3)
    f = [np.full((3, 1, 1), 10 * i, np.uint8) + np.arange(3, dtype=np.uint8)[:, None, None]
         for i in range(4)]
    assert fifo.push(f[0])[:, 0, 0].tolist() == [0, 1, 2]  # first frames stand in
    assert fifo.push(f[1])[:, 0, 0].tolist() == [0, 1, 2]
    # episode 1 has ended: rows 0 and 2 fly on, each with its own past
    assert fifo.push(f[2][[0, 2]], np.array([0, 2]))[:, 0, 0].tolist() == [10, 12]
    assert fifo.push(f[3][[0, 2]], np.array([0, 2]))[:, 0, 0].tolist() == [20, 22]


def test_exposure_offsets_include_the_latency_below_a_step() -> None:
    sensor = dataclasses.replace(SensorConfig(), latency_s=0.13, exposure_s=0.004)
    cam = RealCamera(dataclasses.replace(CameraModel(), sensor=sensor))
    eps = CameraEpisodes(cam, [0, 1], 0.1)
    assert eps.delay.steps == 1
    np.testing.assert_allclose(eps.time_offsets(2), [[-0.031, -0.029]] * 2, atol=1e-12)
    still = CameraEpisodes(cam, [0], 0.1, latency=False)
    assert still.delay.steps == 0
    np.testing.assert_allclose(still.time_offsets(2), [[-0.001, 0.001]], atol=1e-12)


# -- the camera file -----------------------------------------------------------------------------

def test_camera_file_round_trips(tmp_path: Path) -> None:
    model = dataclasses.replace(CameraModel(), lens=LENSES[2], sensor=dataclasses.replace(
        SensorConfig(), response_table=(0.0, 0.5, 1.0), jpeg_quality=80,
        auto_exposure=AutoExposureConfig(enabled=True)))
    save_camera(model, tmp_path / "cam.yaml")
    assert load_camera(tmp_path / "cam.yaml") == model
    text = (tmp_path / "cam.yaml").read_text()
    for key in ("image_width:", "camera_matrix:", "distortion_model: equidistant",
                "distortion_coefficients:", "projection_matrix:", "sensor:"):
        assert key in text


def _bad(tmp_path: Path, edit: dict) -> str:
    data = CameraModel().to_mapping()
    for key, value in edit.items():
        if "." in key:
            outer, inner = key.split(".", 1)
            data[outer][inner] = value
        else:
            data[key] = value
    import yaml
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        load_camera(tmp_path / "bad.yaml")
    return err.value.field


@pytest.mark.parametrize(("edit", "field"), [
    ({"distortion_coefficients": {"rows": 1, "cols": 5, "data": [-0.4, 0, 0, 0, 0]}},
     "distortion_coefficients"),
    ({"distortion_model": "kannala"}, "distortion_model"),
    ({"sensor.exposure_s": 0.0}, "sensor.exposure_s"),
    ({"sensor.exposure_s": -0.001}, "sensor.exposure_s"),
    ({"sensor.read_noise_e": float("nan")}, "sensor.read_noise_e"),
    ({"sensor.full_well_e": float("inf")}, "sensor.full_well_e"),
    ({"sensor.vignetting": -1.0}, "sensor.vignetting"),
    ({"camera_matrix": {"rows": 3, "cols": 3, "data": [105, 0, 160, 0, float("nan"), 120, 0,
                                                       0, 1]}}, "camera_matrix.data"),
    ({"sensor.colour": 1}, "sensor.colour"),
    ({"distortion_coefficients": {"rows": 1, "cols": 4, "data": [0.0, 0, 0, 0]}},
     "distortion_coefficients"),
])
def test_bad_camera_files_name_the_field(tmp_path: Path, edit: dict, field: str) -> None:
    assert _bad(tmp_path, edit) == field


def test_a_folding_distortion_is_refused_before_work() -> None:
    # r_d = r - 0.4 r^3 peaks at r = 0.91 (r_d = 0.61), inside the frame (corner r_d = 1.9)
    with pytest.raises(ConfigError, match="folds the image") as err:
        Lens(320, 240, K, "plumb_bob", (-0.4, 0.0, 0.0, 0.0, 0.0))
    assert err.value.field == "distortion_coefficients"
    Lens(64, 48, ((300.0, 0.0, 31.5), (0.0, 300.0, 23.5), (0.0, 0.0, 1.0)), "plumb_bob",
         (-0.4, 0.0, 0.0, 0.0, 0.0))  # the same lens on a narrow frame does not fold


def test_sensor_smaller_than_the_policy_input() -> None:
    lens = Lens(48, 48, ((20.0, 0.0, 23.5), (0.0, 20.0, 23.5), (0.0, 0.0, 1.0)))
    with pytest.raises(ConfigError) as err:
        PolicyView(lens, CameraConfig())
    assert err.value.field == "image_width"


def test_policy_view_outside_the_frame_is_refused() -> None:
    narrow = Lens(320, 240, ((300.0, 0.0, 159.5), (0.0, 300.0, 119.5), (0.0, 0.0, 1.0)))
    with pytest.raises(ConfigError, match="leaves the sensor's frame"):
        PolicyView(narrow, CameraConfig())


# -- the camera's look on ideal policy images ----------------------------------------------------

def _look(binning: int = 1, **sensor: object) -> CameraLook:
    from tubeaug.vision.camera.look import LookConfig
    s = dataclasses.replace(SensorConfig(), **sensor)  # type: ignore[arg-type]
    model = dataclasses.replace(CameraModel(), sensor=s)
    return CameraLook(model, CameraConfig(), LookConfig(exposure_stops=0.0,
                                                        vignetting_scale=(1.0, 1.0)), binning)


def test_look_exposes_to_the_auto_exposure_target_and_vignettes_like_the_lens() -> None:
    ae = AutoExposureConfig(enabled=True, target_mean=0.3)
    flat = np.full((2, 64, 64), 200, np.uint8)
    rng = np.random.default_rng(0)
    out = _look(shot_noise="none", read_noise_e=0.0, vignetting=0.0, adc_bits=12,
                auto_exposure=ae)(flat, rng)
    assert np.all(np.abs(out.astype(float) - 0.3 * 255) <= 0.5)  # the target, whatever 200
    out = _look(shot_noise="none", read_noise_e=0.0, vignetting=0.5, adc_bits=12,
                auto_exposure=ae)(flat, rng).astype(float)
    look = _look(vignetting=0.5)
    g = np.cos(np.arctan(np.hypot(*np.moveaxis(look.rays, -1, 0)))) ** 2
    # the fall-off of the lens's cos^(4 s) law, the mean kept on target
    np.testing.assert_allclose(out[0] / out[0].mean(), g / g.mean(), atol=0.02)
    assert abs(out.mean() - 0.3 * 255) < 1.0


def test_look_noise_is_the_sensors_averaged_over_the_binned_pixels() -> None:
    flat = np.full((8, 64, 64), 128, np.uint8)
    kw = dict(shot_noise="gaussian", read_noise_e=20.0, vignetting=0.0, adc_bits=16,
              full_well_e=5000.0, white_rate_e_per_s=5.0e5, exposure_s=0.005)
    mu = 128 / 255 * 5.0e5 * 0.005
    k = 255 / 5000.0  # grey per electron
    # (noise of at least a grey level, so that the 8-bit rounding adds its 1/12)
    for b in (1, 2):
        out = _look(binning=b, **kw)(flat, np.random.default_rng(b)).astype(float)
        assert out.mean() == pytest.approx(mu * k, rel=0.01)
        assert out.var() == pytest.approx((mu + 400.0) / b ** 2 * k ** 2 + 1 / 12, rel=0.1)


# -- defocus and the deployment camera families --------------------------------------------------

def test_defocus_blurs_the_optical_image_by_its_gaussian() -> None:
    sensor = flat_sensor(shot_noise="none", read_noise_e=0.0, dark_current_e_per_s=0.0,
                         adc_bits=12, defocus_px=2.0)
    ideal = CameraModel.ideal(CameraConfig(fov_deg=90.0, width=64, height=48))
    cam = RealCamera(dataclasses.replace(ideal, sensor=dataclasses.replace(
        sensor, exposure_s=1.0, white_rate_e_per_s=255.0, full_well_e=255.0)))
    step = np.zeros((1, 1, 48, 64), np.uint8)
    step[..., 32:] = 200
    frames, _ = cam.expose(step, None)
    expect = cv2.GaussianBlur(step[0, 0].astype(np.float32), (0, 0), 2.0,
                              borderType=cv2.BORDER_REPLICATE)
    assert np.abs(frames[0].astype(float) - expect).max() <= 1.0


@pytest.mark.parametrize("family", sorted(CAMERA_FAMILIES))
def test_camera_families_change_one_thing_more_at_level_2(family: str) -> None:
    base = CameraModel(sensor=dataclasses.replace(
        SensorConfig(), auto_exposure=AutoExposureConfig(enabled=True)))
    one, two = (CAMERA_FAMILIES[family](base, k) for k in (1, 2))
    assert one != base and two != one
    changed = {f.name for f in dataclasses.fields(CameraModel)
               if getattr(one, f.name) != getattr(base, f.name)}
    assert changed <= {"sensor", "T_BC"} and len(changed) == 1
    if family == "mounting":
        r = np.asarray(two.T_BC)[:3, :3]
        assert np.allclose(r @ r.T, np.eye(3))  # still a rotation
        axis = np.asarray(base.T_BC)[:3, :3] @ [0, 0, 1.0]
        tilted = r @ [0, 0, 1.0]
        assert np.degrees(np.arccos(axis @ tilted)) == pytest.approx(3.0)
    with pytest.raises(ConfigError, match="levels"):
        CAMERA_FAMILIES[family](base, 3)
