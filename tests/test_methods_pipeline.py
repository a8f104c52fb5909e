"""Method names, the rounds pipeline (resume), and a real learning effect: tube-guided
augmentation (SA) from one demonstration beats plain behaviour cloning under wind."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import short_task

from tubeaug.errors import ConfigError
from tubeaug.eval.evaluate import ExpertBaseline
from tubeaug.experiments.rounds import RunConfig, run_method
from tubeaug.io import dumps
from tubeaug.learning.imitation.imitators import DAgger
from tubeaug.learning.imitation.methods import Method
from tubeaug.learning.imitation.robustifiers import VisualTubeAugmentation
from tubeaug.learning.training.trainer import TrainConfig
from tubeaug.sim.disturbances import Domain


def test_method_names() -> None:
    assert Method.parse("vsa-100+dagger") == Method(DAgger(), VisualTubeAugmentation(100))
    assert Method.parse("DR+BC").collection_domain == "dr"
    sa = Method.parse("sa-50+bc")
    assert not sa.uses_images and sa.incremental and sa.name == "sa-50+bc"
    bc = Method.parse("bc")
    assert bc.uses_images and not bc.augments and not bc.learner_flies(1)
    assert Method.parse("dagger").learner_flies(1) and not Method.parse(
        "dagger").learner_flies(0)
    for bad in ("vsa+bc", "vsa-0+bc", "dr+vsa-10+bc", "gail", "sa-10"):
        with pytest.raises(ConfigError, match="method"):
            Method.parse(bad)


@pytest.fixture(scope="module")
def short_setup():
    return short_task(15.0)  # 150 steps


def _quiet(_msg: str) -> None:
    return None


def test_rounds_are_resumed_not_redone(short_setup, tmp_path: Path) -> None:
    cfg = RunConfig(rounds=2, eval_episodes=2,
                    train=TrainConfig(epochs=1, progress=False, val_fraction=0.0))
    base = ExpertBaseline(short_setup, 2)
    spec = Method.parse("sa-3+bc")
    first = run_method(spec, 1, short_setup, cfg, tmp_path, base, None, log=_quiet)
    assert [r.round for r in first] == [0, 1]
    assert first[1].demonstrations == 2 and first[1].samples == 150 * 3
    stamp = (tmp_path / "round_01" / "round.json").stat().st_mtime_ns
    again = run_method(spec, 1, short_setup, cfg, tmp_path, base, None, log=_quiet)
    assert dumps(again) == dumps(first)
    assert (tmp_path / "round_01" / "round.json").stat().st_mtime_ns == stamp
    # a crash after round 0: remove round 1's marker -> only round 1 is redone, identically
    (tmp_path / "round_01" / "round.json").unlink()
    import shutil

    shutil.rmtree(tmp_path / "round_01" / "train")
    redo = run_method(spec, 1, short_setup, cfg, tmp_path, base, None, log=_quiet)
    def facts(r):
        ev = r.evaluation
        return (ev[Domain.NOISE].policy.success_rate, ev[Domain.NOISE_WIND].policy.success_rate,
                r.final_train_loss, r.samples)

    assert facts(redo[1]) == facts(first[1])
    json.loads((tmp_path / "round_01" / "round.json").read_text())


def test_sa_from_one_demonstration_beats_plain_bc_under_wind(short_setup, tmp_path: Path
                                                             ) -> None:
    """Same demonstration seed, same architecture (state input), same evaluation episodes.
    Plain BC is given many more epochs so that it fits its 150 samples; it still fails under
    wind, where the tube-augmented policy succeeds (the paper's Table I, in small)."""
    base = ExpertBaseline(short_setup, 10)
    results = {}
    for name, epochs in (("sa-20+bc", 4), ("state+bc", 150)):
        cfg = RunConfig(eval_episodes=10, train=TrainConfig(epochs=epochs, progress=False))
        rec = run_method(Method.parse(name), 0, short_setup, cfg, tmp_path / name, base,
                         None, log=_quiet)[-1]
        results[name] = rec
    sa = results["sa-20+bc"].evaluation[Domain.NOISE_WIND]
    bc = results["state+bc"].evaluation[Domain.NOISE_WIND]
    assert sa.policy.success_rate >= 0.7
    assert sa.policy.success_rate >= bc.policy.success_rate + 0.4
    assert np.isfinite(sa.expert_gap)
