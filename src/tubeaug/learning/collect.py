"""Collecting demonstrations: the expert flies (BC, DAgger round 1) or the learner flies and the
expert labels every visited step from its own noisy measurements (DAgger, beta = 0).

The expert's observer always predicts with the command that was actually applied, so its
labels at the learner's states are what it would command there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from tubeaug.control.expert import RTMPCExpert
from tubeaug.eval.rollout import (
    Agent,
    EpisodeResult,
    ExpertAgent,
    Observation,
    Renderer,
    rollout,
)
from tubeaug.eval.setup import Setup
from tubeaug.learning.records import Demonstration


class LabellingAgent(ExpertAgent):
    """The expert labelling every step: it flies ``learner`` (or itself when ``learner`` is
    None) and keeps the image of every step; its record holds the labels and the plan."""

    def __init__(self, expert: RTMPCExpert, learner: Agent | None = None) -> None:
        super().__init__(expert)
        self.learner = learner
        self.images: list[np.ndarray] = []

    def reset(self, obs: Observation) -> None:
        super().reset(obs)
        if self.learner is not None:
            self.learner.reset(obs)
        self.images = []

    def act(self, obs: Observation) -> np.ndarray:
        u_expert = super().act(obs)
        if obs.image is not None:
            self.images.append(obs.image)
        if self.learner is None:
            return u_expert
        u = self.learner.act(obs)
        self.expert.observe_applied(u)
        return u


def to_demonstration(ep: EpisodeResult, agent: LabellingAgent, windows: np.ndarray
                     ) -> Demonstration | None:
    """The labelled steps of one episode as a :class:`Demonstration` (None if it has none)."""
    rec = ep.expert if ep.expert is not None else agent.expert.record()
    n = ep.n_steps
    if n == 0:
        return None
    image = np.stack(agent.images[:n]) if agent.images else None
    return Demonstration(
        other=ep.o[:n, 3:8], reference=windows[:n], u=rec.u[:n], x_hat=rec.x_hat[:n],
        x_bar=rec.x_bar0[:n], u_bar=rec.u_bar0[:n], x=ep.x[:n],
        timing_ms=1e3 * rec.action_time_s[:n], seed=ep.seed, domain=ep.domain, image=image)


def collect(setup: Setup, domain: str, seeds: Sequence[int],
            learners: Sequence[Agent] | None = None, render: Renderer | None = None,
            ) -> tuple[list[Demonstration], list[EpisodeResult]]:
    """Collect one labelled episode per seed in ``domain``.

    Args:
        setup: the shared set-up (reference, environment, expert).
        domain: collection domain ("noise" is the source domain; "dr" for domain randomisation).
        seeds: episode seeds.
        learners: one learner agent per seed to fly (DAgger with beta = 0), or None for the
            expert to fly (BC, DAgger's first round).
        render: image source at the true states (None for state-only data).

    Returns:
        The demonstrations (episodes that failed are kept up to their failure) and the episodes.
    """
    flight = dataclasses.replace(setup.flight, domain=domain)
    learner_list: list[Agent | None] = (list(learners) if learners is not None
                                        else [None] * len(seeds))
    agents = [LabellingAgent(RTMPCExpert(setup.expert), lr) for lr in learner_list]
    episodes = rollout(agents, seeds, setup.trajectory, flight, setup.expert.horizon, render=render)
    demos = [to_demonstration(ep, ag, setup.windows)
             for ep, ag in zip(episodes, agents, strict=True)]
    return [d for d in demos if d is not None], episodes
