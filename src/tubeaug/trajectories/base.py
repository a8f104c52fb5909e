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

    @property
    def duration(self) -> float:
        """Length of an episode flown on this reference [s] (read-only: frozen dataclasses)."""
        ...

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
                             field: str = "reference", dt: float | None = None) -> None:
    """Raise :class:`ConfigError` unless every reference state lies in the box [lower, upper].

    Used by the task set-up with the tightened state constraints X-bar. The message
    says where the reference first leaves the box (time, or step without ``dt``, and the position
    x, y, z there), which components, their values, the bounds and by how much they exceed them,
    how many distinct reference states leave the box, and the largest excess of each
    component.

    Args:
        windows: reference states (..., 8). With shape (T, N + 1, 8), as built by
            :func:`reference_windows`, entry [k, i] is the state at step k + i; with shape (T, 8),
            row k is the state at step k; other shapes are indexed by their flattened state.
        lower: lower bounds (8,) of the box.
        upper: upper bounds (8,) of the box.
        field: the field named by the error.
        dt: step period [s]; when given, steps are reported as times t = step dt.
    """
    w = np.asarray(windows, dtype=float)
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    below, above = lower - w, w - upper
    bad = (below > 0) | (above > 0) | np.isnan(w)
    if not bad.any():
        return
    states = w.reshape(-1, w.shape[-1])
    if w.ndim == 3:
        step = (np.arange(w.shape[0])[:, None] + np.arange(w.shape[1])[None, :]).reshape(-1)
        n_states = w.shape[0] + w.shape[1] - 1
    else:
        step = np.arange(states.shape[0])
        n_states = states.shape[0]
    bad2 = bad.reshape(states.shape)
    state_bad = bad2.any(axis=-1)
    bad_steps = np.unique(step[state_bad])
    first = int(np.flatnonzero(state_bad & (step == bad_steps[0]))[0])
    excess = np.maximum(below, above).reshape(states.shape)
    excess = np.where(np.isnan(excess), np.inf, excess)

    def when(k: int) -> str:
        return f"t = {k * dt:.2f} s (step {k})" if dt is not None else f"step {k}"

    def describe(index: int, axis: int) -> str:
        value = states[index, axis]
        name, unit = STATE_NAMES[axis], _UNITS[axis]
        if np.isnan(value):
            return f"on {name}: value nan, not a number"
        side, bound = ("below the lower", lower[axis]) if value < lower[axis] else \
            ("above the upper", upper[axis])
        return (f"on {name}: value {value:.3f} {side} bound {bound:.3f} "
                f"by {abs(value - bound):.3f} {unit}")

    parts = "; ".join(describe(first, int(a)) for a in np.flatnonzero(bad2[first]))
    worst = []
    for axis in np.flatnonzero(bad2.any(axis=0)):
        index = int(np.argmax(np.where(bad2[:, axis], excess[:, axis], -np.inf)))
        amount = (f"by {excess[index, axis]:.3f} {_UNITS[axis]}"
                  if np.isfinite(excess[index, axis]) else "not a number")
        worst.append(f"{STATE_NAMES[axis]} {amount} at {when(int(step[index]))}")
    p = states[first, :3]
    raise ConfigError(
        field,
        f"the nominal reference leaves the tightened constraints {parts}, first at "
        f"{when(int(step[first]))} where it is at (x, y, z) = ({p[0]:.3f}, {p[1]:.3f}, "
        f"{p[2]:.3f}) m; {len(bad_steps)} of {n_states} reference states leave the box, at "
        f"most {', '.join(worst)}; slow down or shrink the reference, or enlarge the "
        "constraint box or shrink the tube (Q, R, W, V)",
    )


_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad")
