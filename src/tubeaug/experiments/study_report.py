"""The reconstruction study's table, figure and report, from its records alone."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tubeaug.eval.evaluate import records_block_text
from tubeaug.eval.metrics import confidence_interval, wilson_interval
from tubeaug.eval.plots import save_figure
from tubeaug.eval.records import EpisodeStats
from tubeaug.experiments.study import (
    MESH_DIR,
    STUDY_FILE,
    StudyConfig,
    StudyRecord,
)
from tubeaug.io import atomic_write_text, copy_records, read_json
from tubeaug.runner.grid import FAILURE_FILE, RECORD_FILE, JobFailure, read_records
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS, Domain
from tubeaug.tables import csv_text, markdown_table

FORMATS = ("png", "svg")


def _ci(values: list[float], scale: float = 1.0) -> tuple[float, float, float]:
    return confidence_interval(np.asarray(values, dtype=float) * scale)


def _pooled_success(stats: Iterable[EpisodeStats]) -> tuple[float, float, float]:
    """Success rate [%] over the episodes of every seed, with its 95 % Wilson interval."""
    stats = list(stats)
    k = sum(s.outcomes.get("success", 0) for s in stats)
    n = sum(s.episodes for s in stats)
    rate, lo, hi = wilson_interval(k, n)
    return rate * 100.0, lo * 100.0, hi * 100.0


@dataclass(frozen=True)
class StudyRow:
    """One condition's statistics over its seeds.

    Attributes:
        condition, family, level, series: from the condition.
        seeds: records it rests on.
        success: per domain, the success rate [%] over every seed's episodes, with its 95 %
            Wilson interval (low, high).
        gap: per domain, the mean expert gap [%] (over the seeds that have one).
    """

    condition: str
    family: str
    level: float
    series: str
    seeds: int
    success: dict[Domain, tuple[float, float, float]]
    gap: dict[Domain, float]


def rows(cfg: StudyConfig, records: list[StudyRecord]) -> list[StudyRow]:
    """One row per condition (see :class:`StudyRow`)."""
    out = []
    for c in cfg.conditions:
        mine = [r for r in records if r.condition.name == c.name]
        success = {d: _pooled_success(r.evaluation[d].policy for r in mine)
                   for d in DEPLOYMENT_DOMAINS}
        gap = {d: _ci([r.evaluation[d].expert_gap for r in mine])[0] for d in DEPLOYMENT_DOMAINS}
        out.append(StudyRow(c.name, c.family, c.level, c.series, len(mine), success, gap))
    return out


def _fmt(v: float | int | str) -> str:
    if isinstance(v, float):
        return "-" if not np.isfinite(v) else f"{v:.1f}"
    return str(v)


def table(table_rows: list[StudyRow]) -> tuple[str, str]:
    """(Markdown, CSV) of the rows."""
    head = ["condition", "family", "level", "series", "seeds"] + [
        f"{k}_{d}" for d in DEPLOYMENT_DOMAINS
        for k in ("success", "success_lo", "success_hi", "gap")]
    md_rows: list[list[object]] = []
    csv_rows: list[list[object]] = []
    for r in table_rows:
        nums = [v for d in DEPLOYMENT_DOMAINS for v in (*r.success[d], r.gap[d])]
        csv_rows.append([r.condition, r.family, f"{r.level:.6g}", r.series, r.seeds,
                         *(f"{v:.6g}" for v in nums)])
        cells = []
        for d in DEPLOYMENT_DOMAINS:
            mean, lo, hi = r.success[d]
            cells.append(_fmt(mean) if lo == hi or not np.isfinite(lo) else
                         f"{_fmt(mean)} ({_fmt(max(lo, 0.0))}–{_fmt(min(hi, 100.0))})")
        cells += [_fmt(r.gap[d]) for d in DEPLOYMENT_DOMAINS]
        md_rows.append([r.condition, r.seeds, *cells])
    md = markdown_table(["condition", "seeds", "success noise %", "success noise+wind %",
                         "gap noise %", "gap noise+wind %"], md_rows)
    return md, csv_text(head, csv_rows)


def figure(table_rows: list[StudyRow], path: Path) -> list[Path]:
    """Success of every condition: one panel per deployment domain, one bar per condition in
    the table's order (coloured by series: plain or remedy), 95 % intervals as error bars,
    the true room's success dashed."""
    import matplotlib.pyplot as plt

    ref = next((r for r in table_rows if r.family == "reference"), None)
    series = list(dict.fromkeys(r.series for r in table_rows))
    y = np.arange(len(table_rows))[::-1]
    fig, axes = plt.subplots(1, 2, figsize=(10, 0.32 * len(table_rows) + 1.2), sharey=True,
                             squeeze=False)
    for ax, d in zip(axes[0], DEPLOYMENT_DOMAINS, strict=True):
        val, lo, hi = (np.array([r.success[d][n] for r in table_rows]) for n in range(3))
        err = np.nan_to_num(np.vstack([np.clip(val - lo, 0, None), np.clip(hi - val, 0, None)]))
        colours = [f"C{series.index(r.series)}" for r in table_rows]
        ax.barh(y, val, xerr=err, color=colours, capsize=2, height=0.7)
        if ref is not None:
            ax.axvline(ref.success[d][0], color="k", ls="--", lw=0.8)
        ax.set_xlim(0, 103)
        ax.set_xlabel(f"success {d} [%]")
        ax.grid(axis="x", alpha=0.3)
    axes[0, 0].set_yticks(y, [r.condition for r in table_rows], fontsize=7)
    handles = [plt.Rectangle((0, 0), 1, 1, color=f"C{k}") for k in range(len(series))]
    fig.legend(handles, series, fontsize=7, loc="upper center", ncol=len(series))
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))
    return save_figure(fig, path, FORMATS)


