"""Episode outcomes and the safety constraints that decide them.

Constraints are checked on the TRUE full state (never on the noisy measurement) at every physics
step. :meth:`StateConstraints.check` returns an :class:`Outcome` code per state; the first
violated constraint of an episode ends it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.state import NX_FULL
from tubeaug.errors import require


class Outcome(IntEnum):
    """How an episode ended (stored as int8 codes in batched arrays).

    RUNNING (0) marks an episode, or a state, that has not ended. Every failure code is > SUCCESS.
    When several constraints are violated at the same physics step, the first of DIVERGED, WALL,
    FLOOR, CEILING, VELOCITY_LIMIT, TILT_LIMIT (in this order) is reported.
    """

    RUNNING = 0
    SUCCESS = 1  # reached the end of the episode without leaving X
    WALL = 2  # |x| or |y| outside the room box
    FLOOR = 3  # z below the floor margin
    CEILING = 4  # z above the ceiling margin
    VELOCITY_LIMIT = 5  # some |v_i| above the limit
    TILT_LIMIT = 6  # |roll| or |pitch| above the limit
    DIVERGED = 7  # NaN, inf or absurd values in the state

    @property
    def is_failure(self) -> bool:
        return self > Outcome.SUCCESS


@dataclass(frozen=True)
class StateConstraints:
    """The state constraint set X (world frame, SI units, rad).

    Attributes:
        position_lower: lower corner of the allowed position box (x, y, z) [m].
        position_upper: upper corner (x, y, z) [m].
        max_velocity: bound on each |v_i| (world frame) [m/s].
        max_tilt: bound on |roll| and |pitch| [rad] (ZYX Euler angles, yaw 0).
        divergence_limit: any |s_i| above this (or a non-finite value) means the simulation
            diverged [SI units of each component].
    """

    position_lower: tuple[float, float, float] = (-5.25, -3.25, 0.5)
    position_upper: tuple[float, float, float] = (5.25, 3.25, 3.0)
    max_velocity: float = 4.5
    max_tilt: float = 0.75
    divergence_limit: float = 1e4

    def __post_init__(self) -> None:
        require(len(self.position_lower) == 3, "constraints.position_lower", "needs (x, y, z)")
        require(len(self.position_upper) == 3, "constraints.position_upper", "needs (x, y, z)")
        for axis, lo, hi in zip("xyz", self.position_lower, self.position_upper, strict=True):
            require(lo < hi, "constraints.position_lower",
                    f"lower bound on {axis} ({lo}) must be below the upper bound ({hi})")
        require(self.max_velocity > 0, "constraints.max_velocity",
                f"must be positive, got {self.max_velocity}")
        require(0 < self.max_tilt < np.pi / 2, "constraints.max_tilt",
                f"must lie in (0, pi/2) rad, got {self.max_tilt}")
        require(self.divergence_limit > 0, "constraints.divergence_limit", "must be positive")

    def as_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box X on the linear state x = [p, v, roll, pitch]: (lower (8,), upper (8,))."""
        v, a = self.max_velocity, self.max_tilt
        lower = np.array([*self.position_lower, -v, -v, -v, -a, -a], dtype=float)
        upper = np.array([*self.position_upper, v, v, v, a, a], dtype=float)
        return lower, upper

    def check(self, s: np.ndarray) -> np.ndarray:
        """Outcome codes (...) int8 of true full states s (..., 13): RUNNING where s is in X.

        Tilt is tested on the rotation matrix, without trigonometry: with R = R_IB (ZYX, the
        pitch below pi/2), |pitch| <= a  <=>  |R_31| <= sin a, and |roll| <= a  <=>
        R_33 > 0 and |R_32| <= tan(a) R_33.
        """
        s = np.asarray(s, dtype=float)
        require(s.shape[-1] == NX_FULL, "s", f"expected (..., {NX_FULL}) full states")
        p, v = s[..., 0:3], s[..., 3:6]
        w, x, y, z = s[..., 6], s[..., 7], s[..., 8], s[..., 9]
        lo = np.asarray(self.position_lower)
        hi = np.asarray(self.position_upper)
        with np.errstate(invalid="ignore"):
            r31 = 2 * (x * z - w * y)
            r32 = 2 * (y * z + w * x)
            r33 = 1 - 2 * (x * x + y * y)
            tilt = (np.abs(r31) > np.sin(self.max_tilt)) | (r33 <= 0) | (
                np.abs(r32) > np.tan(self.max_tilt) * r33)
            speed = np.any(np.abs(v) > self.max_velocity, axis=-1)
            ceiling = p[..., 2] > hi[2]
            floor = p[..., 2] < lo[2]
            wall = np.any((p[..., :2] < lo[:2]) | (p[..., :2] > hi[:2]), axis=-1)
            diverged = ~np.all(np.isfinite(s), axis=-1) | np.any(
                np.abs(s) > self.divergence_limit, axis=-1)
        code = np.zeros(s.shape[:-1], dtype=np.int8)
        # Assign in reverse priority so the highest-priority violation is written last.
        for mask, outcome in ((tilt, Outcome.TILT_LIMIT), (speed, Outcome.VELOCITY_LIMIT),
                              (ceiling, Outcome.CEILING), (floor, Outcome.FLOOR),
                              (wall, Outcome.WALL), (diverged, Outcome.DIVERGED)):
            code[mask] = outcome
        return code


@dataclass(frozen=True)
class InputConstraints:
    """The input set U for u = [roll_cmd, pitch_cmd, thrust_cmd].

    The thrust_cmd range follows from the vehicle's thrust limits at zero tilt:
    [(thrust_min_ratio - 1) g, (thrust_max_ratio - 1) g] [m/s^2].

    Attributes:
        max_tilt_cmd: bound on |roll_cmd| and |pitch_cmd| [rad].
    """

    max_tilt_cmd: float = 0.9

    def __post_init__(self) -> None:
        require(0 < self.max_tilt_cmd < np.pi / 2, "inputs.max_tilt_cmd",
                f"must lie in (0, pi/2) rad, got {self.max_tilt_cmd}")

    def as_box(self, vehicle: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
        """(lower (3,), upper (3,)) of U for this vehicle."""
        a = self.max_tilt_cmd
        g = vehicle.gravity
        lower = np.array([-a, -a, (vehicle.thrust_min_ratio - 1.0) * g])
        upper = np.array([a, a, (vehicle.thrust_max_ratio - 1.0) * g])
        return lower, upper
