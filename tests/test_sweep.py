"""Evaluation sweeps: config checks, refusal to mix configurations, failed jobs, a sweep killed
at a random moment and resumed, the Ray backend against the local one."""

from __future__ import annotations

import dataclasses
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import short

from tubeaug.cli import main
from tubeaug.configs import load_config
from tubeaug.errors import ConfigError
from tubeaug.experiments.records import JOB_FILE, SWEEP_FILE, comparable, read_job
from tubeaug.experiments.report import make_report
from tubeaug.experiments.rounds import RunConfig
from tubeaug.experiments.sweep import claim_results_folder, run_sweep
from tubeaug.experiments.sweep_config import RoundSchedule, SweepConfig
from tubeaug.learning.training.trainer import TrainConfig
from tubeaug.runner.grid import folder_lock

TINY_YAML = """\
preset: tiny
methods: [state+bc, sa-5+bc]
seeds: [0]
augmented: {rounds: 2, demos_per_round: 1}
baselines: {rounds: 2, demos_per_round: 1}
task: {trajectory: {lemniscate: {duration: 4.0}}}
workers: 1
run:
  eval_episodes: 2
  train: {epochs: 2}
"""


def tiny(out: Path, **changes) -> SweepConfig:
    """Two state-input methods (no rendering), 2 rounds, 2 epochs, 2 episodes of 4 s."""
    cfg = SweepConfig(preset="tiny", methods=("state+bc", "sa-5+bc"), seeds=(0,),
                      augmented=RoundSchedule(2, 1), baselines=RoundSchedule(2, 1),
                      run=RunConfig(eval_episodes=2, train=TrainConfig(epochs=2)),
                      task=short(4.0), out=out, workers=1)
    return dataclasses.replace(cfg, **changes)


def jobs_of(out: Path, cfg: SweepConfig) -> dict[str, object]:
    return {f"{m}/{s}": comparable(read_job(cfg.job_dir(m, s) / JOB_FILE))
            for m in cfg.methods for s in cfg.seeds}


def report_tables(out: Path) -> dict[str, str]:
    """The report's result tables, timing columns removed (they differ between runs)."""
    make_report(out)
    rep = out / "report"
    tables = {n: (rep / f"{n}.csv").read_text() for n in ("table_1", "table_2")}
    lines = (rep / "curves.csv").read_text().splitlines()
    head = lines[0].split(",")
    keep = [i for i, h in enumerate(head) if h != "cumulative_time_s"]
    tables["curves"] = "\n".join(",".join(row.split(",")[i] for i in keep) for row in lines)
    return tables


