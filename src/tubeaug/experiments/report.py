"""``tubeaug report DIR``: the paper's Tables I-III and Figures 4-6 from a sweep's job files.

Every statistic is over seeds (one value per finished job, at the final round unless stated) with
a Student-t 95 % confidence interval (:func:`tubeaug.eval.metrics.confidence_interval`). Failed
and missing jobs are left out of the statistics and listed (the "jobs" column counts them), so a
partially complete folder (a sweep run across sessions) gives every table: a method without a
finished job has its cells marked "missing" (or "failed"). Demonstrations to 90 % success: the
first round whose mean over seeds reaches it, or "> N" when none did by the last round (N
demonstrations: a lower bound).

Outputs in ``DIR/report/``: ``table_1``, ``table_2``, ``table_3`` and ``curves`` (the data of
Figures 4 and 5) as ``.md`` and ``.csv``; ``figure_4``, ``figure_5``, ``figure_6`` (and
``figure_6_expert``) as ``.png`` and ``.svg``; ``report.md`` tying them together.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.eval.metrics import confidence_interval
from tubeaug.eval.records import DomainMetrics
from tubeaug.experiments.records import JOB_FILE, SWEEP_FILE, TRAJECTORY_FILE, read_sweep
from tubeaug.experiments.report_figures import figure_curves, figure_trajectory
from tubeaug.experiments.report_text import report_markdown
from tubeaug.experiments.results import (
    DOMAIN_COLUMNS,
    MISSING,
    MethodResults,
    gap,
    load_results,
    nanmean,
    success,
)
from tubeaug.io import atomic_write_text, copy_records
from tubeaug.sim.disturbances import Domain
from tubeaug.tables import csv_text, markdown_table

# The paper's Table I (SV-C): baselines after 150 demonstrations, VSA after 2.
# (easy, safe, success noise %, success noise+wind %, gap noise %, gap noise+wind %,
#  demonstrations to >= 90 % noise, noise+wind)
PAPER_TABLE_1: dict[str, tuple[str, str, float, float, float, float, str, str]] = {
    "bc": ("Yes", "Yes", 59.3, 0.8, 98.4, 545.7, "-", "-"),
    "dagger": ("Yes", "No", 100.0, 17.0, 8.3, 295.2, "50", "-"),
    "dr+bc": ("No", "Yes", 55.3, 9.3, 128.0, 186.7, "-", "-"),
    "dr+dagger": ("No", "No", 100.0, 91.0, 5.4, 27.3, "40", "120"),
    "vsa-50+bc": ("Yes", "Yes", 100.0, 97.0, 27.4, 24.3, "1", "1"),
    "vsa-50+dagger": ("Yes", "Yes", 100.0, 97.0, 13.6, 17.5, "1", "1"),
    "vsa-100+bc": ("Yes", "Yes", 100.0, 97.5, 11.5, 14.1, "1", "1"),
    "vsa-100+dagger": ("Yes", "Yes", 100.0, 94.5, 8.9, 13.0, "1", "1"),
    "vsa-200+bc": ("Yes", "Yes", 100.0, 97.5, 12.7, 17.9, "1", "1"),
    "vsa-200+dagger": ("Yes", "Yes", 100.0, 99.5, 4.5, 14.9, "1", "1"),
}
# Table II (DAgger+VSA-100 and the expert): MSE position [m^2], velocity [m^2/s^2].
PAPER_TABLE_2 = {"policy": {"pos_noise": 0.332, "pos_wind": 0.593, "vel_noise": 0.579,
                            "vel_wind": 0.626},
                 "expert": {"pos_noise": 0.256, "pos_wind": 0.562, "vel_noise": 0.563,
                            "vel_wind": 0.598}}
# Table III [ms]: mean, std, min, max.
PAPER_TABLE_3 = {"expert (CVXPY)": (15.70, 13.37, 7.37, 76.56),
                 "policy (PyTorch)": (0.89, 0.03, 0.84, 1.02)}


def _fmt(v: float, digits: int = 1) -> str:
    return "-" if not np.isfinite(v) else f"{v:.{digits}f}"


def _ci_cell(values: np.ndarray, scale: float = 1.0, digits: int = 1,
             bounds: tuple[float, float] | None = None) -> tuple[str, list[float]]:
    """Markdown "mean (low–high)" (shown clipped to ``bounds``) and the raw [mean, low, high]."""
    mean, lo, hi = confidence_interval(np.asarray(values) * scale)
    if not np.isfinite(mean):
        return "-", [mean, lo, hi]
    if lo == hi:
        return _fmt(mean, digits), [mean, lo, hi]
    slo, shi = (lo, hi) if bounds is None else (max(lo, bounds[0]), min(hi, bounds[1]))
    return f"{_fmt(mean, digits)} ({_fmt(slo, digits)}–{_fmt(shi, digits)})", [mean, lo, hi]


def table_1(methods: list[MethodResults]) -> tuple[str, str]:
    """Table I as (Markdown, CSV)."""
    md_head = ["method", "easy", "safe", "demos", "succ. noise %", "succ. noise+wind %",
               "gap noise %", "gap noise+wind %", "demos ≥90 % noise", "demos ≥90 % noise+wind",
               "jobs"]
    csv_head = ["method", "easy", "safe", "demonstrations"] + [
        f"{m}_{k}_{s}" for m in ("success", "expert_gap") for k, _ in DOMAIN_COLUMNS
        for s in ("mean", "ci_low", "ci_high")] + [
        "demos_to_90_noise", "demos_to_90_wind", "finished", "failed", "not_run"]
    md_rows: list[Sequence[object]] = []
    csv_rows: list[Sequence[object]] = []
    for mr in methods:
        easy = "Yes" if mr.method.easy else "No"
        if not mr.finished:
            mark = "failed" if mr.failed else MISSING
            md_rows.append([mr.name, easy, mark, mark] + [mark] * 6 + [mr.jobs_cell()])
            csv_rows.append([mr.name, easy, "", ""] + [float("nan")] * 12
                            + ["", "", 0, len(mr.failed), len(mr.missing)])
            continue
        cells, nums = [], []
        for metric, scale in ((success, 100.0), (gap, 1.0)):
            for _, domain in DOMAIN_COLUMNS:
                c, n = _ci_cell(mr.final(domain, metric), scale,
                                bounds=(0.0, 100.0) if metric is success else None)
                cells.append(c)
                nums += n
        demos = next(iter(mr.finished.values())).rounds[-1].demonstrations
        safe = "Yes" if mr.safe() else "No"
        d90 = [mr.demos_to_target(k) for k, _ in DOMAIN_COLUMNS]
        md_rows.append([mr.name, easy, safe, demos, *cells, *d90, mr.jobs_cell()])
        csv_rows.append([mr.name, easy, safe, demos, *nums, *d90, len(mr.finished),
                         len(mr.failed), len(mr.missing)])
    return markdown_table(md_head, md_rows), csv_text(csv_head, csv_rows)


def best_method(methods: list[MethodResults]) -> MethodResults | None:
    """The best finished method of the lowest showcase rank (VSA, as the paper's Table II and
    Fig. 6 show a visuomotor policy; SA if no VSA method finished, else the best of any)."""
    done = [m for m in methods if m.finished]
    if not done:
        return None
    top = min(m.method.showcase_rank for m in done)
    pool = [m for m in done if m.method.showcase_rank == top]
    return min(pool, key=lambda m: (m.rank_key(), m.name))


def table_2(methods: list[MethodResults]) -> tuple[str, str, str | None]:
    """Table II (tracking MSE of the best VSA method and of the expert): (Markdown, CSV, name)."""
    best = best_method(methods)
    head = ["", "pos. noise [m²]", "pos. noise+wind [m²]", "vel. noise [m²/s²]",
            "vel. noise+wind [m²/s²]"]
    csv_head = ["who"] + [f"{q}_mse_{k}_{s}" for q in ("pos", "vel") for k, _ in DOMAIN_COLUMNS
                          for s in ("mean", "ci_low", "ci_high")]
    if best is None:
        return markdown_table(head, []), csv_text(csv_head, []), None
    rows, crow = [], []
    for who in (best.name, "expert"):
        cells, nums = [], []
        for q in ("pos_mse", "vel_mse"):
            for _, domain in DOMAIN_COLUMNS:
                def metric(m: DomainMetrics, q: str = q, who: str = who) -> float:
                    return float(getattr(m.expert if who == "expert" else m.policy, q))
                c, n = _ci_cell(best.final(domain, metric), digits=3)
                cells.append(c)
                nums += n
        rows.append([who, *cells])
        crow.append([who, *nums])
    return markdown_table(head, rows), csv_text(csv_head, crow), best.name


def _pooled(methods: list[MethodResults], who: str) -> list[float]:
    """(mean, std, min, max) [ms] pooled over the final-round evaluations (both domains) of
    the given methods' finished jobs, each evaluation set weighted equally."""
    means: list[float] = []
    stds: list[float] = []
    mins: list[float] = []
    maxs: list[float] = []
    for mr in methods:
        for _, domain in DOMAIN_COLUMNS:
            for stat, acc in (("mean", means), ("std", stds), ("min", mins), ("max", maxs)):
                def metric(m: DomainMetrics, stat: str = stat) -> float:
                    return float(getattr(getattr(m, who).ms_per_action, stat))
                acc += list(mr.final(domain, metric))
    m, s = np.array(means), np.array(stds)
    ok = np.isfinite(m)
    if not ok.any():
        return [float("nan")] * 4
    mean = float(m[ok].mean())
    std = float(np.sqrt(max(np.mean(s[ok] ** 2 + m[ok] ** 2) - mean ** 2, 0.0))) if np.isfinite(
        s[ok]).all() else float("nan")
    return [mean, std, float(np.nanmin(mins)), float(np.nanmax(maxs))]


