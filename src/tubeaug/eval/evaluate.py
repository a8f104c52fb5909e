"""The paper's evaluation of a policy: episodes in each deployment domain on seeds shared with
the expert, success rate, expert gap, tracking MSE and time per action."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.eval.expert_run import fly_expert, summarize
from tubeaug.eval.metrics import expert_gap, stage_cost
from tubeaug.eval.rollout import Agent, EpisodeResult, Renderer, rollout
from tubeaug.eval.setup import Setup

DEPLOYMENT_DOMAINS = ("noise", "noise+wind")
EVAL_SEED_BASE = 1_000_000  # evaluation seeds, disjoint from collection seeds


def eval_seeds(n: int) -> list[int]:
    """The evaluation seeds every method and the expert share."""
    return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + n))


@dataclass
class ExpertBaseline:
    """Expert episodes per domain on the evaluation seeds, flown once and reused."""

    setup: Setup
    n_episodes: int
    _cache: dict[str, list[EpisodeResult]] | None = None

    def episodes(self, domain: str) -> list[EpisodeResult]:
        if self._cache is None:
            self._cache = {}
        if domain not in self._cache:
            self._cache[domain] = fly_expert(self.setup, domain, eval_seeds(self.n_episodes))
        return self._cache[domain]


def _costs(setup: Setup, episodes: Sequence[EpisodeResult]) -> np.ndarray:
    q, r = np.array(setup.expert.q_diag), np.array(setup.expert.r_diag)
    return np.array([stage_cost(e.x[:-1], e.x_des[:-1], e.u, q, r) for e in episodes])


def evaluate_policy(setup: Setup, make_agent: Callable[[], Agent], baseline: ExpertBaseline,
                    render: Renderer | None, domains: Sequence[str] = DEPLOYMENT_DOMAINS,
                    ) -> tuple[dict[str, float], dict[str, list[EpisodeResult]]]:
    """Fly the policy on the evaluation seeds of each domain and compare with the expert.

    Returns:
        Flat metrics with a ``_<domain>`` suffix ("noise", "wind") — success_rate, expert_gap
        [%], pos_mse, vel_mse, policy and expert ms per action (mean; std, min, max as
        ``*_ms_per_action_<stat>_<domain>``) — and the policy's episodes.
    """
    out: dict[str, float] = {}
    flown: dict[str, list[EpisodeResult]] = {}
    seeds = eval_seeds(baseline.n_episodes)
    for domain in domains:
        flight = dataclasses.replace(setup.flight, domain=domain)
        agents = [make_agent() for _ in seeds]
        eps = rollout(agents, seeds, setup.trajectory, flight, setup.expert.horizon, render=render)
        exp = baseline.episodes(domain)
        key = "wind" if domain == "noise+wind" else domain
        q, r = np.array(setup.expert.q_diag), np.array(setup.expert.r_diag)
        mine, theirs = summarize(eps, q, r), summarize(exp, q, r)
        out[f"success_rate_{key}"] = mine["success_rate"]
        out[f"expert_gap_{key}"] = expert_gap(_costs(setup, eps), _costs(setup, exp),
                                              [e.success for e in eps], [e.success for e in exp])
        out[f"pos_mse_{key}"] = mine["pos_mse"]
        out[f"vel_mse_{key}"] = mine["vel_mse"]
        out[f"policy_ms_per_action_{key}"] = mine["ms_per_action_mean"]
        out[f"expert_success_rate_{key}"] = theirs["success_rate"]
        out[f"expert_pos_mse_{key}"] = theirs["pos_mse"]
        out[f"expert_vel_mse_{key}"] = theirs["vel_mse"]
        out[f"expert_ms_per_action_{key}"] = theirs["ms_per_action_mean"]
        for stat in ("std", "min", "max"):  # Table III
            out[f"policy_ms_per_action_{stat}_{key}"] = mine[f"ms_per_action_{stat}"]
            out[f"expert_ms_per_action_{stat}_{key}"] = theirs[f"ms_per_action_{stat}"]
        flown[domain] = eps
    return out, flown