def test_unknown_method_or_preset_is_a_config_error(capsys) -> None:
    with pytest.raises(ConfigError,
                       match="preset.*unknown preset 'nope'.*paper, paper_curves, quick"):
        load_config(SweepConfig, "sweep", "nope")
    with pytest.raises(ConfigError, match="method.*unknown method 'gail'"):
        dataclasses.replace(load_config(SweepConfig, "sweep", "quick"), methods=("bc", "gail"))
    with pytest.raises(ConfigError, match="backend"):
        tiny(Path("x"), backend="slurm")
    with pytest.raises(ConfigError, match="ray_address.*--backend ray"):
        tiny(Path("x"), ray_address="127.0.0.1:6379")
    with pytest.raises(ConfigError, match="ray_max_retries.*>= 0"):
        tiny(Path("x"), ray_max_retries=-1)
    assert main(["sweep", "--preset", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown preset 'nope'" in err[0]


def test_cli_options_reach_the_config(monkeypatch) -> None:
    import tubeaug.experiments.sweep as sweep

    seen = []
    monkeypatch.setattr(sweep, "run_sweep", seen.append)
    assert main(["sweep", "--preset", "paper", "--methods", "bc", "VSA-50+DAgger", "--seeds",
                 "3", "4", "--out", "somewhere", "--backend", "ray", "--workers", "3",
                 "--gpus-per-task", "0.5", "--ray-max-retries", "5", "--device", "cuda"]) == 0
    cfg = seen[0]
    assert cfg.preset == "paper" and cfg.methods == ("bc", "vsa-50+dagger")
    assert cfg.seeds == (3, 4) and cfg.out == Path("somewhere") and cfg.workers == 3
    assert (cfg.backend, cfg.gpus_per_task, cfg.device) == ("ray", 0.5, "cuda")
    assert cfg.ray_max_retries == 5
    assert cfg.run.train.epochs == 50  # the rest from the preset


def test_presets_follow_the_paper_protocol() -> None:
    paper = load_config(SweepConfig, "sweep", "paper")
    assert paper.seeds == tuple(range(10)) and paper.run.train.epochs == 50
    assert paper.run.eval_episodes == 20
    for s in (50, 100, 200):
        for il in ("bc", "dagger"):
            assert f"vsa-{s}+{il}" in paper.methods
            assert paper.schedule(f"vsa-{s}+{il}") == RoundSchedule(2, 1)
    for m in ("bc", "dagger", "dr+bc", "dr+dagger"):
        assert paper.schedule(m) == RoundSchedule(15, 10)
    quick = load_config(SweepConfig, "sweep", "quick")
    assert quick.schedule("vsa-20+bc") == RoundSchedule(2, 1) and len(quick.seeds) >= 2


def test_paper_curves_takes_each_baseline_to_its_paper_90_percent_point() -> None:
    cfg = load_config(SweepConfig, "sweep", "paper_curves")
    assert cfg.seeds == (0, 1, 2) and cfg.out == Path("runs/paper-curves")
    t = cfg.run.train
    assert (t.epochs, t.lr, t.batch_size, t.precision) == (50, 1e-3, 32, "fp32")
    for m in ("bc", "dagger", "dr+bc"):
        assert cfg.schedule(m) == RoundSchedule(5, 10)  # to 50 demonstrations
    assert cfg.schedule("dr+dagger") == RoundSchedule(12, 10)  # to 120
    for m in ("vsa-100+bc", "vsa-100+dagger", "sa-100+bc", "sa-100+dagger"):
        assert cfg.schedule(m) == RoundSchedule(2, 1)
    assert len(cfg.methods) == 8


def test_a_method_schedule_replaces_its_familys_and_is_part_of_the_protocol(
        tmp_path: Path) -> None:
    cfg = dataclasses.replace(tiny(tmp_path), schedules={"DR+DAgger": RoundSchedule(3, 2)})
    assert cfg.schedules == {"dr+dagger": RoundSchedule(3, 2)}  # the canonical name
    assert cfg.schedule("dr+dagger") == RoundSchedule(3, 2)
    assert cfg.schedule("dr+bc") == cfg.baselines
    claim_results_folder(cfg)
    stored = json.loads((tmp_path / SWEEP_FILE).read_text())
    assert stored["config"]["schedules"] == {"dr+dagger": {"rounds": 3, "demos_per_round": 2}}
    with pytest.raises(ConfigError, match=r"schedules"):
        claim_results_folder(dataclasses.replace(cfg, schedules={}))
    with pytest.raises(ConfigError, match="schedules"):
        dataclasses.replace(cfg, schedules={"dagger": RoundSchedule(2, 1),
                                            "DAgger": RoundSchedule(3, 1)})


def test_a_folder_of_another_configuration_is_refused(tmp_path: Path) -> None:
    cfg = tiny(tmp_path)
    claim_results_folder(cfg)
    other = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, train=TrainConfig(epochs=3)))
    with pytest.raises(ConfigError, match=r"run\.train\.epochs \(2 there, 3 now\).*--out"):
        claim_results_folder(other)
    with pytest.raises(ConfigError, match=r"baselines\.rounds"):
        claim_results_folder(dataclasses.replace(cfg, baselines=RoundSchedule(3, 1)))
    # more methods and seeds, another backend or worker count: the same sweep, continued
    more = dataclasses.replace(cfg, methods=("sa-5+bc", "sa-7+bc"), seeds=(1,), workers=2,
                               backend="ray", ray_max_retries=0)
    claim_results_folder(more)
    stored = json.loads((tmp_path / SWEEP_FILE).read_text())
    assert stored["methods"] == ["state+bc", "sa-5+bc", "sa-7+bc"] and stored["seeds"] == [0, 1]
    with folder_lock(tmp_path), pytest.raises(ConfigError, match="another sweep is writing"):
        run_sweep(cfg, progress=False)  # two sweeps never write into one folder at once


def test_ray_address_that_does_not_answer_is_a_quick_config_error(tmp_path: Path) -> None:
    cfg = tiny(tmp_path, backend="ray", ray_address="127.0.0.1:1")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="ray_address.*no Ray cluster answers at '127.0.0.1:1'"):
        run_sweep(cfg, progress=False)
    assert time.perf_counter() - t0 < 10.0
    with pytest.raises(ConfigError, match="ray_address.*not host:port"):
        run_sweep(tiny(tmp_path, backend="ray", ray_address="nonsense"), progress=False)