def table_3(methods: list[MethodResults]) -> tuple[str, str]:
    """Table III (time per action, mean/std/min/max [ms]): the expert, each method's policy."""
    done = [m for m in methods if m.finished]
    # (who, setup, [mean, std, min, max])
    rows = [("expert", "RTMPC on DAQP (condensed QP) + observer", _pooled(done, "expert"))]
    for mr in done:
        setup = "ONNX Runtime, 1 thread" + (" + observer" if not mr.method.uses_images else "")
        rows.append((f"policy {mr.name}", setup, _pooled([mr], "policy")))
    head = ["who", "setup", "mean", "std", "min", "max"]
    md = markdown_table(["who", "setup", "mean [ms]", "std [ms]", "min [ms]", "max [ms]"],
                [[who, setup, *(_fmt(v, 3) for v in ms)] for who, setup, ms in rows])
    return md, csv_text(head, [[who, setup, *ms] for who, setup, ms in rows])


def curves(methods: list[MethodResults]) -> tuple[str, str, list[dict[str, Any]]]:
    """Figures 4 and 5 data as (Markdown, CSV, rows)."""
    rows = [row for m in methods for row in m.curve()]
    head = ["method", "round", "demonstrations", "seeds"] + [
        f"success_{k}{s}" for k, _ in DOMAIN_COLUMNS for s in ("", "_lo", "_hi")] + [
        "cumulative_time_s"]
    table_rows = [[r[h] for h in head] for r in rows]
    md = markdown_table(head, [[c if not isinstance(c, float) else _fmt(c, 3) for c in r]
                       for r in table_rows])
    return md, csv_text(head, table_rows), rows


