"""``tubeaug tube-coverage``: how often the deviations of nonlinear flights leave each tube.

The expert flies held-out seeded episodes of the nonlinear simulator in each deployment domain
(:func:`tubeaug.eval.expert.fly_expert`, batched). At every control step t two deviations from
the MPC's nominal state x_bar*_0,t are compared with three tubes, per state component:

* the true deviation x_t - x_bar*_0,t (what the tube promises to bound);
* the estimation-side deviation x_hat_t - x_bar*_0,t (which the QP's initial constraint keeps
  inside the box it uses, except at fallback steps);

* the Monte Carlo tube and the exact (support) tube of the linear error system
  (:mod:`tubeaug.control.tube`), and the empirical tube calibrated on other flights
  (:mod:`tubeaug.control.empirical`).

For each (domain, tube, deviation, component): the steps where |deviation| > half-width + 1e-6
(x_hat - x_bar*_0 sits ON the boundary of the box the QP constrains it to whenever that
constraint is active; the margin keeps the QP's round-off from counting as an exit), their
fraction with a 95 % Clopper-Pearson interval (steps counted as independent trials; the steps
of one flight are correlated, so the interval is narrower than the flight-to-flight spread),
the episodes with at least one such step, and the worst ratio |deviation| / half-width.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import binomtest

from tubeaug.control.design import compute_tube, design_expert
from tubeaug.control.empirical import (
    Deviations,
    calibration_config,
    calibration_seeds,
    empirical_tube,
)
from tubeaug.control.tube import TUBE_METHODS, Tube
from tubeaug.dynamics.state import STATE_NAMES
from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.eval.expert import fly_expert
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS, Domain, check_domain
from tubeaug.tables import markdown_table

HELD_OUT_SEED = 2_000_000  # first held-out seed: apart from evaluation and calibration seeds
ERRORS: tuple[str, ...] = ("true", "estimate")  # x - x_bar and x_hat - x_bar
BATCH = 50
CONFIDENCE = 0.95
BOUNDARY_TOL = 1e-6  # [m, m/s, rad]: a deviation on the tube's boundary is inside


@dataclass(frozen=True)
class ComponentCoverage:
    """One state component against one tube.

    Attributes:
        name: the component (x, y, z [m], vx, vy, vz [m/s], roll, pitch [rad]).
        half_width: the tube's half-width on it [m, m/s, rad].
        steps_out: steps where |deviation| > half_width + BOUNDARY_TOL.
        fraction_out: steps_out / steps.
        ci_low, ci_high: 95 % Clopper-Pearson interval of the fraction.
        episodes_out: episodes with at least one step out.
        worst_ratio: largest |deviation| / half_width over all steps.
    """

    name: str
    half_width: float
    steps_out: int
    fraction_out: float
    ci_low: float
    ci_high: float
    episodes_out: int
    worst_ratio: float


@dataclass(frozen=True)
class TubeCoverage:
    """One tube against one deviation.

    Attributes:
        tube: "monte_carlo", "support" (exact) or "empirical".
        error: "true" (x - x_bar*_0) or "estimate" (x_hat - x_bar*_0).
        components: per state component, in state order.
    """

    tube: str
    error: str
    components: tuple[ComponentCoverage, ...]

    def __post_init__(self) -> None:
        require(self.tube in TUBE_METHODS, "coverage.tube", f"unknown tube {self.tube!r}")
        require(self.error in ERRORS, "coverage.error", f"must be one of {ERRORS}")

    def component(self, name: str) -> ComponentCoverage:
        """The entry of component ``name``."""
        return next(c for c in self.components if c.name == name)


@dataclass(frozen=True)
class DomainCoverage:
    """The flights of one domain against every tube.

    Attributes:
        domain: the deployment domain.
        episodes: flights.
        successes: flights that reached the end.
        steps: control steps of all flights (the trials of every fraction).
        fallback_steps: steps where the QP failed and the shifted plan was used.
        tubes: one entry per (tube, deviation).
    """

    domain: Domain
    episodes: int
    successes: int
    steps: int
    fallback_steps: int
    tubes: tuple[TubeCoverage, ...]

    def get(self, tube: str, error: str = "true") -> TubeCoverage:
        """The entry of ``tube`` against the deviation ``error``."""
        return next(t for t in self.tubes if t.tube == tube and t.error == error)


@dataclass(frozen=True)
class CoverageReport:
    """What ``tubeaug tube-coverage`` measures (see the module docstring).

    Attributes:
        trajectory: the reference's kind.
        flown_tube: the tube that tightened the constraints of the expert that flew.
        first_seed: seed of the first held-out flight (flight i: first_seed + i).
        episodes: held-out flights per domain.
        empirical_level: quantile level of the empirical tube.
        calibration_first_seed: seed of the empirical tube's first calibration flight.
        calibration_episodes: its calibration flights per domain.
        domains: per deployment domain.
    """

    trajectory: str
    flown_tube: str
    first_seed: int
    episodes: int
    empirical_level: float
    calibration_first_seed: int
    calibration_episodes: int
    domains: tuple[DomainCoverage, ...]

    def domain(self, domain: str) -> DomainCoverage:
        """The entry of ``domain``."""
        return next(d for d in self.domains if d.domain == Domain(domain))


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact binomial interval of k successes in n trials."""
    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def component_coverage(deviation: np.ndarray, half_width: np.ndarray, episode: np.ndarray,
                       names: Sequence[str] = STATE_NAMES) -> tuple[ComponentCoverage, ...]:
    """Coverage of the deviations (T, k) by the box [-half_width, half_width] (k,); episode
    (T,) gives each step's episode index."""
    ratio = np.abs(deviation) / half_width
    out = np.abs(deviation) > half_width + BOUNDARY_TOL
    n = int(deviation.shape[0])
    require(n > 0, "coverage.episodes", "no steps were flown")
    rows = []
    for j, name in enumerate(names):
        k = int(out[:, j].sum())
        lo, hi = clopper_pearson(k, n)
        rows.append(ComponentCoverage(
            name=name, half_width=float(half_width[j]), steps_out=k, fraction_out=k / n,
            ci_low=lo, ci_high=hi, episodes_out=int(np.unique(episode[out[:, j]]).size),
            worst_ratio=float(ratio[:, j].max())))
    return tuple(rows)


