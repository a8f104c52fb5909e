"""The paper's evaluation of a policy: episodes in each deployment domain on seeds shared with
the expert; success rate, expert gap, tracking MSE and time per action (:class:`PolicyEvaluation`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from tubeaug.agent import Agent
from tubeaug.envs.task import Task
from tubeaug.eval.expert import ExpertEpisode, fly_expert
from tubeaug.eval.records import DomainMetrics, PolicyEvaluation
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS, Domain
from tubeaug.sim.loop import EpisodeResult
from tubeaug.vision.camera.pinhole import ImageSource

EVAL_SEED_BASE = 1_000_000  # evaluation seeds, disjoint from collection seeds


def eval_seeds(n: int) -> list[int]:
    """The evaluation seeds every method and the expert share (the first n)."""
    return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + n))


@dataclass
class ExpertBaseline:
    """The expert's episodes on the evaluation seeds, flown once per domain and reused by every
    policy evaluated against it.

    Attributes:
        task: the task.
        n_episodes: evaluation episodes per domain.
        flown: the episodes flown so far, per domain.
    """

    task: Task
    n_episodes: int
    flown: dict[Domain, list[ExpertEpisode]] = field(default_factory=dict)

    def episodes(self, domain: str) -> list[ExpertEpisode]:
        """The expert's episodes in ``domain`` (flown on first use)."""
        d = Domain(domain)
        if d not in self.flown:
            self.flown[d] = fly_expert(self.task, d, eval_seeds(self.n_episodes))
        return self.flown[d]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A policy's metrics and the episodes they were computed from (per domain)."""

    metrics: PolicyEvaluation
    episodes: dict[Domain, list[EpisodeResult]]


def evaluate_policy(task: Task, make_agent: Callable[[], Agent], baseline: ExpertBaseline,
                    render: ImageSource | None,
                    domains: Sequence[Domain] = DEPLOYMENT_DOMAINS) -> Evaluation:
    """Fly the policy on the evaluation seeds of each domain and compare it with the expert."""
    seeds = eval_seeds(baseline.n_episodes)
    metrics: dict[Domain, DomainMetrics] = {}
    flown: dict[Domain, list[EpisodeResult]] = {}
    for domain in domains:
        eps = task.fly([make_agent() for _ in seeds], seeds, domain, render=render)
        expert = [e.episode for e in baseline.episodes(domain)]
        metrics[Domain(domain)] = DomainMetrics.of(eps, expert, task.cost)
        flown[Domain(domain)] = eps
    return Evaluation(PolicyEvaluation(metrics), flown)