def level_figure(table_rows: list[StudyRow], path: Path) -> list[Path]:
    """Success against degradation level: one column per family with two or more levels, one
    row per deployment domain, a line per series, 95 % intervals as error bars, the
    true-room reference dashed (nothing is written when no family has two levels)."""
    import matplotlib.pyplot as plt

    families = [f for f in dict.fromkeys(r.family for r in table_rows)
                if len({r.level for r in table_rows if r.family == f}) > 1]
    if not families:
        return []
    ref = next((r for r in table_rows if r.family == "reference"), None)
    cols = max(1, len(families))
    fig, axes = plt.subplots(2, cols, figsize=(3.2 * cols, 6), squeeze=False, sharey=True)
    for j, fam in enumerate(families):
        mine = [r for r in table_rows if r.family == fam]
        for i, d in enumerate(DEPLOYMENT_DOMAINS):
            ax = axes[i, j]
            for k, series in enumerate(dict.fromkeys(r.series for r in mine)):
                pts = sorted((r for r in mine if r.series == series), key=lambda r: r.level)
                x = np.array([r.level for r in pts])
                y, lo, hi = (np.array([r.success[d][n] for r in pts]) for n in range(3))
                err = np.vstack([np.clip(y - lo, 0, None), np.clip(hi - y, 0, None)])
                ax.errorbar(x, y, yerr=np.nan_to_num(err), marker="o", ms=3, capsize=2,
                            color=f"C{k}", label=series)
            if ref is not None:
                ax.axhline(ref.success[d][0], color="k", ls="--", lw=0.8, label="true room")
            ax.set_ylim(-3, 103)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(fam)
            if i == 1:
                ax.set_xlabel("level")
            if j == 0:
                ax.set_ylabel(f"success {d} [%]")
    if families:
        axes[0, 0].legend(fontsize=7)
    return save_figure(fig, path, FORMATS)


def read_failures(cfg: StudyConfig) -> list[JobFailure]:
    """The failures recorded for the (condition, seed) jobs of the study without a record."""
    out = []
    for c in cfg.conditions:
        for seed in cfg.seeds:
            folder = Path(cfg.out) / c.slug / f"seed_{seed}"
            if (folder / FAILURE_FILE).is_file() and not (folder / RECORD_FILE).is_file():
                out.append(read_json(folder / FAILURE_FILE, JobFailure))
    return out


