"""Small builders shared by the tests (imported as ``helpers``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from tubeaug.agent import Agent, Observation
from tubeaug.control.config import ExpertConfig
from tubeaug.control.expert import RTMPCExpert
from tubeaug.control.plant import Plant, plant_of
from tubeaug.envs.task import Task, TaskConfig, build_task
from tubeaug.sim.flight import FlightConfig
from tubeaug.sim.loop import EpisodeResult
from tubeaug.trajectories.config import LemniscateParams, TrajectoryConfig

PLANT: Plant = plant_of(FlightConfig())


def expert_of(**tuning: object) -> RTMPCExpert:
    """An expert with the given tuning (ExpertConfig fields) for the default plant."""
    return RTMPCExpert.of(ExpertConfig(**tuning), PLANT)  # type: ignore[arg-type]


def act(expert: RTMPCExpert, o: np.ndarray, t: int, window: np.ndarray) -> np.ndarray:
    """One step of ``expert`` on measurement ``o`` at step ``t`` (reset first when t == 0)."""
    obs = Observation(t_index=t, o=np.asarray(o, dtype=float), reference=window)
    if t == 0:
        expert.reset(obs)
    return expert.act(obs)


def short(seconds: float) -> TaskConfig:
    """The default task's config with episodes of ``seconds`` (the figure-eight cut short)."""
    return TaskConfig(trajectory=TrajectoryConfig(lemniscate=LemniscateParams(duration=seconds)))


def short_task(seconds: float) -> Task:
    """The default task with episodes of ``seconds`` (the figure-eight cut short)."""
    return build_task(short(seconds))


def record_flights(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, tuple[int, ...]]]:
    """Spy on every :meth:`Task.fly` from now on: the list it returns fills with (the agents'
    class name, the seeds flown), one entry per call."""
    flights: list[tuple[str, tuple[int, ...]]] = []
    fly = Task.fly

    def spy(self: Task, agents: Sequence[Agent], seeds: Sequence[int], *args: Any,
            **kwargs: Any) -> list[EpisodeResult]:
        flights.append((type(agents[0]).__name__, tuple(int(s) for s in seeds)))
        return fly(self, agents, seeds, *args, **kwargs)

    monkeypatch.setattr(Task, "fly", spy)
    return flights


def seeds_flown(flights: list[tuple[str, tuple[int, ...]]], agent: str) -> set[int]:
    """The seeds the agents of class ``agent`` flew in ``flights`` (:func:`record_flights`)."""
    return {s for name, seeds in flights if name == agent for s in seeds}
