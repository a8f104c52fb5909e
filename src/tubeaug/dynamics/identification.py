"""Identification of the first-order tilt model from the nonlinear closed attitude loop.

The expert's linear model (:mod:`tubeaug.dynamics.linear`) assumes roll' = (roll_cmd - roll)/tau
(and the same for pitch). Here tau is fitted to step responses of the nonlinear simulator: from
hover, roll and pitch steps of a few amplitudes are flown through the geometric attitude loop
(thrust_cmd = 0, so the tilt compensation holds altitude), each response is normalised by its
commanded amplitude, and tau minimises the squared difference to 1 - exp(-t/tau) over all samples
(default) or is the time at which the response first reaches 1 - 1/e (63.2 %).

With the default gains (omega_n = 15 rad/s, zeta = 1) the least-squares fit gives
tau ~= 0.132 s; the residual (an S-shaped second-order response against an exponential, at most
~13 % of the step) stays in the loop as model uncertainty, as the method intends.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import minimize_scalar

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import AttitudeConfig, Quadrotor
from tubeaug.dynamics.state import full_to_linear, linear_to_full
from tubeaug.errors import ConfigError, require

FIT_METHODS = ("lsq", "rise63")


def tilt_step_responses(
    params: VehicleParams | None = None,
    attitude: AttitudeConfig | None = None,
    *,
    physics_dt: float = 0.005,
    control_dt: float = 0.01,
    amplitudes: Sequence[float] = (0.1, 0.2),
    duration: float = 1.0,
    hover_height: float = 1.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised roll and pitch step responses of the nonlinear closed attitude loop.

    Args:
        params: vehicle parameters.
        attitude: attitude gains.
        physics_dt: RK4 step [s].
        control_dt: attitude controller period [s].
        amplitudes: step amplitudes [rad] (each flown once in roll and once in pitch).
        duration: length of each response [s].
        hover_height: start altitude [m] (irrelevant to the attitude, kept for realism).

    Returns:
        t (n,) sample times [s] (the end of each physics step) and y (2 len(amplitudes), n): the
        roll responses then the pitch responses, each divided by its commanded amplitude.
    """
    amps = np.asarray(amplitudes, dtype=float)
    require(amps.ndim == 1 and amps.size > 0 and bool(np.all(np.abs(amps) > 0)),
            "identification.amplitudes", "need at least one non-zero step amplitude [rad]")
    require(bool(np.all(np.abs(amps) < 0.6)), "identification.amplitudes",
            "steps must stay below 0.6 rad (the identification is a small-tilt fit)")
    quad = Quadrotor(params, attitude, physics_dt=physics_dt, control_dt=control_dt)
    n_ctrl = quad.substeps_per_control
    n = int(np.ceil(duration / (physics_dt * n_ctrl))) * n_ctrl
    require(n > 0, "identification.duration", f"must be positive, got {duration}")
    k = amps.size
    x0 = np.zeros((2 * k, 8))
    x0[:, 2] = hover_height
    u = np.zeros((2 * k, 3))
    u[:k, 0] = amps
    u[k:, 1] = amps
    _, subs = quad.integrate(linear_to_full(x0), u, None, n)
    x = full_to_linear(subs)
    y = np.concatenate([x[:k, :, 6], x[k:, :, 7]]) / np.concatenate([amps, amps])[:, None]
    t = np.arange(1, n + 1) * quad.physics_dt
    return t, y


def first_order_response(t: np.ndarray, tau: float) -> np.ndarray:
    """Unit step response 1 - exp(-t/tau) of the first-order tilt model."""
    return 1.0 - np.exp(-np.asarray(t, dtype=float) / tau)


def fit_time_constant(t: np.ndarray, y: np.ndarray, method: str = "lsq") -> float:
    """Fit tau [s] of 1 - exp(-t/tau) to normalised step responses y (..., n) sampled at t (n,).

    Args:
        t: sample times [s], increasing, starting after the step at t = 0.
        y: normalised responses (steady state 1).
        method: "lsq" (least squares over every sample of every response) or "rise63" (mean
            over responses of the first time y crosses 1 - 1/e, linearly interpolated).
    """
    t = np.asarray(t, dtype=float)
    y = np.atleast_2d(np.asarray(y, dtype=float))
    if method not in FIT_METHODS:
        raise ConfigError("identification.method",
                          f"unknown method {method!r}; valid: {', '.join(FIT_METHODS)}")
    if method == "lsq":
        res = minimize_scalar(lambda tau: float(np.sum((y - first_order_response(t, tau)) ** 2)),
                              bounds=(1e-4, float(t[-1])), method="bounded",
                              options={"xatol": 1e-9})
        return float(res.x)
    level = 1.0 - np.exp(-1.0)
    taus = []
    for row in y:
        above = np.flatnonzero(row >= level)
        require(above.size > 0, "identification.duration",
                "the response never reached 63 %; lengthen the step")
        i = int(above[0])
        t0, y0 = (0.0, 0.0) if i == 0 else (t[i - 1], row[i - 1])
        taus.append(t0 + (level - y0) * (t[i] - t0) / (row[i] - y0))
    return float(np.mean(taus))


def identify_tilt_time_constant(
    params: VehicleParams | None = None,
    attitude: AttitudeConfig | None = None,
    *,
    physics_dt: float = 0.005,
    control_dt: float = 0.01,
    amplitudes: Sequence[float] = (0.1, 0.2),
    duration: float = 1.0,
    method: str = "lsq",
) -> float:
    """Tilt time constant tau [s] of the nonlinear closed attitude loop (see module docstring)."""
    t, y = tilt_step_responses(params, attitude, physics_dt=physics_dt, control_dt=control_dt,
                               amplitudes=amplitudes, duration=duration)
    return fit_time_constant(t, y, method)
