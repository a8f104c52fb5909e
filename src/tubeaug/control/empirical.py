"""The empirical tube: per-axis quantiles of the deviations along flights of the nonlinear plant.

The Monte Carlo and the support tubes bound the errors of the LINEAR error system
(:mod:`tubeaug.control.tube`). The expert flies the nonlinear simulator, whose model mismatch
(drag, tilt dynamics, thrust coupling) the linear error system does not contain; the empirical
tube is measured where the expert actually flies:

1. The expert with the Monte Carlo tube (the configuration with ``tube_method =
   "monte_carlo"``) flies ``empirical_episodes`` seeded episodes of the task's reference in each
   deployment domain; flight i has seed ``empirical_seed + i``, apart from every evaluation
   and held-out seed.
2. At each control step t the scores are the true deviation |x_t - x_bar*_0,t| per state
   component (x_bar*_0,t: the MPC's nominal state at that step) and the ancillary correction
   |K (x_hat_t - x_bar*_0,t)| per input.
3. Per domain and component, the split-conformal quantile of the n scores, the
   ceil((n + 1) level)-th smallest (the largest if that rank exceeds n); the half-width is the
   largest over the domains. For exchangeable steps this covers a new step with probability
   >= level. The steps of one flight are correlated, so this is not a guarantee: the coverage
   is measured on held-out flights (``tubeaug tube-coverage``, ``docs/expert.md``).

Tightening with it, X_bar = X ⊖ Z_emp and U_bar = U ⊖ KS_emp, keeps the Monte Carlo box in the
QP's initial constraint x_hat - x_bar_0 ∈ Z_0 (:attr:`ExpertDesign.initial_box`). That
constraint bounds the control error x_hat - x_bar, the part of the deviation the QP chooses;
the empirical box bounds the whole deviation x - x_bar, which the tightening must absorb. With
Z_0 = Z_emp the QP could put x_bar_0 further from x_hat and the deviations would grow with the
tube, so the calibration would no longer describe the expert that uses it.

The calibration is deterministic (seeded flights, a deterministic QP) and cached per
configuration, plant, flight and reference.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.control.config import ExpertConfig
from tubeaug.control.design import ExpertDesign, compute_tube, design_expert, with_tubes
from tubeaug.control.expert import ExpertRecord, RTMPCExpert
from tubeaug.control.plant import Plant
from tubeaug.control.sets import Box
from tubeaug.control.tube import EMPIRICAL, Tube
from tubeaug.errors import require
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS
from tubeaug.sim.flight import FlightConfig
from tubeaug.sim.loop import EpisodeResult, rollout

__all__ = ["Deviations", "calibration_config", "calibration_seeds", "conformal_quantile",
           "empirical_tube", "fly_deviations", "task_design"]

BATCH = 50  # episodes per batched environment


@dataclass(frozen=True, eq=False)
class Deviations:
    """Per-step deviations of flown episodes, all steps of all episodes stacked (T steps).

    Attributes:
        true: (T, 8) x_t - x_bar*_0,t, true state minus the MPC's nominal state [m, m/s, rad].
        estimate: (T, 8) x_hat_t - x_bar*_0,t, the estimate minus the nominal state.
        correction: (T, 3) K (x_hat_t - x_bar*_0,t), the ancillary correction [rad, rad, m/s^2].
        episode: (T,) index of the episode each step belongs to.
        fallback: (T,) True where the QP failed and the shifted plan was used.
        successes: episodes that reached the end.
    """

    true: np.ndarray
    estimate: np.ndarray
    correction: np.ndarray
    episode: np.ndarray
    fallback: np.ndarray
    successes: int

    def __post_init__(self) -> None:
        n = self.true.shape[0]
        for name in ("estimate", "correction", "episode", "fallback"):
            require(getattr(self, name).shape[0] == n, f"deviations.{name}",
                    f"has {getattr(self, name).shape[0]} steps, true has {n}")

    @property
    def n_episodes(self) -> int:
        return int(self.episode.max()) + 1 if self.episode.size else 0

    @classmethod
    def of(cls, episodes: Sequence[EpisodeResult], records: Sequence[ExpertRecord],
           k: np.ndarray) -> Deviations:
        """The deviations of expert-flown ``episodes`` with their ``records``; k: (3, 8) gain."""
        true, est, idx, fb = [], [], [], []
        for i, (ep, rec) in enumerate(zip(episodes, records, strict=True)):
            n = ep.n_steps
            true.append(ep.x[:n] - rec.x_bar0[:n])
            est.append(rec.x_hat[:n] - rec.x_bar0[:n])
            idx.append(np.full(n, i))
            fb.append(rec.fallback[:n])
        e = np.concatenate(est)
        return cls(true=np.concatenate(true), estimate=e, correction=e @ k.T,
                   episode=np.concatenate(idx), fallback=np.concatenate(fb),
                   successes=sum(ep.success for ep in episodes))

    @classmethod
    def concat(cls, parts: Sequence[Deviations]) -> Deviations:
        """Several sets of episodes as one (episode indices renumbered)."""
        offsets = np.cumsum([0] + [p.n_episodes for p in parts[:-1]])
        return cls(true=np.concatenate([p.true for p in parts]),
                   estimate=np.concatenate([p.estimate for p in parts]),
                   correction=np.concatenate([p.correction for p in parts]),
                   episode=np.concatenate([p.episode + o for p, o in zip(parts, offsets,
                                                                         strict=True)]),
                   fallback=np.concatenate([p.fallback for p in parts]),
                   successes=sum(p.successes for p in parts))


def fly_deviations(design: ExpertDesign, horizon: int, qp_primal_tol: float,
                   flight: FlightConfig, windows: np.ndarray, seeds: Sequence[int]
                   ) -> Deviations:
    """The expert of ``design`` flies one episode per seed in ``flight`` (batched, in its
    domain) along ``windows``; its per-step deviations."""
    parts = []
    for start in range(0, len(seeds), BATCH):
        chunk = list(seeds[start:start + BATCH])
        experts = [RTMPCExpert(design, horizon, qp_primal_tol) for _ in chunk]
        eps = rollout(experts, chunk, flight, windows)
        parts.append(Deviations.of(eps, [x.record() for x in experts], design.K))
    return Deviations.concat(parts)


def conformal_quantile(scores: np.ndarray, level: float) -> np.ndarray:
    """Split-conformal quantile (k,) of ``scores`` (n, k): the ceil((n + 1) level)-th smallest
    per column, the largest when that rank exceeds n."""
    n = scores.shape[0]
    require(n > 0, "expert.empirical_episodes", "the calibration flights have no steps")
    rank = min(int(np.ceil((n + 1) * level)), n)
    return np.sort(scores, axis=0)[rank - 1]


def calibration_config(cfg: ExpertConfig) -> ExpertConfig:
    """The configuration of the expert that flies the calibration flights (Monte Carlo tube)."""
    return dataclasses.replace(cfg, tube_method="monte_carlo", sampling_tube=None)


def calibration_seeds(cfg: ExpertConfig) -> list[int]:
    """Seeds of the calibration flights (the same in each deployment domain)."""
    return list(range(cfg.empirical_seed, cfg.empirical_seed + cfg.empirical_episodes))


_CACHE: dict[tuple, Tube] = {}
_CACHE_SIZE = 8


def empirical_tube(cfg: ExpertConfig, plant: Plant, flight: FlightConfig,
                   windows: np.ndarray) -> Tube:
    """The empirical tube of ``cfg`` along ``windows`` (see the module docstring; cached).

    Args:
        cfg: the expert's tuning (its ``empirical_*`` fields; the tube fields are ignored).
        plant: what the expert is told about the plant.
        flight: the environment (its domain is replaced by each deployment domain).
        windows: (T + 1, N + 1, 8) reference windows of the task.
    """
    base_cfg = calibration_config(cfg)
    key = (base_cfg, plant, flight.in_domain("noise"), windows.shape,
           hashlib.sha256(np.ascontiguousarray(windows).tobytes()).hexdigest())
    if key in _CACHE:
        return _CACHE[key]
    base = design_expert(base_cfg, plant)
    seeds = calibration_seeds(cfg)
    z = np.zeros(base.tube.z.dim)
    ks = np.zeros(base.tube.ks.dim)
    for domain in DEPLOYMENT_DOMAINS:
        dev = fly_deviations(base, cfg.horizon, cfg.qp_primal_tol, flight.in_domain(domain),
                             windows, seeds)
        z = np.maximum(z, conformal_quantile(np.abs(dev.true), cfg.empirical_level))
        ks = np.maximum(ks, conformal_quantile(np.abs(dev.correction), cfg.empirical_level))
    tube = Tube(z=Box.symmetric(z), ks=Box.symmetric(ks), method=EMPIRICAL)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = tube
    return tube


def task_design(cfg: ExpertConfig, plant: Plant, flight: FlightConfig,
                windows: np.ndarray) -> ExpertDesign:
    """The design of a task: :func:`~tubeaug.control.design.design_expert` when no tube is
    empirical; otherwise the empirical tube calibrated along ``windows`` tightens X and U
    (``tube_method``) and/or is sampled (``sampling_tube``).

    Raises:
        ConfigError: a tube that empties a constraint (naming the axis and the excess).
    """
    sampling = cfg.sampling_tube if cfg.sampling_tube is not None else cfg.tube_method
    if EMPIRICAL not in (cfg.tube_method, sampling):
        return design_expert(cfg, plant)
    emp = empirical_tube(cfg, plant, flight, windows)
    if cfg.tube_method == EMPIRICAL:
        base = design_expert(calibration_config(cfg), plant)
        tube = emp
    else:
        base = design_expert(dataclasses.replace(cfg, sampling_tube=None), plant)
        tube = base.tube
    if sampling == EMPIRICAL:
        sampling_tube = emp
    elif sampling == base.tube.method:
        sampling_tube = base.tube
    else:
        sampling_tube = compute_tube(cfg, base.errors, base.K, sampling)
    return with_tubes(base, tube, sampling_tube)
