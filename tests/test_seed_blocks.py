"""Seed blocks: the validation block is the old evaluation seeds, the test block is disjoint from
it and from every other seed range the project flies, the expert and the policy fly the same
seeds of a block, and records from before the blocks were named still read."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import record_flights, seeds_flown, short_task
from scipy import stats

from tubeaug.control.config import ExpertConfig
from tubeaug.control.empirical import calibration_seeds
from tubeaug.errors import ConfigError
from tubeaug.eval.evaluate import (
    SEED_BLOCK_SIZE,
    SEED_BLOCKS,
    ExpertBaseline,
    eval_seeds,
    evaluate_policy,
    records_block_text,
)
from tubeaug.eval.records import EpisodeStats, TimingSummary
from tubeaug.eval.tube_coverage import HELD_OUT_SEED
from tubeaug.experiments.envelope import EnvelopeRecord
from tubeaug.experiments.rounds import RunConfig, collection_seeds
from tubeaug.experiments.study import StudyRecord
from tubeaug.experiments.sweep_config import SweepConfig
from tubeaug.io import read_json
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
N = 100_000  # far more evaluation episodes per domain than any job flies


def test_the_validation_block_is_the_old_evaluation_seeds() -> None:
    assert eval_seeds(20) == eval_seeds(20, "validation") == list(range(1_000_000, 1_000_020))
    assert eval_seeds(3, "test") == [3_000_000, 3_000_001, 3_000_002]


def test_the_blocks_are_disjoint_from_each_other_and_every_other_seed_range() -> None:
    validation, test = set(eval_seeds(N, "validation")), set(eval_seeds(N, "test"))
    collection = {s for method_seed in range(100) for m in range(100)
                  for s in collection_seeds(method_seed, m, 100)}
    held_out = set(range(HELD_OUT_SEED, HELD_OUT_SEED + N))  # tubeaug tube-coverage
    calibration = set(calibration_seeds(ExpertConfig()))  # the empirical tube's flights
    ranges = {"validation": validation, "test": test, "collection": collection,
              "held-out": held_out, "calibration": calibration}
    for a, sa in ranges.items():
        for b, sb in ranges.items():
            assert a == b or not sa & sb, (a, b)
    # whole blocks, not just their first N seeds
    full = [set(range(b, b + SEED_BLOCK_SIZE)) for b in SEED_BLOCKS.values()]
    assert not full[0] & full[1] and HELD_OUT_SEED not in full[0] | full[1]


def test_bad_blocks_and_sizes_and_a_collection_seed_that_reaches_them_are_refused() -> None:
    with pytest.raises(ConfigError) as err:
        eval_seeds(2, "training")
    assert err.value.field == "seed_block"
    with pytest.raises(ConfigError) as err:
        eval_seeds(SEED_BLOCK_SIZE + 1, "test")
    assert err.value.field == "episodes"
    with pytest.raises(ConfigError) as err:
        ExpertBaseline(short_task(1.0), 2, "tset")
    assert err.value.field == "seed_block"
    assert collection_seeds(99, 99, 100)[-1] == 999_999
    with pytest.raises(ConfigError) as err:
        collection_seeds(100, 0, 1)  # 1_000_000: the first validation seed
    assert err.value.field == "seed"


def test_test_episodes_are_counted_and_the_sweeps_fly_none() -> None:
    assert RunConfig().test_episodes == 0
    with pytest.raises(ConfigError) as err:
        RunConfig(test_episodes=-1)
    assert err.value.field == "run.test_episodes"
    with pytest.raises(ConfigError) as err:
        SweepConfig(run=RunConfig(test_episodes=1))
    assert err.value.field == "run.test_episodes"


def test_the_policy_and_the_expert_fly_the_same_seeds_of_the_block(
        monkeypatch: pytest.MonkeyPatch) -> None:
    task = short_task(1.0)
    flights = record_flights(monkeypatch)
    baseline = ExpertBaseline(task, 2, "test")
    # the "policy" is the expert itself: on the same seeds it flies the expert's very episodes
    ev = evaluate_policy(task, task.new_expert, baseline, None)
    assert ev.metrics.seed_block == "test"
    assert seeds_flown(flights, "RTMPCExpert") == set(eval_seeds(2, "test"))
    assert len(flights) == 2 * len(DEPLOYMENT_DOMAINS)  # per domain: the expert, the policy
    for d in DEPLOYMENT_DOMAINS:
        assert [e.seed for e in ev.episodes[d]] == baseline.seeds == eval_seeds(2, "test")
        assert [e.episode.seed for e in baseline.episodes(d)] == baseline.seeds
        m = ev.metrics[d]
        assert m.policy.success_rate == m.expert.success_rate == 1.0
        assert m.policy.stage_cost == m.expert.stage_cost and m.expert_gap == 0.0


def test_the_success_interval_is_the_wilson_score_interval() -> None:
    nan = float("nan")
    s = EpisodeStats(20, 0.95, nan, nan, nan, TimingSummary(nan, nan, nan, nan, nan),
                     {"success": 19, "floor": 1})
    ci = stats.binomtest(19, 20).proportion_ci(method="wilson")
    assert s.success_interval() == pytest.approx((0.95, ci.low, ci.high))


def test_records_from_before_the_blocks_read_as_unnamed_and_keep_their_words() -> None:
    study = read_json(next((RESULTS / "reconstruction").rglob("record.json")), StudyRecord)
    envelope = read_json(next((RESULTS / "envelope-main").rglob("record.json")),
                         EnvelopeRecord)
    assert study.evaluation.seed_block is None and envelope.seed_block is None
    assert records_block_text([None, None], 20, "seeds") == "seeds"
    assert records_block_text([None, "validation"], 20, "seeds") == \
        "the validation seed block (seeds 1000000–1000019)"