def test_a_failing_job_is_recorded_the_sweep_goes_on_and_the_report_marks_it(
        tmp_path: Path) -> None:
    cfg = tiny(tmp_path)
    # a corrupt round file (e.g. a disk error): resuming that job raises
    bad = cfg.job_dir("sa-5+bc", 0) / "round_00"
    bad.mkdir(parents=True)
    (bad / "round.json").write_text("{not json")
    summary = run_sweep(cfg, progress=False)
    assert summary.failed == (("sa-5+bc", 0),) and summary.finished == (("state+bc", 0),)
    job = read_job(cfg.job_dir("sa-5+bc", 0) / JOB_FILE)
    assert job is not None and job.status == "failed" and job.error is not None
    assert job.error.type == "ConfigError" and "is not readable JSON" in job.error.message
    assert "Traceback" in job.error.traceback and "run_method" in job.error.traceback
    ok = read_job(cfg.job_dir("state+bc", 0) / JOB_FILE)
    assert ok is not None and ok.status == "finished" and [r.round for r in ok.rounds] == [0, 1]
    assert (cfg.job_dir("state+bc", 0) / "trajectory_wind.npz").is_file()
    report = make_report(tmp_path).read_text()
    assert "**FAILED** `sa-5+bc` seed 0: ConfigError" in report
    row = next(line for line in (tmp_path / "report" / "table_1.md").read_text().splitlines()
               if line.startswith("| sa-5+bc"))
    assert "failed" in row and "0/1 (1 failed)" in row
    # fixed and rerun: the finished job is skipped, the failed one is retried
    (bad / "round.json").unlink()
    stamp = (cfg.job_dir("state+bc", 0) / JOB_FILE).stat().st_mtime_ns
    again = run_sweep(cfg, progress=False)
    assert again.skipped == (("state+bc", 0),) and again.finished == (("sa-5+bc", 0),)
    assert (cfg.job_dir("state+bc", 0) / JOB_FILE).stat().st_mtime_ns == stamp


def _cli_sweep(yaml_file: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tubeaug.cli", "sweep", "--config",
                             str(yaml_file), "--out", str(out)],
                            env={**os.environ, "OMP_NUM_THREADS": "1"},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_a_sweep_killed_at_a_random_moment_resumes_to_the_same_report(tmp_path: Path) -> None:
    """The reference runs uninterrupted through the CLI, timed from the moment its first job
    folder appears to its end; a second CLI sweep is killed (SIGKILL) at a random moment of
    that span, then resumed; job records and report tables must equal the reference's."""
    yaml_file = tmp_path / "tiny.yaml"
    yaml_file.write_text(TINY_YAML)
    ref_dir, cut_dir = tmp_path / "reference", tmp_path / "killed"
    cfg = dataclasses.replace(load_config(SweepConfig, "sweep", config=yaml_file), out=ref_dir)
    assert cfg == tiny(ref_dir)
    t0 = time.perf_counter()
    proc, t_first = _cli_sweep(yaml_file, ref_dir), None
    while proc.poll() is None:
        if t_first is None and (ref_dir / "state+bc").exists():
            t_first = time.perf_counter() - t0
        time.sleep(0.05)
    t_end = time.perf_counter() - t0
    assert proc.returncode == 0 and t_first is not None
    delay = random.Random().uniform(t_first, t_end)
    proc = _cli_sweep(yaml_file, cut_dir)
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    why = f"killed {delay:.2f} s after the start (jobs from {t_first:.1f} s to {t_end:.1f} s)"
    resumed = run_sweep(dataclasses.replace(cfg, out=cut_dir), progress=False)
    assert not resumed.failed, why
    assert jobs_of(cut_dir, cfg) == jobs_of(ref_dir, cfg), why
    assert report_tables(cut_dir) == report_tables(ref_dir), why


@pytest.mark.slow
def test_ray_backend_gives_the_local_backends_results(tmp_path: Path) -> None:
    local = tiny(tmp_path / "local")
    on_ray = tiny(tmp_path / "ray", backend="ray", workers=1)
    run_sweep(local, progress=False)
    summary = run_sweep(on_ray, progress=False)
    assert summary.finished == (("state+bc", 0), ("sa-5+bc", 0)) or set(summary.finished) == {
        ("state+bc", 0), ("sa-5+bc", 0)}
    assert jobs_of(tmp_path / "ray", on_ray) == jobs_of(tmp_path / "local", local)
    assert report_tables(tmp_path / "ray") == report_tables(tmp_path / "local")
