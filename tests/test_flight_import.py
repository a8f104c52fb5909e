"""Importing a flight: the expert replayed on a log gives back the flown expert's labels; a
flight outside the tube's domain, a vehicle without a tube and bad vehicle files are refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError
from tubeaug.eval.expert import fly_expert
from tubeaug.flight.camera import flight_camera
from tubeaug.flight.config import ImportConfig, SyncConfig
from tubeaug.flight.frames import linear_to_odometry
from tubeaug.flight.imported import import_log, read_imported, write_imported
from tubeaug.flight.labels import expert_labels
from tubeaug.flight.log import FlightLog
from tubeaug.flight.vehicle import load_vehicle, vehicle_task
from tubeaug.vision.camera.lens import Lens
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.onboard.config import CameraModelConfig

ROOT = Path(__file__).resolve().parents[1]
VEHICLES = ROOT / "examples" / "vehicles"
STEPS = 40


@pytest.fixture(scope="module")
def flown() -> tuple[object, object]:
    task = build_task(TaskConfig())
    return task, fly_expert(task, "noise", [0])[0]


def _log_of(o: np.ndarray, lens: Lens | None) -> FlightLog:
    """Estimates o (T, 8) at 10 Hz as odometry, blank 30 Hz frames."""
    pos, quat, v = linear_to_odometry(o)
    t_img = np.arange(0, int((len(o) - 1) * 3) + 1) / 30
    return FlightLog(frames=np.zeros((len(t_img), 240, 320), np.uint8),
                     frame_stamps_ns=np.rint(t_img * 1e9).astype(np.int64) + 10**18,
                     lens=lens, odometry=np.concatenate([pos, quat, v, np.zeros((len(o), 3))], 1),
                     odometry_stamps_ns=np.arange(len(o), dtype=np.int64) * 10**8 + 10**18)


def test_replayed_expert_gives_back_the_flown_labels(flown, tmp_path: Path) -> None:
    task, ep = flown
    base = CameraModelConfig(file="downward_wide").load()
    log = _log_of(ep.episode.o[:STEPS], base.lens)
    cfg = ImportConfig(sync=SyncConfig(odometry_tolerance_s=0.05))  # 10 Hz estimates here
    imported = import_log(log, cfg, task, base, CameraConfig(), "log")
    d, rec = imported.demonstration, ep.record
    assert len(d) == STEPS and d.image is not None and d.image.shape == (STEPS, 1, 64, 64)
    np.testing.assert_allclose(d.u, rec.u[:STEPS], atol=1e-9)
    np.testing.assert_allclose(d.x_hat, rec.x_hat[:STEPS], atol=1e-9)
    np.testing.assert_allclose(d.x_bar, rec.x_bar0[:STEPS], atol=1e-9)
    assert imported.report.camera.startswith("camera_info") and not imported.report.plan
    write_imported(imported, tmp_path / "imp")
    back = read_imported(tmp_path / "imp")
    assert np.array_equal(back.demonstration.u, d.u) and back.camera == imported.camera


def test_a_flight_leaving_the_tube_domain_is_refused_at_its_step(flown) -> None:
    task, ep = flown
    o = np.array(ep.episode.o[:STEPS])
    o[25:, 1] += 1.4  # 1.4 m off the reference towards the wall at 3 m/s from step 25 on
    o[25:, 4] += 3.0
    with pytest.raises(ConfigError) as err:
        expert_labels(task, o, None, field="log.bag")
    assert err.value.field == "log.bag" and "step 25" in err.value.reason
    o[25:, 1] += 30.0  # beyond the room's constraint box
    with pytest.raises(ConfigError, match="constraint box X at control step 25"):
        expert_labels(task, o, None)


def test_the_lens_comes_from_camera_info_or_the_calibration_file(tmp_path: Path) -> None:
    base = CameraModelConfig(file="downward_wide").load()
    lens = Lens(320, 240, ((150.0, 0, 160.5), (0, 150.0, 119.0), (0, 0, 1.0)), "equidistant",
                (0.01, 0.0, 0.0, 0.0))
    model, source = flight_camera(lens, None, base, "/camera/camera_info")
    assert model.lens == lens and model.sensor == base.sensor and source.startswith("camera_info")
    calib = ROOT / "examples" / "flight" / "camera_distorted.yaml"
    model, source = flight_camera(None, str(calib), base, "/camera/camera_info")
    assert model.lens.camera_matrix[0][0] == 108.0 and source == f"calibration {calib}"
    with pytest.raises(ConfigError, match="no camera_info and no calibration file"):
        flight_camera(None, None, base, "/camera/camera_info")


def test_a_heavier_vehicle_gets_its_own_design() -> None:
    heavy = load_vehicle(VEHICLES / "hexarotor_heavy.yaml")
    task = build_task(vehicle_task(TaskConfig(), heavy))
    assert task.flight.vehicle.mass == pytest.approx(1.69)
    assert task.plant.input_upper[2] == pytest.approx((heavy.thrust_ratios()[1] - 1) * 9.81)
    default = load_vehicle(VEHICLES / "hexarotor.yaml")
    same = build_task(vehicle_task(TaskConfig(), default)).flight.vehicle
    np.testing.assert_allclose([same.thrust_min_ratio, same.thrust_max_ratio], [0.3, 2.0],
                               atol=1e-3)


def test_a_vehicle_without_a_tube_is_refused_with_why() -> None:
    heavy = load_vehicle(VEHICLES / "hexarotor_heavy_same_rotors.yaml")
    with pytest.raises(ConfigError) as err:
        vehicle_task(TaskConfig(), heavy, name="--vehicle heavy.yaml")
    assert err.value.field == "--vehicle heavy.yaml"
    assert "no tube exists" in err.value.reason and "thrust_cmd" in err.value.reason


@pytest.mark.parametrize(("text", "field", "reason"), [
    ("mass_kg: 1.3\nwings: 2\n", "wings", "unknown key"),
    ((VEHICLES / "hexarotor.yaml").read_text().replace("mass_kg: 1.3", "mass_kg: -1.0"),
     "mass_kg", "positive"),
    ((VEHICLES / "hexarotor.yaml").read_text().replace("rotors: 6", "rotors: 2"),
     "rotors", ">= 3"),
])
def test_bad_vehicle_files_are_refused_naming_the_key(tmp_path: Path, text: str, field: str,
                                                      reason: str) -> None:
    path = tmp_path / "v.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    assert err.value.field == f"--vehicle {path}: {field}" and reason in err.value.reason
