"""Tube coverage against the nonlinear flights, and the empirical tube calibrated on them.

Facts checked: the linear error system never leaves the exact tube (the analytic guarantee,
measured by the same code that measures the flights); on held-out nonlinear flights the exact
tube is never left, the estimate stays in the box the QP imposes, and the empirical tube covers
>= 99 % of the steps in every component; the committed record (docs/results/tube-coverage) is
reproduced by a smaller sample of the same seeds and is the table of docs/expert.md.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import PLANT, short

from tubeaug.cli import main
from tubeaug.control import empirical
from tubeaug.control.config import ExpertConfig
from tubeaug.control.design import compute_tube, design_expert
from tubeaug.control.empirical import calibration_seeds, conformal_quantile, task_design
from tubeaug.control.tube import sample_uncertainty, simulate_errors
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError
from tubeaug.eval.evaluate import eval_seeds
from tubeaug.eval.tube_coverage import (
    HELD_OUT_SEED,
    CoverageReport,
    clopper_pearson,
    component_coverage,
    markdown,
    measure_tube_coverage,
    summary_line,
)
from tubeaug.io import dumps, read_json, write_json
from tubeaug.learning.imitation.augment import TubeLaw
from tubeaug.trajectories.base import reference_windows

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "results" / "tube-coverage" / "coverage.json"
SAMPLE = 8  # held-out flights per domain: the first 8 of the committed record's 100


@pytest.fixture(scope="module")
def sample() -> CoverageReport:
    return measure_tube_coverage(build_task(TaskConfig()), episodes=SAMPLE)


@pytest.fixture(scope="module")
def committed() -> CoverageReport:
    return read_json(RECORD, CoverageReport)


def test_linear_error_system_never_leaves_the_exact_tube() -> None:
    cfg = ExpertConfig(mc_trajectories=300, mc_steps=100)
    d = design_expert(cfg, PLANT)
    exact = compute_tube(cfg, d.errors, d.K, "support")
    assert np.all(d.tube.z.upper <= exact.z.upper)  # the Monte Carlo box lies inside
    n = d.errors.n
    for hold, vertices in ((1, 1.0), (25, 1.0), (5, 0.5)):
        eps = sample_uncertainty(d.errors.eps_max, np.random.default_rng(hold), 100, 150,
                                 vertices, hold)
        xi = simulate_errors(d.errors, eps)
        episode = np.repeat(np.arange(100), 151)
        true = (xi[..., :n] + xi[..., n:]).reshape(-1, n)  # x - x_bar = [I I] xi
        rows = component_coverage(true, exact.z.upper, episode)
        assert all(r.steps_out == 0 and r.worst_ratio <= 1.0 for r in rows)
        assert all(r.worst_ratio > 0.3 for r in rows)  # the errors did explore the tube
        # Z bounds x - x_bar, not x_hat - x_bar = [0 I] xi, which may leave it


def test_clopper_pearson_and_conformal_quantile() -> None:
    lo, hi = clopper_pearson(0, 100)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 100))
    scores = np.arange(1.0, 101.0)[:, None]
    assert conformal_quantile(scores, 0.9)[0] == 91.0  # ceil(101 * 0.9) = 91st smallest
    assert conformal_quantile(scores, 0.999)[0] == 100.0  # rank above n: the largest


def test_nonlinear_flights_stay_in_the_exact_tube_and_the_qp_box(sample) -> None:
    for d in sample.domains:
        assert d.episodes == SAMPLE and d.successes == SAMPLE and d.fallback_steps == 0
        for error in ("true", "estimate"):
            assert all(c.steps_out == 0 and c.worst_ratio < 1.0
                       for c in d.get("support", error).components), (d.domain, error)
        # the flying expert constrains x_hat - x_bar_0 to its (Monte Carlo) box
        assert all(c.steps_out == 0 for c in d.get("monte_carlo", "estimate").components)
        # ... while the true deviation leaves it in roll (the finding)
        assert d.get("monte_carlo").component("roll").fraction_out > 0.2


def test_empirical_tube_covers_99_percent_of_held_out_steps(sample) -> None:
    for d in sample.domains:
        for c in d.get("empirical").components:
            assert c.fraction_out <= 0.01, (d.domain, c)


def test_sample_reproduces_the_committed_record(sample, committed) -> None:
    assert committed.first_seed == sample.first_seed == HELD_OUT_SEED
    assert committed.episodes >= 100 and committed.calibration_episodes >= 100
    for ds, dc in zip(sample.domains, committed.domains, strict=True):
        assert ds.domain == dc.domain and dc.successes == dc.episodes
        for ts, tc in zip(ds.tubes, dc.tubes, strict=True):
            assert (ts.tube, ts.error) == (tc.tube, tc.error)
            for cs, cc in zip(ts.components, tc.components, strict=True):
                where = (ds.domain, ts.tube, ts.error, cs.name)
                assert cs.half_width == pytest.approx(cc.half_width, abs=1e-12), where
                lo, hi = clopper_pearson(cs.steps_out, ds.steps, 0.999)
                assert lo <= cc.fraction_out <= hi, where
                assert cs.worst_ratio <= cc.worst_ratio + 1e-12, where  # 8 of its flights


def test_docs_show_the_committed_record(committed) -> None:
    assert markdown(committed) in (ROOT / "docs" / "expert.md").read_text()
    assert dumps(committed) + "\n" == RECORD.read_text()  # nothing lost, nothing added


def test_record_round_trips(sample, tmp_path: Path) -> None:
    back = read_json(write_json(tmp_path / "c.json", sample), CoverageReport)
    assert dumps(back) == dumps(sample)


def test_seed_ranges_are_apart() -> None:
    cal = set(calibration_seeds(ExpertConfig()))
    assert not cal & set(eval_seeds(100_000))
    assert not cal & set(range(HELD_OUT_SEED, HELD_OUT_SEED + 100_000))
    assert not set(eval_seeds(100_000)) & set(range(HELD_OUT_SEED, HELD_OUT_SEED + 100_000))
    task = build_task(short(1.0))
    with pytest.raises(ConfigError, match="calibration"):
        measure_tube_coverage(task, episodes=10, seed=ExpertConfig().empirical_seed - 5)


def test_empirical_tube_is_selectable_deterministic_and_cached() -> None:
    base = short(4.0)
    cal = dataclasses.replace(base.expert, empirical_episodes=3)
    task = build_task(dataclasses.replace(base, expert=cal))
    tight = build_task(dataclasses.replace(
        base, expert=dataclasses.replace(cal, tube_method="empirical")))
    sampled = build_task(dataclasses.replace(
        base, expert=dataclasses.replace(cal, sampling_tube="empirical")))
    emp = tight.design.tube
    assert emp.method == "empirical" and sampled.design.sampling_tube is emp  # calibrated once
    # tightening by it keeps the Monte Carlo box in the QP's initial constraint
    mc = task.design.tube
    np.testing.assert_array_equal(tight.design.initial_box.upper, mc.z.upper)
    np.testing.assert_array_equal(tight.design.X_bar.upper, task.design.X.upper - emp.z.upper)
    np.testing.assert_array_equal(tight.design.U_bar.upper, task.design.U.upper - emp.ks.upper)
    # sampling from it leaves the expert's constraints as they were
    np.testing.assert_array_equal(sampled.design.X_bar.upper, task.design.X_bar.upper)
    np.testing.assert_array_equal(TubeLaw.of_design(sampled.design).z_upper, emp.z.upper)
    np.testing.assert_array_equal(TubeLaw.of_design(task.design).z_upper, mc.z.upper)
    # the default design is as before: one tube for all three roles
    d = design_expert(ExpertConfig(), PLANT)
    assert d.sampling_tube is d.tube and d.initial_box is d.tube.z
    # deterministic: calibrated again from scratch, the same box
    windows = reference_windows(task.trajectory, task.flight.dt, cal.horizon,
                                task.episode_steps + 1)
    empirical._CACHE.clear()
    again = task_design(dataclasses.replace(cal, tube_method="empirical"), task.plant,
                        task.flight, windows).tube
    np.testing.assert_array_equal(again.z.upper, emp.z.upper)
    np.testing.assert_array_equal(again.ks.upper, emp.ks.upper)


def test_empirical_tube_needs_a_task() -> None:
    with pytest.raises(ConfigError, match="expert.tube_method"):
        design_expert(ExpertConfig(tube_method="empirical"), PLANT)
    with pytest.raises(ConfigError, match="expert.empirical_level"):
        ExpertConfig(empirical_level=1.0)
    with pytest.raises(ConfigError, match="expert.sampling_tube"):
        ExpertConfig(sampling_tube="box")


def test_cli_tube_coverage_json(capsys) -> None:
    code = main(["tube-coverage", "--episodes", "1", "--domain", "noise",
                 "--calibration-episodes", "1", "--json"])
    out, _ = capsys.readouterr()
    assert code == 0 and out.count("\n") == 1
    rec = json.loads(out)
    assert rec["episodes"] == 1 and [d["domain"] for d in rec["domains"]] == ["noise"]
    assert {(t["tube"], t["error"]) for t in rec["domains"][0]["tubes"]} == {
        (t, e) for t in ("monte_carlo", "support", "empirical") for e in ("true", "estimate")}


def test_cli_tube_coverage_writes_the_record_it_prints(tmp_path, capsys) -> None:
    path = tmp_path / "coverage.json"
    code = main(["tube-coverage", "--episodes", "1", "--domain", "noise",
                 "--calibration-episodes", "1", "--out", str(path)])
    out, _ = capsys.readouterr()
    report = read_json(path, CoverageReport)
    assert code == 0 and out == f"{summary_line(report)}\n{markdown(report)}"