def coverage_tubes(task: Task) -> dict[str, Tube]:
    """The three tubes of the task's configuration: Monte Carlo, exact and empirical (the last
    calibrated on the calibration flights, cached)."""
    cfg = task.expert
    mc = design_expert(calibration_config(cfg), task.plant)
    return {
        "monte_carlo": mc.tube,
        "support": compute_tube(calibration_config(cfg), mc.errors, mc.K, "support"),
        "empirical": empirical_tube(cfg, task.plant, task.flight, task.windows),
    }


def fly_domain(task: Task, domain: str, seeds: Sequence[int]) -> Deviations:
    """The expert of ``task`` flies one episode per seed in ``domain``; its deviations."""
    parts = []
    for start in range(0, len(seeds), BATCH):
        flown = fly_expert(task, domain, list(seeds[start:start + BATCH]))
        parts.append(Deviations.of([f.episode for f in flown], [f.record for f in flown],
                                   task.design.K))
    return Deviations.concat(parts)


def domain_coverage(domain: str, dev: Deviations, tubes: dict[str, Tube]) -> DomainCoverage:
    """The coverage of one domain's deviations by each tube."""
    entries = []
    for name, tube in tubes.items():
        for error in ERRORS:
            values = dev.true if error == "true" else dev.estimate
            entries.append(TubeCoverage(tube=name, error=error, components=component_coverage(
                values, tube.z.upper, dev.episode)))
    return DomainCoverage(domain=Domain(domain), episodes=dev.n_episodes,
                          successes=dev.successes, steps=int(dev.true.shape[0]),
                          fallback_steps=int(dev.fallback.sum()), tubes=tuple(entries))


def measure_tube_coverage(task: Task, episodes: int = 100, seed: int = HELD_OUT_SEED,
                          domains: Sequence[str] = DEPLOYMENT_DOMAINS) -> CoverageReport:
    """Fly ``episodes`` held-out flights per domain (seeds ``seed + i``) and measure how often
    their deviations leave each tube (see the module docstring).

    Raises:
        ConfigError: no episodes, a negative seed, an unknown domain, or held-out seeds that
            overlap the empirical tube's calibration seeds.
    """
    require(episodes > 0, "episodes", f"must be a positive number of flights, got {episodes}")
    require(seed >= 0, "seed", f"must be a non-negative integer, got {seed}")
    cfg = task.expert
    cal = calibration_seeds(cfg)
    require(seed + episodes <= cal[0] or seed > cal[-1], "seed",
            f"held-out flights {seed}..{seed + episodes - 1} overlap the empirical tube's "
            f"calibration flights {cal[0]}..{cal[-1]} (expert.empirical_seed)")
    doms = [check_domain(d, "domain") for d in domains]
    tubes = coverage_tubes(task)
    seeds = list(range(seed, seed + episodes))
    per_domain = tuple(domain_coverage(d, fly_domain(task, d, seeds), tubes) for d in doms)
    return CoverageReport(
        trajectory=task.config.trajectory.kind, flown_tube=task.design.tube.method,
        first_seed=seed, episodes=episodes, empirical_level=cfg.empirical_level,
        calibration_first_seed=cal[0], calibration_episodes=len(cal), domains=per_domain)


TUBE_LABELS = {"monte_carlo": "Monte Carlo", "support": "exact", "empirical": "empirical"}
ERROR_LABELS = {"true": "x − x̄", "estimate": "x̂ − x̄"}


def markdown(report: CoverageReport) -> str:
    """Two Markdown tables: the tubes' half-widths and, per domain, tube and deviation, the
    percentage of steps out (Clopper-Pearson 95 % upper bound) and the worst ratio."""
    names = [c.name for c in report.domains[0].tubes[0].components]
    widths = [[TUBE_LABELS[t.tube], *(f"{c.half_width:.3f}" for c in t.components)]
              for t in report.domains[0].tubes if t.error == "true"]
    out = [[d.domain, TUBE_LABELS[t.tube], ERROR_LABELS[t.error],
            *(f"{100 * c.fraction_out:.2f} (≤ {100 * c.ci_high:.2f}) · {c.worst_ratio:.2f}"
              for c in t.components)]
           for d in report.domains for t in d.tubes]
    return (markdown_table(["tube", *names], widths) + "\n\n"
            + markdown_table(["domain", "tube", "deviation", *names], out) + "\n")


def summary_line(report: CoverageReport) -> str:
    """What was flown, in one line."""
    flown = ", ".join(f"{d.domain} {d.successes}/{d.episodes} successes, {d.steps} steps, "
                      f"{d.fallback_steps} fallbacks" for d in report.domains)
    return (f"tube coverage, {report.trajectory}, expert tightened by the "
            f"{TUBE_LABELS[report.flown_tube]} tube, seeds {report.first_seed}.."
            f"{report.first_seed + report.episodes - 1}: {flown}; empirical tube: level "
            f"{report.empirical_level}, {report.calibration_episodes} calibration flights per "
            f"domain from seed {report.calibration_first_seed}")
