"""The main job end to end on a tiny configuration: an augmentation world other than the
deployment world with the true-room comparison beside it, every output file, resume."""

from __future__ import annotations

import json
from pathlib import Path

from helpers import short

from tubeaug.experiments.learn import LearnConfig, LearnResult, run_learn
from tubeaug.experiments.rounds import ROUND_FILE, RunConfig, round_dir
from tubeaug.experiments.tube_images import TubeImages
from tubeaug.io import read_json, to_jsonable
from tubeaug.learning.training.trainer import TrainConfig
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.worlds.world import Degradation


def test_the_main_job_with_an_augmentation_world_and_the_true_room_beside_it(
        tmp_path: Path) -> None:
    out = tmp_path / "learn"
    cfg = LearnConfig(
        preset="tiny", methods=("vsa-2+bc",), out=out, task=short(2.0),
        run=RunConfig(eval_episodes=2, train=TrainConfig(epochs=1, progress=False)),
        tube_images=TubeImages(kind="degraded", degrade=Degradation(holes=0.3, max_edge_m=1.0)),
        compare_true_room=True)
    result = run_learn(cfg, progress=False)
    assert list(result.rounds) == ["vsa-2+bc", "vsa-2+bc, true room"]
    for row in result.rounds.values():
        assert row.evaluation is not None
        assert row.evaluation[Domain.NOISE].policy.episodes == 2
    for name in ("policy.pt", "policy.onnx", "results.json", "report.md", "replay_wind.mp4",
                 "trajectory_wind.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert "vsa-2+bc, true room" in (out / "report.md").read_text()
    assert list(read_json(out / "results.json", LearnResult).rounds) == list(result.rounds)
    # the two rows trained on different tube-sample images (the degraded room has holes)
    assert (result.rounds["vsa-2+bc"].final_train_loss
            != result.rounds["vsa-2+bc, true room"].final_train_loss)
    record = round_dir(out / "vsa-2+bc", 0) / ROUND_FILE
    stamp = record.stat().st_mtime_ns
    again = run_learn(cfg, progress=False)  # finished rounds are read back, not redone
    assert record.stat().st_mtime_ns == stamp
    assert json.dumps(to_jsonable(again.rounds)) == json.dumps(to_jsonable(result.rounds))
