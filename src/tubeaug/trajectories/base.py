"""The trajectory contract and reference windows X_des_t = {x_des(t + i Ts)}, i = 0..N."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from tubeaug.dynamics.state import STATE_NAMES
from tubeaug.errors import ConfigError, require


@runtime_checkable
class Trajectory(Protocol):
    """A reference for the linear state x = [p, v, roll, pitch] (world frame, SI units, rad).

    Implementations are defined for every t >= 0 (past ``duration`` they keep going), so that
    reference windows near the end of an episode are well defined.
    """

    duration: float  # length of an episode flown on this reference [s]

    def states(self, t: np.ndarray) -> np.ndarray:
        """Desired states (..., 8) at times t (...) [s]."""
        ...


def reference_windows(traj: Trajectory, dt: float, horizon: int, n_steps: int) -> np.ndarray:
    """Windows (n_steps, horizon + 1, 8): window k holds x_des(k dt + i dt), i = 0..horizon."""
    require(horizon > 0, "horizon", f"must be a positive number of steps, got {horizon}")
    require(n_steps > 0, "n_steps", f"must be positive, got {n_steps}")
    require(dt > 0, "dt", f"must be positive, got {dt}")
    k = np.arange(n_steps)[:, None] + np.arange(horizon + 1)[None, :]
    return traj.states(k * dt)


def check_reference_feasible(windows: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                             field: str = "reference") -> None:
    """Raise :class:`ConfigError` unless every reference state lies in the box [lower, upper].

    Used by the expert at construction with the tightened state constraints X-bar.
    """
    lo_bad = windows < lower
    hi_bad = windows > upper
    if lo_bad.any() or hi_bad.any():
        bad = np.argwhere(lo_bad | hi_bad)[0]
        axis = int(bad[-1])
        value = float(windows[tuple(bad)])
        raise ConfigError(
            field,
            f"the nominal reference leaves the tightened constraints on {STATE_NAMES[axis]}: "
            f"value {value:.3f} outside [{lower[axis]:.3f}, {upper[axis]:.3f}]; "
            "enlarge the constraint box or shrink the tube (Q, R, W, V)",
        )
