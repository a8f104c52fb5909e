"""Every shipped preset loads, and the presets keep the sizes the documentation promises."""

from __future__ import annotations

import pytest

from tubeaug.configs import load_config, preset_names
from tubeaug.experiments.learn import LearnConfig
from tubeaug.experiments.study import StudyConfig
from tubeaug.experiments.sweep_config import SweepConfig

KINDS = {"learn": LearnConfig, "sweep": SweepConfig, "study": StudyConfig}


@pytest.mark.parametrize("prefix", sorted(KINDS))
def test_every_shipped_preset_loads(prefix: str) -> None:
    names = preset_names(prefix)
    assert names, prefix
    for name in names:
        cfg = load_config(KINDS[prefix], prefix, name)
        assert cfg.preset == name, (prefix, name)


def test_the_standard_sweep_reaches_the_baselines_90_percent_points() -> None:
    std = load_config(SweepConfig, "sweep", "standard")
    assert len(std.seeds) >= 3 and std.run.eval_episodes == 20
    for m in ("bc", "dagger", "dr+bc", "dr+dagger"):
        sched = std.schedule(m)
        assert sched.rounds * sched.demos_per_round >= 40, m
    for aug in ("vsa-100", "sa-100"):
        for il in ("bc", "dagger"):
            assert std.schedule(f"{aug}+{il}").rounds == 2, (aug, il)


def test_the_reconstruction_preset_runs_the_whole_chain() -> None:
    cfg = load_config(LearnConfig, "learn", "reconstruction")
    assert cfg.reconstruct is not None and cfg.augment_world is None
    assert cfg.compare_true_room and cfg.methods[0].startswith("vsa-")
    quick = load_config(LearnConfig, "learn", "quick")
    assert quick.methods[0] == "vsa-100+bc" and quick.run.train.batch_size == 32
    # the main job is the chain; the true-room variant is one preset away
    assert quick.reconstruct is not None and quick.run.train.photometric is not None
    true_room = load_config(LearnConfig, "learn", "true_room")
    assert true_room.reconstruct is None and true_room.augment_world is None
    assert true_room.run == quick.run and true_room.methods == quick.methods
