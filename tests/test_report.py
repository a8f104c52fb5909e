"""The sweep report on hand-written job files: every number checked against its definition
(Student-t intervals over seeds, first round reaching 90 %, safe/easy, pooled timing), failed
jobs marked, the paper's values beside ours, all files written."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tubeaug.cli import main
from tubeaug.errors import ConfigError
from tubeaug.eval.metrics import TimingSummary
from tubeaug.eval.records import DomainMetrics, EpisodeStats, PolicyEvaluation
from tubeaug.experiments.jobs import JobOutput, write_job
from tubeaug.experiments.records import JOB_FILE, TRAJECTORY_FILE, JobError, JobRecord
from tubeaug.experiments.report import make_report
from tubeaug.experiments.rounds import RoundRecord
from tubeaug.experiments.sweep import claim_results_folder
from tubeaug.experiments.sweep_config import RoundSchedule, SweepConfig
from tubeaug.machine import MachineInfo
from tubeaug.sim.disturbances import Domain

SEEDS = (0, 1, 2)
# success (noise, wind) per seed, per round
BC = {0: [(0.5, 0.0), (0.8, 0.1), (0.95, 0.2)], 1: [(0.4, 0.0), (0.9, 0.0), (1.0, 0.1)],
      2: [(0.6, 0.1), (0.85, 0.0), (0.9, 0.3)]}
VSA = {0: [(1.0, 0.9), (1.0, 0.95)], 1: [(1.0, 0.85), (1.0, 1.0)], 2: [(0.95, 0.8), (1.0, 0.9)]}
DR = {0: [(0.3, 0.2), (0.5, 0.4), (0.7, 0.6)], 1: [(0.2, 0.1), (0.6, 0.5), (0.8, 0.5)]}
TIMES = {"bc": [(0.10, 0.02, 0.05, 0.4)], "vsa-20+bc": [(0.08, 0.01, 0.06, 0.2)],
         "dr+bc": [(0.11, 0.03, 0.07, 0.5)]}


def _stats(success: float, pos: float, vel: float, timing: tuple[float, ...]) -> EpisodeStats:
    mean, std, lo, hi = timing
    return EpisodeStats(episodes=20, success_rate=success, pos_mse=pos, vel_mse=vel,
                        stage_cost=1.0, ms_per_action=TimingSummary(mean, std, lo, hi, mean))


def _round(method: str, seed: int, m: int, k: int, succ: tuple[float, float],
           violations: int = 0) -> RoundRecord:
    rng = np.random.default_rng(seed * 100 + m)
    mean, std, lo, hi = TIMES[method][0]
    domains = {}
    for domain, s in zip((Domain.NOISE, Domain.NOISE_WIND), succ, strict=True):
        gap = float(rng.uniform(5, 50))
        policy = _stats(s, float(rng.uniform(0.1, 0.6)), float(rng.uniform(0.1, 0.6)),
                        (mean + 0.01 * seed, std, lo - 0.001 * seed, hi + 0.01 * seed))
        domains[domain] = DomainMetrics(policy, _stats(1.0, 0.25, 0.5, (0.2, 0.05, 0.1, 0.9)),
                                        gap)
    return RoundRecord(method=method, seed=seed, round=m, demonstrations=(m + 1) * k, samples=0,
                       new_rows=300 * k, train_rows=300 * k, epochs=1,
                       collection_violations=violations, collect_time_s=1.0,
                       train_time_s=9.0 + m, round_time_s=10.0 + m,
                       cumulative_time_s=10.0 * (m + 1) + seed, final_train_loss=0.1,
                       final_val_loss=0.2, evaluation=PolicyEvaluation(domains))


def _job(method: str, seed: int, rounds: list[RoundRecord], k: int,
         error: JobError | None = None) -> JobRecord:
    return JobRecord(method=method, seed=seed, schedule=RoundSchedule(len(rounds) or 3, k),
                     status="failed" if error else "finished", rounds=tuple(rounds), error=error,
                     trajectory=None if error else TRAJECTORY_FILE, wall_time_s=1.0, host="h",
                     pid=1, machine=MachineInfo.here())


def _trajectory(n: int = 50) -> bytes:
    t = np.linspace(0, 2 * np.pi, n + 1)
    x = np.zeros((n + 1, 8))
    x[:, 0], x[:, 1], x[:, 2] = 4 * np.sin(t), 2 * np.sin(2 * t), 1.5
    buf = io.BytesIO()
    np.savez(buf, seed=1_000_000, dt=0.1, outcome="SUCCESS", x=x, x_des=x, u=np.zeros((n, 3)),
             wind=np.ones((n, 3)), expert_outcome="SUCCESS", expert_x=x, expert_x_des=x,
             expert_wind=np.ones((n, 3)), lower=np.array([-4.75, -2.75, 0.5]),
             upper=np.array([4.75, 2.75, 3.0]))
    return buf.getvalue()


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sweep")
    cfg = SweepConfig(preset="synthetic", methods=("bc", "vsa-20+bc", "dr+bc"), seeds=SEEDS,
                      augmented=RoundSchedule(2, 1), baselines=RoundSchedule(3, 2), out=out)
    claim_results_folder(cfg)
    for method, table, k in (("bc", BC, 2), ("vsa-20+bc", VSA, 1), ("dr+bc", DR, 2)):
        for seed, rows in table.items():
            recs = [_round(method, seed, m, k, s, violations=int(method == "dr+bc" and m == 1))
                    for m, s in enumerate(rows)]
            write_job(cfg.job_dir(method, seed), JobOutput(
                _job(method, seed, recs, k), _trajectory() if method == "vsa-20+bc" else None))
    write_job(cfg.job_dir("dr+bc", 2), JobOutput(
        _job("dr+bc", 2, [], 2, JobError("RuntimeError", "simulated fault", "...")), None))
    make_report(out)
    return out


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with open(path) as fh:
        return {r[next(iter(r))]: r for r in csv.DictReader(fh)}


def _t_interval(values: list[float]) -> tuple[float, float, float]:
    v = np.asarray(values, float)
    lo, hi = stats.t.interval(0.95, len(v) - 1, loc=v.mean(), scale=stats.sem(v))
    return float(v.mean()), float(lo), float(hi)


def test_table_1_numbers_follow_their_definitions(results: Path) -> None:
    t1 = _rows(results / "report" / "table_1.csv")
    bc = t1["bc"]
    mean, lo, hi = _t_interval([100 * BC[s][-1][0] for s in SEEDS])
    assert float(bc["success_noise_mean"]) == pytest.approx(mean, rel=1e-5)
    assert float(bc["success_noise_ci_low"]) == pytest.approx(lo, rel=1e-5)
    assert float(bc["success_noise_ci_high"]) == pytest.approx(hi, rel=1e-5)
    gaps = [json.loads((results / "bc" / f"seed_{s}" / JOB_FILE).read_text())["rounds"][-1][
        "evaluation"]["domains"]["noise+wind"]["expert_gap"] for s in SEEDS]
    assert float(bc["expert_gap_wind_mean"]) == pytest.approx(np.mean(gaps), rel=1e-5)
    # seed means of noise success per round: 0.5, 0.85, 0.95 -> first >= 0.9 at 6 demos
    # never >= 0.9 with wind: bounded by the last round's demonstrations
    assert bc["demos_to_90_noise"] == "6" and bc["demos_to_90_wind"] == "> 6"
    assert bc["easy"] == "Yes" and bc["safe"] == "Yes" and bc["demonstrations"] == "6"
    vsa = t1["vsa-20+bc"]
    assert vsa["demos_to_90_noise"] == "1" and vsa["demos_to_90_wind"] == "2"
    dr = t1["dr+bc"]  # collected with wind, violated during collection, one job failed
    assert dr["easy"] == "No" and dr["safe"] == "No"
    assert (dr["finished"], dr["failed"], dr["not_run"]) == ("2", "1", "0")
    assert float(dr["success_wind_mean"]) == pytest.approx(100 * np.mean([0.6, 0.5]), rel=1e-5)


def test_failed_jobs_are_marked_and_paper_values_are_beside_ours(results: Path) -> None:
    report = (results / "report" / "report.md").read_text()
    assert "**FAILED** `dr+bc` seed 2: RuntimeError: simulated fault" in report
    assert "2/3 (1 failed)" in (results / "report" / "table_1.md").read_text()
    # ours / paper: BC's noise success at its final round (mean 95.0) beside the paper's 59.3
    assert "| bc | Yes / Yes | 95.0 / 59.3 |" in report
    assert "0.332" in report and "15.70" in report  # Tables II and III of the paper


def test_table_2_uses_the_best_vsa_method_and_the_expert(results: Path) -> None:
    t2 = _rows(results / "report" / "table_2.csv")
    assert set(t2) == {"vsa-20+bc", "expert"}
    mse = [json.loads((results / "vsa-20+bc" / f"seed_{s}" / JOB_FILE).read_text())["rounds"][-1][
        "evaluation"]["domains"]["noise+wind"]["policy"]["pos_mse"] for s in SEEDS]
    assert float(t2["vsa-20+bc"]["pos_mse_wind_mean"]) == pytest.approx(np.mean(mse), rel=1e-5)
    assert float(t2["expert"]["vel_mse_noise_mean"]) == pytest.approx(0.5)


def test_table_3_pools_timing_as_if_the_samples_were_concatenated(results: Path) -> None:
    t3 = _rows(results / "report" / "table_3.csv")
    row = t3["policy bc"]
    # six evaluations (3 seeds x 2 domains) of equal length with the recorded mean/std
    means = np.array([0.10 + 0.01 * s for s in SEEDS for _ in range(2)])
    std = 0.02
    pooled_std = np.sqrt(np.mean(std ** 2 + means ** 2) - means.mean() ** 2)
    samples = np.concatenate([m + std * np.array([-1.0, 1.0]) for m in means])  # exact moments
    assert samples.std() == pytest.approx(pooled_std)
    assert float(row["mean"]) == pytest.approx(means.mean(), rel=1e-5)
    assert float(row["std"]) == pytest.approx(pooled_std, rel=1e-5)
    assert float(row["min"]) == pytest.approx(0.05 - 0.002, rel=1e-5)
    assert float(row["max"]) == pytest.approx(0.4 + 0.02, rel=1e-5)
    assert float(t3["expert"]["max"]) == pytest.approx(0.9)


def test_all_files_are_written_and_the_cli_regenerates_them(results: Path, capsys) -> None:
    rep = results / "report"
    for name in ("table_1", "table_2", "table_3", "curves"):
        assert (rep / f"{name}.md").is_file() and (rep / f"{name}.csv").is_file()
    for name in ("figure_4", "figure_5", "figure_6", "figure_6_expert"):
        for ext in ("png", "svg"):
            assert (rep / f"{name}.{ext}").stat().st_size > 1000
    assert (results / "vsa-20+bc" / "seed_0" / TRAJECTORY_FILE).is_file()
    curves = list(csv.DictReader(open(rep / "curves.csv")))
    assert [r["demonstrations"] for r in curves if r["method"] == "bc"] == ["2", "4", "6"]
    before = (rep / "table_1.csv").read_text()
    assert main(["report", str(results)]) == 0
    assert "report.md" in capsys.readouterr().out
    assert (rep / "table_1.csv").read_text() == before


def test_a_folder_without_a_sweep_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not a sweep results folder"):
        make_report(tmp_path)


def test_a_partial_folder_gives_every_table_with_missing_cells_marked(tmp_path: Path) -> None:
    # a sweep run across sessions: bc finished for two seeds, dagger not yet started
    cfg = SweepConfig(preset="synthetic", methods=("bc", "dagger"), seeds=SEEDS,
                      augmented=RoundSchedule(2, 1), baselines=RoundSchedule(3, 2), out=tmp_path)
    claim_results_folder(cfg)
    for seed in (0, 1):
        recs = [_round("bc", seed, m, 2, s) for m, s in enumerate(BC[seed])]
        write_job(cfg.job_dir("bc", seed), JobOutput(_job("bc", seed, recs, 2), None))
    make_report(tmp_path)
    t1 = (tmp_path / "report" / "table_1.md").read_text()
    assert "| dagger | Yes | missing | missing | missing |" in t1 and "0/3 (3 not run)" in t1
    assert "2/3 (1 not run)" in t1
    rows = _rows(tmp_path / "report" / "table_1.csv")
    assert rows["bc"]["demos_to_90_noise"] == "6" and rows["bc"]["not_run"] == "1"
    assert rows["dagger"]["not_run"] == "3"
    report = (tmp_path / "report" / "report.md").read_text()
    assert "| dagger | missing / No | missing / 100.0 |" in report  # beside the paper's
