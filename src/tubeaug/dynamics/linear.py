"""Hover linearisation of the multirotor and its zero-order-hold discretisation.

Continuous model (state and command layout in :mod:`tubeaug.dynamics.state`):

    p' = v
    vx' =  g * pitch          vy' = -g * roll          vz' = thrust_cmd
    roll'  = (roll_cmd  - roll)  / tau
    pitch' = (pitch_cmd - pitch) / tau

``tau`` is the time constant of the closed attitude loop, identified from step responses of the
nonlinear simulator (:func:`tubeaug.dynamics.identification.identify_tilt_time_constant`).
Drag, the attitude loop's second-order response and thrust/tilt coupling are left out on purpose:
they are the model uncertainty that the tube must absorb.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import require


@dataclass(frozen=True)
class LinearModel:
    """Discrete-time model x+ = A x + B u + Bw f, sampled with a zero-order hold.

    Attributes:
        A: (8, 8) state matrix.
        B: (8, 3) command matrix.
        Bw: (8, 3) matrix of an external force f [N] (world frame) held over the period.
        dt: sampling period [s].
        tau: tilt time constant used [s].
    """

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    dt: float
    tau: float


def continuous_hover_model(
    params: VehicleParams, tau: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous (Ac, Bc, Bwc) of the hover-linearised multirotor."""
    require(tau > 0, "tau", f"tilt time constant must be positive, got {tau}")
    g = params.gravity
    ac = np.zeros((NX, NX))
    ac[0:3, 3:6] = np.eye(3)
    ac[3, 7] = g
    ac[4, 6] = -g
    ac[6, 6] = ac[7, 7] = -1.0 / tau
    bc = np.zeros((NX, NU))
    bc[5, 2] = 1.0
    bc[6, 0] = bc[7, 1] = 1.0 / tau
    bwc = np.zeros((NX, 3))
    bwc[3:6, :] = np.eye(3) / params.mass
    return ac, bc, bwc


def zoh(ac: np.ndarray, bc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of x' = Ac x + Bc u over a period dt."""
    require(dt > 0, "dt", f"sampling period must be positive, got {dt}")
    n, m = bc.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = ac
    big[:n, n:] = bc
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]


def discrete_hover_model(params: VehicleParams, tau: float, dt: float = 0.1) -> LinearModel:
    """The expert's prediction model: hover linearisation discretised with a zero-order hold."""
    ac, bc, bwc = continuous_hover_model(params, tau)
    a, bu_bw = zoh(ac, np.hstack([bc, bwc]), dt)
    return LinearModel(A=a, B=bu_bw[:, :NU], Bw=bu_bw[:, NU:], dt=dt, tau=tau)