def make_study_report(out: Path) -> Path:
    """Write ``table.md``/``table.csv``, ``figure.png``/``.svg`` and ``report.md`` of the study in
    ``out`` from ``out/study.json`` and the records."""
    out = Path(out)
    cfg = read_json(out / STUDY_FILE, StudyConfig)
    cfg = dataclasses.replace(cfg, out=out)
    records = read_records(cfg.record_paths(), StudyRecord)
    table_rows = rows(cfg, records)
    md, text = table(table_rows)
    atomic_write_text(out / "table.md", md + "\n")
    atomic_write_text(out / "table.csv", text)
    figure(table_rows, out / "figure")
    levels = level_figure(table_rows, out / "figure_levels")
    machines = sorted({f"{r.machine.cpu} ({', '.join(r.machine.isa)})" for r in records})
    failed = [f"- **FAILED** `{f.job}`: {f.error.type}: {f.error.message}"
              for f in read_failures(cfg)]
    seeds = records_block_text((r.evaluation.seed_block for r in records), cfg.run.eval_episodes,
                               "seeds")
    report = "\n".join([
        "# The reconstruction study", "",
        f"Method `{cfg.method}` from one demonstration per seed; seeds "
        f"{', '.join(map(str, cfg.seeds))}; {cfg.run.train.epochs} epochs"
        f"{_own_training(cfg)}; "
        f"{cfg.run.eval_episodes} evaluation episodes per domain on {seeds} shared with the "
        "expert. Success in % over every seed's episodes with its 95 % Wilson interval "
        "(episodes treated as independent, so the seed-to-seed spread of training is not in "
        "it); expert gap in % (mean over seeds).",
        "", md, "", "![success per condition](figure.png)", "",
        *(["![success against degradation level](figure_levels.png)", ""] if levels else []),
        f"{len(records)} records; measured on {'; '.join(machines)}.", "",
        *([f"{len(failed)} failed (see their {FAILURE_FILE}; rerun the study to retry):", "",
           *failed, ""] if failed else [])])
    atomic_write_text(out / "report.md", report)
    return out / "report.md"


RECONSTRUCTION_FILES = ("report.json", "report.md", "path.json", "contact_sheet.png")


def archive_study(out: Path, dest: Path) -> Path:
    """Copy a study's records (``study.json``, every condition's record or failure, each seed's
    reconstruction report, path and contact sheet; no datasets, checkpoints or meshes) into ``dest``
    and write its report there: a small folder from which :func:`make_study_report` (``tubeaug
    report DEST``) regenerates the table and figures.

    Returns:
        The path of the report.
    """
    out, dest = Path(out), Path(dest)
    cfg = read_json(out / STUDY_FILE, StudyConfig)
    names = [Path(STUDY_FILE)]
    names += [Path(c.slug) / f"seed_{seed}" / name for c in cfg.conditions
              for seed in cfg.seeds for name in (RECORD_FILE, FAILURE_FILE)]
    names += [Path(MESH_DIR) / f"seed_{seed}" / name for seed in cfg.seeds
              for name in RECONSTRUCTION_FILES]
    copy_records(out, dest, names)
    return make_study_report(dest)


def _own_training(cfg: StudyConfig) -> str:
    """The trained conditions that override the method, the epochs or the tube's scale or
    labels, with the values they train with, as a clause ('' if none)."""
    own = []
    keys = {"method", "run.train.epochs", "run.tube_scale", "run.tube_label"}
    for c in cfg.conditions:
        if c.trains and (keys & set(c.overrides)):
            s = cfg.settings(c)
            own.append(f"{c.name}: {s.method}, {s.run.train.epochs} epochs"
                       + (f", tube x{s.run.tube_scale:g}" if "run.tube_scale" in c.overrides
                          and s.run.tube_scale is not None else "")
                       + (f", {s.run.tube_label} labels" if "run.tube_label" in c.overrides
                          else ""))
    return f" (conditions of their own: {'; '.join(own)})" if own else ""
