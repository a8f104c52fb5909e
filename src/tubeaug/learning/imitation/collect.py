"""Collecting demonstrations: the expert flies (BC, DAgger round 1) or the learner flies and the
expert labels every visited step from its own noisy measurements (DAgger, beta = 0)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tubeaug.agent import Agent
from tubeaug.control.expert import ExpertRecord
from tubeaug.envs.task import Task
from tubeaug.learning.data.records import Demonstration
from tubeaug.learning.deployment.agents import LabellingAgent
from tubeaug.sim.loop import EpisodeResult
from tubeaug.vision.camera.pinhole import ImageSource


def to_demonstration(ep: EpisodeResult, record: ExpertRecord, windows: np.ndarray
                     ) -> Demonstration | None:
    """The labelled steps of one episode as a :class:`Demonstration` (None if it has none)."""
    n = ep.n_steps
    if n == 0:
        return None
    return Demonstration(
        other=ep.o[:n, 3:8], reference=windows[:n], u=record.u[:n], x_hat=record.x_hat[:n],
        x_bar=record.x_bar0[:n], u_bar=record.u_bar0[:n], x=ep.x[:n],
        timing_ms=1e3 * record.action_time_s[:n], seed=ep.seed, domain=str(ep.domain),
        image=None if ep.images is None else ep.images[:n])


def collect(task: Task, domain: str, seeds: Sequence[int],
            learners: Sequence[Agent] | None = None, render: ImageSource | None = None,
            ) -> tuple[list[Demonstration], list[EpisodeResult]]:
    """Collect one labelled episode per seed in ``domain``.

    Args:
        task: the task (reference, environment, expert design).
        domain: collection domain ("noise" is the source domain; "dr" for domain randomisation).
        seeds: episode seeds.
        learners: one learner agent per seed to fly (DAgger with beta = 0), or None for the
            expert to fly (BC, DAgger's first round).
        render: image source at the true states (None for state-only data).

    Returns:
        The demonstrations (episodes that failed are kept up to their failure) and the episodes.
    """
    flyers: list[Agent | None] = list(learners) if learners is not None else [None] * len(seeds)
    agents = [LabellingAgent(task.new_expert(), learner) for learner in flyers]
    episodes = task.fly(agents, seeds, domain, render=render, keep_images=render is not None)
    demos = [to_demonstration(ep, ag.expert.record(), task.windows)
             for ep, ag in zip(episodes, agents, strict=True)]
    return [d for d in demos if d is not None], episodes