def paper_comparison(methods: list[MethodResults]) -> str:
    """Our Table I beside the paper's, cell by cell (ours / paper)."""
    head = ["method", "safe", "succ. noise %", "succ. noise+wind %", "gap noise %",
            "gap noise+wind %", "demos ≥90 % noise", "demos ≥90 % noise+wind"]
    rows = []
    for mr in methods:
        paper = PAPER_TABLE_1.get(mr.name)
        if paper is None:
            continue
        if not mr.finished:
            mark = "failed" if mr.failed else MISSING
            rows.append([mr.name, f"{mark} / {paper[1]}",
                         *(f"{mark} / {p:.1f}" for p in paper[2:6]),
                         f"{mark} / {paper[6]}", f"{mark} / {paper[7]}"])
            continue
        ours = [nanmean(mr.final(Domain.NOISE, success)) * 100,
                nanmean(mr.final(Domain.NOISE_WIND, success)) * 100,
                nanmean(mr.final(Domain.NOISE, gap)), nanmean(mr.final(Domain.NOISE_WIND, gap))]
        cells = [f"{_fmt(o)} / {p:.1f}" for o, p in zip(ours, paper[2:6], strict=True)]
        rows.append([mr.name, f"{'Yes' if mr.safe() else 'No'} / {paper[1]}", *cells,
                     f"{mr.demos_to_target('noise')} / {paper[6]}",
                     f"{mr.demos_to_target('wind')} / {paper[7]}"])
    return markdown_table(head, rows) if rows else ""


