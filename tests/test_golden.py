"""Golden-file regression of one seeded closed loop: the expert flying 60 steps of the
figure-eight with noise and wind. Any change to the simulator, the disturbances, the observer,
the tube or the QP that moves this trajectory shows up here.

Regenerate (after an intended change, and say why in the commit):
    TUBEAUG_UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/test_golden.py
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.eval.expert import fly_expert
from tubeaug.trajectories.config import LemniscateParams, TrajectoryConfig

GOLDEN = Path(__file__).parent / "data" / "golden_expert_noise_wind.npz"


def _fly() -> dict[str, np.ndarray]:
    six_seconds = TrajectoryConfig(lemniscate=LemniscateParams(duration=6.0))  # 60 steps
    task = build_task(TaskConfig(trajectory=six_seconds))
    flown = fly_expert(task, "noise+wind", [42])[0]
    ep, rec = flown.episode, flown.record
    return {"x": ep.x, "u": ep.u, "o": ep.o, "wind": ep.wind, "x_hat": rec.x_hat,
            "x_bar0": rec.x_bar0, "u_bar0": rec.u_bar0, "tau": np.array(task.plant.tau)}


def test_expert_closed_loop_matches_the_golden_file() -> None:
    run = _fly()
    if os.environ.get("TUBEAUG_UPDATE_GOLDEN"):
        GOLDEN.parent.mkdir(exist_ok=True)
        np.savez_compressed(GOLDEN, **run)
    gold = np.load(GOLDEN)
    assert set(gold.files) == set(run)
    for key in gold.files:
        np.testing.assert_allclose(run[key], gold[key], rtol=0, atol=1e-8, err_msg=key)
