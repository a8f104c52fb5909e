"""What the expert is told about the plant, derived in ONE place from the flight environment.

The expert's design needs facts that belong to the environment, not to the controller's tuning:
the vehicle (mass and g for the process set W), the control period, the tilt time constant of
the closed attitude loop, the sensing set V (the box of the noise's 3-sigma values, paper
Sec. IV-B) and the constraint boxes X and U that the environment checks. :func:`plant_of` reads
them all from a :class:`~tubeaug.sim.flight.FlightConfig`, so nothing ties them by copy.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tubeaug.dynamics.identification import identify_tilt_time_constant
from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import AttitudeConfig
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import require
from tubeaug.sim.flight import FlightConfig


@dataclass(frozen=True)
class Plant:
    """The plant as the expert models and constrains it (build it with :func:`plant_of`).

    State order [x, y, z, vx, vy, vz, roll, pitch] (world frame, m, m/s, rad); input order
    [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2)].

    Attributes:
        vehicle: vehicle parameters (mass and g for W).
        dt: control and prediction period Ts [s].
        tau: first-order tilt time constant of the linear model [s].
        v_bound: sensing set V = {v : |v_k| <= v_bound_k} (8,).
        state_lower, state_upper: state constraint box X (8,).
        input_lower, input_upper: input constraint box U (3,).
    """

    vehicle: VehicleParams
    dt: float
    tau: float
    v_bound: tuple[float, ...]
    state_lower: tuple[float, ...]
    state_upper: tuple[float, ...]
    input_lower: tuple[float, ...]
    input_upper: tuple[float, ...]

    def __post_init__(self) -> None:
        for name, size in (("v_bound", NX), ("state_lower", NX), ("state_upper", NX),
                           ("input_lower", NU), ("input_upper", NU)):
            val = tuple(float(v) for v in np.asarray(getattr(self, name), dtype=float).ravel())
            object.__setattr__(self, name, val)
            require(len(val) == size, f"plant.{name}", f"needs {size} values, got {len(val)}")
            require(all(np.isfinite(val)), f"plant.{name}", f"values must be finite, got {val}")
        require(self.dt > 0, "plant.dt", f"must be positive, got {self.dt}")
        require(self.tau > 0, "plant.tau", f"must be positive, got {self.tau}")
        require(all(v >= 0 for v in self.v_bound), "plant.v_bound", "bounds must be >= 0")
        for lo, hi, names in (("state_lower", "state_upper", "state"),
                              ("input_lower", "input_upper", "input")):
            bad = [i for i, (a, b) in enumerate(zip(getattr(self, lo), getattr(self, hi),
                                                   strict=True)) if not a < b]
            require(not bad, f"plant.{lo}", f"{names} box needs lower < upper, axes {bad}")
        require(all(a < 0 < b for a, b in zip(self.input_lower, self.input_upper, strict=True)),
                "plant.input_lower", "the hover input u = 0 must lie inside U")


@functools.lru_cache(maxsize=16)
def identified_tau(vehicle: VehicleParams, attitude: AttitudeConfig, physics_dt: float,
                   attitude_dt: float) -> float:
    """Tilt time constant [s] identified from the nonlinear attitude loop (cached)."""
    return identify_tilt_time_constant(vehicle, attitude, physics_dt=physics_dt,
                                       control_dt=attitude_dt)


def plant_of(flight: FlightConfig) -> Plant:
    """The plant of ``flight``: its vehicle and period, the identified tau, V = the noise's
    3-sigma box, and the constraint boxes X and U that the environment checks."""
    x_lo, x_hi = flight.constraints.as_box()
    u_lo, u_hi = flight.inputs.as_box(flight.vehicle)
    tau = identified_tau(flight.vehicle, flight.attitude, flight.physics_dt, flight.attitude_dt)
    return Plant(vehicle=flight.vehicle, dt=flight.dt, tau=tau,
                 v_bound=tuple(map(float, flight.noise.three_sigma)),
                 state_lower=tuple(map(float, x_lo)), state_upper=tuple(map(float, x_hi)),
                 input_lower=tuple(map(float, u_lo)), input_upper=tuple(map(float, u_hi)))