def archive_records(results_dir: Path, dest: Path) -> Path:
    """Copy a sweep's records (``sweep.json``, every job's ``job.json`` and Fig. 6 file, not the
    datasets and checkpoints) into ``dest`` and write its report there: a small folder from
    which ``tubeaug report dest`` regenerates every table and figure.

    Returns:
        The path of the report's ``report.md``.
    """
    sweep = read_sweep(Path(results_dir))
    dest = Path(dest)
    names: list[str | Path] = [SWEEP_FILE]
    names += [Path(method) / f"seed_{seed}" / name for method in sweep.methods
              for seed in sweep.seeds for name in (JOB_FILE, TRAJECTORY_FILE)]
    copy_records(results_dir, dest, names)
    return make_report(dest)


def make_report(results_dir: Path, figures: bool = True) -> Path:
    """Write the tables, figures and ``report.md`` of a sweep into ``results_dir/report``
    (``figures=False``: the tables and ``report.md`` only, e.g. to audit committed tables).

    Returns:
        The path of ``report.md``.
    """
    results_dir = Path(results_dir)
    sweep, methods = load_results(results_dir)
    out = results_dir / "report"
    out.mkdir(exist_ok=True)
    t1_md, t1_csv = table_1(methods)
    t2_md, t2_csv, best_vsa = table_2(methods)
    t3_md, t3_csv = table_3(methods)
    c_md, c_csv, rows = curves(methods)
    for name, md, text in (("table_1", t1_md, t1_csv), ("table_2", t2_md, t2_csv),
                           ("table_3", t3_md, t3_csv), ("curves", c_md, c_csv)):
        atomic_write_text(out / f"{name}.md", md + "\n")
        atomic_write_text(out / f"{name}.csv", text)
    if figures:
        figure_curves(rows, "demonstrations", "demonstrations collected", out / "figure_4")
        figure_curves(rows, "cumulative_time_s", "cumulative training time (collection + "
                                                 "training) [s]", out / "figure_5")
    best = best_method(methods)
    fig6 = (figure_trajectory(results_dir, best, out, draw=figures) if best is not None
            else None)
    text = report_markdown(sweep, methods, {"t1": t1_md, "t2": t2_md, "t3": t3_md,
                                            "paper": paper_comparison(methods)},
                           best_vsa=best_vsa, fig6=fig6)
    atomic_write_text(out / "report.md", text)
    return out / "report.md"
