"""The main job end to end on a tiny configuration: an augmentation world other than the
deployment world with the true-room comparison beside it, the job's policy on the test seed
block, every output file, resume, and a results.json from before the test block."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from helpers import record_flights, seeds_flown, short

from tubeaug.eval.evaluate import eval_seeds
from tubeaug.experiments.learn import LearnConfig, LearnResult, make_learn_report, run_learn
from tubeaug.experiments.rounds import ROUND_FILE, RunConfig, collection_seeds, round_dir
from tubeaug.experiments.tube_images import TubeImages
from tubeaug.io import dumps, read_json, to_jsonable
from tubeaug.learning.training.trainer import TrainConfig
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.worlds.world import Degradation


def _without_blocks(data: Any) -> Any:
    """A record as written before the seed blocks were named: no test, no seed_block."""
    if isinstance(data, dict):
        return {k: _without_blocks(v) for k, v in data.items() if k not in ("test", "seed_block")}
    return [_without_blocks(v) for v in data] if isinstance(data, list) else data


def test_the_main_job_with_an_augmentation_world_and_the_true_room_beside_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "learn"
    cfg = LearnConfig(
        preset="tiny", methods=("vsa-2+bc",), out=out, task=short(2.0),
        run=RunConfig(eval_episodes=2, test_episodes=3,
                      train=TrainConfig(epochs=1, progress=False)),
        tube_images=TubeImages(kind="degraded", degrade=Degradation(holes=0.3, max_edge_m=1.0)),
        compare_true_room=True)
    flights = record_flights(monkeypatch)
    result = run_learn(cfg, progress=False)
    assert list(result.rounds) == ["vsa-2+bc", "vsa-2+bc, true room"]
    for row in result.rounds.values():
        assert row.evaluation is not None and row.evaluation.seed_block == "validation"
        assert row.evaluation[Domain.NOISE].policy.episodes == 2
    # the job's policy, and it alone, also flew the test block; the expert the same seeds
    validation, test = set(eval_seeds(2)), set(eval_seeds(3, "test"))
    assert result.test is not None and result.test.seed_block == "test"
    for d in (Domain.NOISE, Domain.NOISE_WIND):
        assert result.test[d].policy.episodes == result.test[d].expert.episodes == 3
    assert seeds_flown(flights, "PolicyAgent") == validation | test
    assert [seeds for name, seeds in flights if set(seeds) == test] == [
        tuple(sorted(test))] * 4  # per domain: the expert, then the first method's policy
    assert seeds_flown(flights, "RTMPCExpert") == validation | test
    assert not test & (validation | set(collection_seeds(0, 0, 1)))  # the demonstration's
    report = (out / "report.md").read_text()
    assert "on the test seed block (seeds 3000000–3000002)" in report
    assert "| test | vsa-2+bc | 3 |" in report and "| validation | vsa-2+bc, true room | 2 |" \
        in report
    for name in ("policy.pt", "policy.onnx", "results.json", "report.md", "replay_wind.mp4",
                 "trajectory_wind.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert "vsa-2+bc, true room" in (out / "report.md").read_text()
    stored = read_json(out / "results.json", LearnResult)
    assert list(stored.rounds) == list(result.rounds) and dumps(stored.test) == dumps(result.test)
    # the two rows trained on different tube-sample images (the degraded room has holes)
    assert (result.rounds["vsa-2+bc"].final_train_loss
            != result.rounds["vsa-2+bc, true room"].final_train_loss)
    record = round_dir(out / "vsa-2+bc", 0) / ROUND_FILE
    test_record = out / "vsa-2+bc" / "evaluation_test.json"
    stamps = record.stat().st_mtime_ns, test_record.stat().st_mtime_ns
    flights.clear()
    again = run_learn(cfg, progress=False)  # finished rounds and the test are read back
    assert (record.stat().st_mtime_ns, test_record.stat().st_mtime_ns) == stamps
    assert not {s for _, seeds in flights for s in seeds} & test  # nothing flown again
    assert json.dumps(to_jsonable(again.rounds)) == json.dumps(to_jsonable(result.rounds))
    assert dumps(again.test) == dumps(result.test)
    # a results.json from before the seed blocks still reads, and reports in its old words
    old = _without_blocks(json.loads((out / "results.json").read_text()))
    (out / "results.json").write_text(json.dumps(old))
    assert read_json(out / "results.json", LearnResult).test is None
    report = make_learn_report(out).read_text()
    assert "2 evaluation episodes per domain on seeds shared with the expert." in report
    assert "seed block" not in report and "Wilson" not in report
