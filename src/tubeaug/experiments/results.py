"""A sweep's results as the report reads them: per method, its finished, failed and missing
jobs, with accessors of the final-round metrics and the learning curve over rounds."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.eval.metrics import confidence_interval
from tubeaug.eval.records import DomainMetrics
from tubeaug.experiments.records import JOB_FILE, JobRecord, SweepRecord, read_job, read_sweep
from tubeaug.experiments.rounds import RoundRecord
from tubeaug.learning.imitation.methods import Method
from tubeaug.sim.disturbances import Domain

#: (column key, domain) of the two deployment domains in tables and CSV headers.
DOMAIN_COLUMNS = (("noise", Domain.NOISE), ("wind", Domain.NOISE_WIND))
SUCCESS_TARGET = 0.9
#: The cell of a statistic without a finished job to compute it from (a partial folder).
MISSING = "missing"
Metric = Callable[[DomainMetrics], float]


def value(record: RoundRecord, domain: Domain, metric: Metric) -> float:
    """``metric`` of a round's evaluation in ``domain`` (NaN when not evaluated)."""
    ev = record.evaluation
    if ev is None or domain not in ev.domains:
        return float("nan")
    return float(metric(ev.domains[domain]))


def success(m: DomainMetrics) -> float:
    return m.policy.success_rate


def gap(m: DomainMetrics) -> float:
    return m.expert_gap


@dataclass
class MethodResults:
    """The jobs of one method: finished ones (with their round records) and the others."""

    name: str
    finished: dict[int, JobRecord]
    failed: dict[int, JobRecord]
    missing: tuple[int, ...]

    @property
    def method(self) -> Method:
        """The method these jobs ran."""
        return Method.parse(self.name)

    def final(self, domain: Domain, metric: Metric) -> np.ndarray:
        """``metric`` in ``domain`` of each finished job's final round (NaN where absent)."""
        return np.array([value(j.rounds[-1], domain, metric) for j in self.finished.values()])

    def jobs_cell(self) -> str:
        n = len(self.finished) + len(self.failed) + len(self.missing)
        extra = [f"{len(self.failed)} failed"] * bool(self.failed) + [
            f"{len(self.missing)} not run"] * bool(self.missing)
        return f"{len(self.finished)}/{n}" + (f" ({', '.join(extra)})" if extra else "")

    def curve(self) -> list[dict[str, Any]]:
        """Per round: demonstrations, success mean/CI per domain, mean cumulative time."""
        jobs = list(self.finished.values())
        n_rounds = min((len(j.rounds) for j in jobs), default=0)
        rows = []
        for m in range(n_rounds):
            recs = [j.rounds[m] for j in jobs]
            row: dict[str, Any] = {"method": self.name, "round": m,
                                   "demonstrations": recs[0].demonstrations,
                                   "seeds": len(recs)}
            for key, domain in DOMAIN_COLUMNS:
                mean, lo, hi = confidence_interval(
                    np.array([value(r, domain, success) for r in recs]),
                    bounds=(0.0, 1.0))
                row.update({f"success_{key}": mean, f"success_{key}_lo": lo,
                            f"success_{key}_hi": hi})
            row["cumulative_time_s"] = float(np.mean([r.cumulative_time_s for r in recs]))
            rows.append(row)
        return rows

    def demos_to_target(self, key: str) -> str:
        """The demonstrations of the first round whose mean success over seeds in domain
        ``key`` reaches :data:`SUCCESS_TARGET`; "> N" when no round reached it (N: the last
        round's demonstrations, a lower bound); :data:`MISSING` without a finished job."""
        rows = self.curve()
        if not rows:
            return MISSING
        for row in rows:
            if np.isfinite(row[f"success_{key}"]) and row[f"success_{key}"] >= SUCCESS_TARGET:
                return str(row["demonstrations"])
        return f"> {rows[-1]['demonstrations']}"

    def safe(self) -> bool:
        return all(r.collection_violations == 0
                   for j in self.finished.values() for r in j.rounds)

    def rank_key(self) -> tuple[float, float, float]:
        """Best = highest wind success, then noise success, then lowest wind expert gap."""
        g = nanmean(self.final(Domain.NOISE_WIND, gap))
        return (-np.nan_to_num(nanmean(self.final(Domain.NOISE_WIND, success)), nan=-1.0),
                -np.nan_to_num(nanmean(self.final(Domain.NOISE, success)), nan=-1.0),
                g if np.isfinite(g) else np.inf)


def load_results(results_dir: Path) -> tuple[SweepRecord, list[MethodResults]]:
    """``sweep.json`` and every method's jobs."""
    sweep = read_sweep(results_dir)
    out = []
    for name in sweep.methods:
        finished: dict[int, JobRecord] = {}
        failed: dict[int, JobRecord] = {}
        missing: list[int] = []
        for seed in sweep.seeds:
            job = read_job(Path(results_dir) / name / f"seed_{seed}" / JOB_FILE)
            if job is None:
                missing.append(seed)
            elif job.finished and job.rounds:
                finished[seed] = job
            else:
                failed[seed] = job
        out.append(MethodResults(name, finished, failed, tuple(missing)))
    return sweep, out


def nanmean(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")
