"""The paper's metrics (SV-C/D): success rate, tracking MSE, stage cost, expert gap, timing.

Conventions (the paper leaves them open; documented in docs/evaluation.md):
- position (velocity) MSE of an episode: mean over its control steps of ||p - p_des||^2
  (||v - v_des||^2), the squared Euclidean error summed over the three axes [m^2] ([m^2/s^2]);
  a set of episodes reports the mean over its successful episodes.
- stage cost of an episode: sum_t ||x_t - x_des_t||_Q^2 + ||u_t||_R^2 with the expert's Q, R
  (:class:`tubeaug.control.cost.StageCost`).
- expert gap: mean over episodes where both the policy and the expert succeed (same seed) of
  100 (J_policy - J_expert) / J_expert [%].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats


def tracking_mse(x: np.ndarray, x_des: np.ndarray) -> tuple[float, float]:
    """(position MSE [m^2], velocity MSE [m^2/s^2]) of one episode, x and x_des (T, 8)."""
    e = np.asarray(x) - np.asarray(x_des)
    return float(np.mean(np.sum(e[:, 0:3] ** 2, axis=1))), float(
        np.mean(np.sum(e[:, 3:6] ** 2, axis=1))
    )


def expert_gap(policy_cost: np.ndarray, expert_cost: np.ndarray, policy_ok: np.ndarray,
               expert_ok: np.ndarray) -> float:
    """Mean relative stage-cost difference [%] over episodes both succeeded; NaN if none."""
    both = np.asarray(policy_ok, bool) & np.asarray(expert_ok, bool)
    if not both.any():
        return float("nan")
    pc, ec = np.asarray(policy_cost)[both], np.asarray(expert_cost)[both]
    return float(np.mean(100.0 * (pc - ec) / ec))


@dataclass(frozen=True)
class TimingSummary:
    """Time per action [ms], as the paper's Table III (NaN for no actions)."""

    mean: float
    std: float
    min: float
    max: float
    median: float

    @classmethod
    def of(cls, ms: np.ndarray) -> TimingSummary:
        ms = np.asarray(ms, dtype=float).ravel()
        if ms.size == 0:
            nan = float("nan")
            return cls(nan, nan, nan, nan, nan)
        return cls(float(ms.mean()), float(ms.std()), float(ms.min()), float(ms.max()),
                   float(np.median(ms)))


def confidence_interval(values: np.ndarray, level: float = 0.95,
                        bounds: tuple[float, float] | None = None
                        ) -> tuple[float, float, float]:
    """(mean, lower, upper) Student-t confidence interval of the mean of ``values`` (e.g. seeds),
    its ends clipped to ``bounds`` where given (a success rate's [0, 1]: the t interval of
    three seeds at 0.9, 1.0, 1.0 reaches past 1)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(v.mean())
    if v.size == 1:
        return m, m, m
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size))
    lo, hi = m - half, m + half
    if bounds is not None:
        lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
    return m, lo, hi


def wilson_interval(successes: int, trials: int, level: float = 0.95
                    ) -> tuple[float, float, float]:
    """(rate, lower, upper) Wilson score interval of a binomial success rate, at confidence
    ``level`` (scipy's ``binomtest(successes, trials).proportion_ci(method="wilson")``); NaN for
    no trials.

    Unlike a Student-t interval over seeds it exists for one seed and does not collapse to a
    point at 0 % or 100 % (20 of 20 episodes: 83.9-100 %); pooled over seeds it treats every
    episode as independent, so it does not include the seed-to-seed spread of training.
    """
    if trials <= 0:
        nan = float("nan")
        return nan, nan, nan
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=level,
                                                                    method="wilson")
    return successes / trials, float(ci.low), float(ci.high)
