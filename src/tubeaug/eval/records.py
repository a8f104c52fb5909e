"""Typed results of flying episodes: per set of episodes, per domain against the expert, and a
policy's evaluation over the deployment domains. JSON through :mod:`tubeaug.io`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from tubeaug.control.cost import StageCost
from tubeaug.eval.metrics import TimingSummary, expert_gap, tracking_mse, wilson_interval
from tubeaug.sim.disturbances import Domain
from tubeaug.sim.loop import EpisodeResult

NAN = float("nan")


@dataclass(frozen=True)
class EpisodeStats:
    """A set of episodes flown by one agent kind in one domain.

    Attributes:
        episodes: how many.
        success_rate: fraction that never left X [0, 1].
        pos_mse: mean over successful episodes of the per-episode position MSE [m^2] (NaN:
            none succeeded).
        vel_mse: the same for velocity [m^2/s^2].
        stage_cost: mean stage cost of the successful episodes.
        ms_per_action: wall time of every ``act`` call [ms].
        outcomes: count per outcome name (lower case), e.g. {"success": 19, "floor": 1}.
        fallbacks: QP fallbacks of the expert (0 for policies).
    """

    episodes: int
    success_rate: float
    pos_mse: float
    vel_mse: float
    stage_cost: float
    ms_per_action: TimingSummary
    outcomes: dict[str, int] = field(default_factory=dict)
    fallbacks: int = 0

    @classmethod
    def of(cls, episodes: Sequence[EpisodeResult], cost: StageCost, fallbacks: int = 0
           ) -> EpisodeStats:
        ok = [e for e in episodes if e.success]
        mse = np.array([tracking_mse(e.x[:-1], e.x_des[:-1]) for e in ok]).reshape(-1, 2)
        costs = [cost(e.x[:-1], e.x_des[:-1], e.u) for e in ok]
        outcomes: dict[str, int] = {}
        for e in episodes:
            outcomes[e.outcome.name.lower()] = outcomes.get(e.outcome.name.lower(), 0) + 1
        return cls(
            episodes=len(episodes), success_rate=len(ok) / max(len(episodes), 1),
            pos_mse=float(mse[:, 0].mean()) if ok else NAN,
            vel_mse=float(mse[:, 1].mean()) if ok else NAN,
            stage_cost=float(np.mean(costs)) if costs else NAN,
            ms_per_action=TimingSummary.of(np.concatenate([e.action_ms for e in episodes])),
            outcomes=dict(sorted(outcomes.items())), fallbacks=int(fallbacks))

    def success_interval(self, level: float = 0.95) -> tuple[float, float, float]:
        """(rate, lower, upper) success rate with its Wilson interval at confidence ``level``
        [0, 1] (:func:`tubeaug.eval.metrics.wilson_interval`; NaN for no episodes)."""
        return wilson_interval(self.outcomes.get("success", 0), self.episodes, level)


@dataclass(frozen=True)
class DomainMetrics:
    """A policy against the expert on the same evaluation episodes of one domain.

    Attributes:
        policy: the policy's episodes.
        expert: the expert's episodes (same seeds).
        expert_gap: mean over episodes both succeeded of 100 (J_policy - J_expert) / J_expert
            [%] (NaN: no such episode).
    """

    policy: EpisodeStats
    expert: EpisodeStats
    expert_gap: float

    @classmethod
    def of(cls, policy: Sequence[EpisodeResult], expert: Sequence[EpisodeResult],
           cost: StageCost) -> DomainMetrics:
        def costs(eps: Sequence[EpisodeResult]) -> np.ndarray:
            return np.array([cost(e.x[:-1], e.x_des[:-1], e.u) for e in eps])

        gap = expert_gap(costs(policy), costs(expert), np.array([e.success for e in policy]),
                         np.array([e.success for e in expert]))
        return cls(EpisodeStats.of(policy, cost), EpisodeStats.of(expert, cost), gap)


@dataclass(frozen=True)
class PolicyEvaluation:
    """A policy's metrics per deployment domain (paper Tables I-III).

    Attributes:
        domains: the metrics per domain.
        seed_block: the seed block the policy and the expert flew (``"validation"`` or
            ``"test"``, :data:`tubeaug.eval.evaluate.SEED_BLOCKS`); None in a record written
            before the blocks were named, flown on the seeds that are now the validation block.
    """

    domains: dict[Domain, DomainMetrics]
    seed_block: str | None = None

    def __getitem__(self, domain: str) -> DomainMetrics:
        return self.domains[Domain(domain)]

    def success(self) -> Mapping[Domain, float]:
        """Success rate per domain."""
        return {d: m.policy.success_rate for d, m in self.domains.items()}
