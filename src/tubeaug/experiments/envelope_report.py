"""The robustness envelope's table (Markdown + CSV) and one plot per family, from its records
alone (``envelope.json`` and every job's ``record.json``); the same records give the same bytes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from tubeaug.eval.evaluate import records_block_text
from tubeaug.experiments.envelope import (
    ENVELOPE_FILE,
    LEVEL_LABELS,
    W_BOUND,
    EnvelopeProtocol,
    EnvelopeRecord,
)
from tubeaug.io import atomic_path, atomic_write_text, copy_records, read_json
from tubeaug.runner.grid import read_records
from tubeaug.tables import csv_text, markdown_table

FORMATS = ("png", "svg")


def _pct(v: float) -> str:
    return "-" if not np.isfinite(v) else f"{100.0 * v:.1f}"


def _outcomes(r: EnvelopeRecord) -> str:
    return ", ".join(f"{k} {n}" for k, n in sorted(r.metrics.policy.outcomes.items()))


def table(records: list[EnvelopeRecord]) -> tuple[str, str]:
    """(Markdown, CSV) with one row per (family, level, method)."""
    md_rows, csv_rows = [], []
    for r in records:
        rate, lo, hi = r.success
        gap = r.metrics.expert_gap
        md_rows.append([r.family, f"{r.level:g}", r.method, r.domain, r.metrics.policy.episodes,
                        f"{_pct(rate)} ({_pct(lo)}–{_pct(hi)})",
                        "-" if not np.isfinite(gap) else f"{gap:.1f}", _outcomes(r)])
        csv_rows.append([r.family, f"{r.level:.6g}", r.method, r.domain,
                         r.metrics.policy.episodes, f"{rate:.6g}", f"{lo:.6g}", f"{hi:.6g}",
                         "" if not np.isfinite(gap) else f"{gap:.6g}",
                         "; ".join(f"{k}={n}"
                                   for k, n in sorted(r.metrics.policy.outcomes.items()))])
    md = markdown_table(["family", "level", "method", "domain", "episodes",
                         "success % (95 % Wilson)", "expert gap %", "outcomes"], md_rows)
    return md, csv_text(["family", "level", "method", "domain", "episodes", "success",
                         "success_lo", "success_hi", "expert_gap", "outcomes"], csv_rows)


def _save(fig: object, stem: Path) -> list[Path]:
    """Save ``fig`` as PNG and SVG without a creation date, so that they are reproducible."""
    import matplotlib.pyplot as plt

    written = []
    for fmt in FORMATS:
        target = stem.with_suffix("." + fmt)
        meta = {"Date": None} if fmt == "svg" else {"Software": None}
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=120, bbox_inches="tight",  # type: ignore[attr-defined]
                        metadata=meta)
        written.append(target)
    plt.close(fig)  # type: ignore[arg-type]
    return written


def family_figure(records: list[EnvelopeRecord], family: str, methods: list[str],
                  stem: Path) -> list[Path]:
    """Success [%] against level: one line per method, its 95 % Wilson band shaded; W's bound
    dashed on the wind family."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with matplotlib.rc_context({"svg.hashsalt": "tubeaug-envelope"}):
        fig, ax = plt.subplots(figsize=(5.0, 3.4))
        for k, m in enumerate(methods):
            pts = sorted((r for r in records if r.family == family and r.method == m),
                         key=lambda r: r.level)
            if not pts:
                continue
            x = np.array([r.level for r in pts])
            y, lo, hi = (100.0 * np.array([r.success[n] for r in pts]) for n in range(3))
            ax.plot(x, y, marker="o", ms=3, color=f"C{k}", label=m)
            ax.fill_between(x, lo, hi, color=f"C{k}", alpha=0.15, lw=0)
        if family == "wind":
            ax.axvline(W_BOUND, color="k", ls="--", lw=0.8, label="W bound")
        ax.set_ylim(-3, 103)
        ax.set_xlabel(LEVEL_LABELS[family])
        ax.set_ylabel("success [%]")
        ax.set_title(family)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        return _save(fig, stem)


def _seeds(records: list[EnvelopeRecord], n: int) -> str:
    return records_block_text((r.seed_block for r in records), n, "the evaluation seeds")


def make_envelope_report(out: Path) -> Path:
    """Write ``table.md``/``table.csv``, ``envelope_<family>.png/.svg`` and ``report.md`` of
    the envelope in ``out`` from ``out/envelope.json`` and the records."""
    out = Path(out)
    stored = read_json(out / ENVELOPE_FILE, EnvelopeProtocol)
    cfg = dataclasses.replace(stored.config, out=out)
    records = read_records(cfg.record_paths(), EnvelopeRecord)
    md, text = table(records)
    atomic_write_text(out / "table.md", md + "\n")
    atomic_write_text(out / "table.csv", text)
    figures = []
    for f in cfg.families:
        if any(r.family == f for r in records):
            family_figure(records, f, list(cfg.methods), out / f"envelope_{f}")
            figures += [f"![{f}](envelope_{f}.png)", ""]
    expected = sum(len(cfg.levels.of(f)) for f in cfg.families) * len(cfg.methods)
    machines = sorted({f"{r.machine.cpu} ({', '.join(r.machine.isa)})" for r in records})
    report = "\n".join([
        "# The robustness envelope", "",
        f"Methods: {', '.join(cfg.methods)}; {cfg.eval_episodes} episodes per (method, family, "
        f"level) on {_seeds(records, cfg.eval_episodes)} every method shares, the expert flying "
        "the same seeds "
        "on the same perturbed plant (its design is the nominal one). Success in % with its "
        "95 % Wilson interval; expert gap in % over the episodes both succeeded.", "",
        md, "", *figures,
        f"{len(records)} of {expected} records; measured on {'; '.join(machines) or '-'}.", ""])
    atomic_write_text(out / "report.md", report)
    return out / "report.md"


def archive_envelope(out: Path, dest: Path) -> Path:
    """Copy the envelope's records (``envelope.json`` and every ``record.json``; the policy
    files are not copied) into ``dest`` and write its report there, from which
    :func:`make_envelope_report` regenerates it.

    Returns:
        The path of the report.
    """
    out, dest = Path(out), Path(dest)
    cfg = dataclasses.replace(read_json(out / ENVELOPE_FILE, EnvelopeProtocol).config, out=out)
    names = [Path(ENVELOPE_FILE)] + [p.relative_to(out) for p in cfg.record_paths()]
    copy_records(out, dest, names)
    return make_envelope_report(dest)
