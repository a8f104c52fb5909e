"""Small builders shared by the tests (imported as ``helpers``)."""

from __future__ import annotations

import numpy as np

from tubeaug.agent import Observation
from tubeaug.control.config import ExpertConfig
from tubeaug.control.expert import RTMPCExpert
from tubeaug.control.plant import Plant, plant_of
from tubeaug.envs.task import Task, TaskConfig, build_task
from tubeaug.sim.flight import FlightConfig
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
