"""The main job as ``make run`` runs it (slow: several minutes): from ONE demonstration flown
through the real camera in the lit room, its policy flies the TEST seed block (100 episodes
per domain, seeds no design choice saw) in the true room through the same camera model."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest


@pytest.mark.slow
def test_the_main_job_flies_its_test_block_through_the_real_camera(tmp_path: Path) -> None:
    from tubeaug.configs import load_preset
    from tubeaug.experiments.learn import LearnConfig, run_learn
    from tubeaug.learning.deployment.frames import policy_camera
    from tubeaug.sim.disturbances import Domain

    cfg = dataclasses.replace(load_preset(LearnConfig, "learn", "quick"), out=tmp_path / "learn",
                              video=False)
    assert not cfg.camera_model.ideal and cfg.world.lighting is not None
    result = run_learn(cfg, progress=False)
    test = result.test
    assert test is not None
    noise, wind = (test[d].policy for d in (Domain.NOISE, Domain.NOISE_WIND))
    assert noise.episodes == wind.episodes == 100 and test.seed_block == "test"
    assert noise.success_rate == 1.0
    assert wind.success_rate >= WIND_TEST_FLOOR
    camera = policy_camera(cfg.out / "policy.onnx")  # the deployed file says its camera
    assert camera is not None and camera["model"]["camera_name"] == "downward_wide"


#: the least noise+wind test success the job must keep (issue 27 asks 0.95; measured:
#: docs/results.md)
WIND_TEST_FLOOR = 0.95
