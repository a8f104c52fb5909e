"""The built-in default set-up: vehicle, figure-eight, environment and the calibrated expert.

One place builds the configuration that every command shares, so the expert that labels the
demonstrations is the one the evaluation compares against.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from tubeaug.control.config import ExpertConfig
from tubeaug.dynamics.identification import identify_tilt_time_constant
from tubeaug.envs.flight import FlightConfig, episode_reference
from tubeaug.trajectories.lemniscate import Lemniscate


@dataclass(frozen=True)
class Setup:
    """Everything a rollout needs besides the agent."""

    trajectory: Lemniscate
    flight: FlightConfig
    expert: ExpertConfig
    windows: np.ndarray  # (T + 1, N + 1, 8) reference windows of the whole episode


@lru_cache(maxsize=8)
def identified_tau(flight: FlightConfig) -> float:
    """Tilt time constant identified from the nonlinear attitude loop of ``flight``'s vehicle."""
    return identify_tilt_time_constant(flight.vehicle, flight.attitude,
                                       physics_dt=flight.physics_dt,
                                       control_dt=flight.attitude_dt)


def default_setup(flight: FlightConfig | None = None, expert: ExpertConfig | None = None
                  ) -> Setup:
    """The default set-up; the expert's tau is identified on the flight config's vehicle."""
    flight = flight if flight is not None else FlightConfig()
    expert = expert if expert is not None else ExpertConfig()
    x_lo, x_hi = flight.constraints.as_box()
    u_lo, u_hi = flight.inputs.as_box(flight.vehicle)
    expert = dataclasses.replace(
        expert, tau=identified_tau(flight), vehicle=flight.vehicle, dt=flight.dt,
        state_lower=tuple(map(float, x_lo)), state_upper=tuple(map(float, x_hi)),
        input_lower=tuple(map(float, u_lo)), input_upper=tuple(map(float, u_hi)))
    traj, windows = episode_reference(flight, expert.horizon)
    return Setup(trajectory=traj, flight=flight, expert=expert, windows=windows)
