"""`tubeaug learn --flight`: a bag written with rosbags' own writer from a simulated flight
(bgr8 frames at 30 Hz from a distorted camera with its camera_info, odometry at 100 Hz, no
plan) becomes the job's demonstration, and the job's camera is the log's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tubeaug.cli import main
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.flight.bag import write_log
from tubeaug.flight.imported import read_imported
from tubeaug.flight.simulate import simulated_log
from tubeaug.learning.data.store import read_demonstrations
from tubeaug.vision.camera.model import load_camera
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.worlds.world import WorldConfig

ROOT = Path(__file__).resolve().parents[1]
CAMERA = ROOT / "examples" / "flight" / "camera_distorted.yaml"


@pytest.mark.slow
def test_learn_from_a_bag_trains_on_the_logs_demonstration(tmp_path: Path) -> None:
    task = build_task(TaskConfig())
    camera = load_camera(CAMERA)
    log = simulated_log(task, WorldConfig(lighting="lamps_and_window"), camera, CameraConfig(),
                        steps=40)
    bag = write_log(log, tmp_path / "bag", encoding="bgr8")
    out = tmp_path / "learn"
    assert main(["learn", "--preset", "quick", "--flight", str(bag), "--out", str(out),
                 "--methods", "vsa-2+bc", "--run.eval-episodes",
                 "1", "--run.test-episodes", "0", "--run.train.epochs", "1",
                 "--run.min-train-samples", "0", "--tube-images.kind", "true",
                 "--tube-images.camera", "vehicle", "--no-video", "--no-tensorboard"]) == 0
    imported = read_imported(out / "flight")
    assert imported.camera.lens == camera.lens  # the log's camera_info, not downward_wide
    stored = read_demonstrations(out / "vsa-2+bc" / "round_00" / "data.h5")[0]
    assert np.array_equal(stored.u, imported.demonstration.u)
    assert np.array_equal(stored.image, imported.demonstration.image)
    assert (out / "policy.json").is_file()
