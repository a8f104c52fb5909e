"""The tracking task: the reference, the flight environment and the expert that demonstrates it.

A :class:`Task` is built once from a :class:`TaskConfig` and shared by everything of a run:
its reference windows (computed once, checked once against the tightened constraints X_bar),
its flight configuration, the plant facts the expert is told (:func:`tubeaug.control.plant.
plant_of`), the expert's offline design (cached), and the stage cost of the expert gap and the
Gymnasium reward. So the expert that labels the demonstrations is the one the evaluation
compares against, designed once.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tubeaug.agent import Agent
from tubeaug.control.config import ExpertConfig
from tubeaug.control.cost import StageCost
from tubeaug.control.design import ExpertDesign
from tubeaug.control.empirical import task_design
from tubeaug.control.expert import RTMPCExpert
from tubeaug.control.plant import Plant, plant_of
from tubeaug.errors import require
from tubeaug.sim.flight import FlightConfig
from tubeaug.sim.loop import EpisodeResult, rollout
from tubeaug.trajectories.base import Trajectory, check_reference_feasible, reference_windows
from tubeaug.trajectories.config import TrajectoryConfig
from tubeaug.vision.camera.pinhole import ImageSource


@dataclass(frozen=True)
class TaskConfig:
    """The task.

    Attributes:
        trajectory: the reference (default: the paper's figure-eight; a circle or waypoints
            from a CSV file). Its duration sets the episode length: ``flight.episode_steps`` is
            replaced by the control steps that cover it; its tilts use the vehicle's gravity.
        flight: the environment: vehicle, attitude loop, constraints, noise, wind, domain.
        expert: the expert's tuning.
    """

    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    expert: ExpertConfig = field(default_factory=ExpertConfig)

    def with_trajectory(self, choice: str) -> TaskConfig:
        """This task flying the reference ``choice`` (the ``--trajectory`` option):
        "lemniscate", "circle" (with this task's parameters) or a waypoint CSV file, as
        :meth:`TrajectoryConfig.choose` reads it."""
        return dataclasses.replace(self, trajectory=self.trajectory.choose(choice))


def task_config(trajectory: str = "lemniscate", **expert: Any) -> TaskConfig:
    """The default task flying the reference ``trajectory`` (:meth:`TaskConfig.with_trajectory`)
    with the expert's fields ``expert`` changed: how a command without a config file builds its
    task, as ``--trajectory`` changes a loaded one.

    Raises:
        ConfigError: an unknown reference, or a name that is not a field of the expert's config.
    """
    names = {f.name for f in dataclasses.fields(ExpertConfig)}
    for name in expert:
        require(name in names, f"expert.{name}",
                f"unknown field; valid fields: {', '.join(sorted(names))}")
    base = TaskConfig()
    return dataclasses.replace(base, expert=dataclasses.replace(base.expert, **expert)
                               ).with_trajectory(trajectory)


@dataclass(frozen=True, eq=False)
class Task:
    """A built task (see the module docstring); make it with :func:`build_task`.

    Attributes:
        config: what it was built from.
        trajectory: the reference x_des(t).
        flight: the environment, with the episode length of the trajectory.
        expert: the expert's tuning.
        plant: what the expert is told about the plant (V, X, U, tau, ...).
        design: the expert's offline design (shared, read-only).
        windows: (T + 1, N + 1, 8) reference windows of an episode: window t holds
            x_des(t dt + i dt), i = 0..N (read-only).
        cost: the stage cost with the expert's Q, R.
    """

    config: TaskConfig
    trajectory: Trajectory
    flight: FlightConfig
    expert: ExpertConfig
    plant: Plant
    design: ExpertDesign
    windows: np.ndarray
    cost: StageCost

    @property
    def horizon(self) -> int:
        """N, the MPC's horizon; windows hold N + 1 states."""
        return self.expert.horizon

    @property
    def episode_steps(self) -> int:
        return self.flight.episode_steps

    def new_expert(self) -> RTMPCExpert:
        """A fresh expert agent on the shared design."""
        return RTMPCExpert(self.design, self.expert.horizon, self.expert.qp_primal_tol)

    def fly(self, agents: Sequence[Agent], seeds: Sequence[int], domain: str,
            render: ImageSource | None = None, on_step: Callable[[int], object] | None = None,
            keep_images: bool = False) -> list[EpisodeResult]:
        """Fly one agent per seed in ``domain`` on this task (see :func:`tubeaug.sim.loop.
        rollout`)."""
        return rollout(agents, seeds, self.flight.in_domain(domain), self.windows, render,
                       on_step, keep_images)


@functools.lru_cache(maxsize=8)
def build_task(config: TaskConfig | None = None) -> Task:
    """The task of ``config`` (default: the paper's), built once per configuration.

    Raises:
        ConfigError: a trajectory that does not fit the control period, a tube that empties a
            constraint, or a reference that leaves the tightened constraints X_bar (saying
            where and by how much).
    """
    cfg = config if config is not None else TaskConfig()
    traj = cfg.trajectory.build(cfg.flight.vehicle.gravity)
    steps = cfg.trajectory.episode_steps(cfg.flight.dt)
    flight = dataclasses.replace(cfg.flight, episode_steps=steps)
    plant = plant_of(flight)
    windows = reference_windows(traj, flight.dt, cfg.expert.horizon, steps + 1)
    design = task_design(cfg.expert, plant, flight, windows)
    check_reference_feasible(windows, design.X_bar.lower, design.X_bar.upper,
                             field="trajectory", dt=flight.dt)
    windows.setflags(write=False)
    return Task(config=cfg, trajectory=traj, flight=flight, expert=cfg.expert, plant=plant,
                design=design, windows=windows, cost=StageCost.of(cfg.expert))
