"""Luenberger observer gain for the expert (paper eq. "estimator", C = I).

Two update orders are supported; both have an exact error system (see ``tubeaug.control.tube``):

* ``"predictor"`` (the paper's form): x_hat_{t+1} = A x_hat_t + B u_t + L (o_t - C x_hat_t).
  The command u_t uses x_hat_t, built from the measurements up to o_{t-1}; o_t enters x_hat_{t+1}.
  Estimation error: e_{t+1} = (A - L C) e_t + w_t - L v_t.
* ``"filter"`` (current-measurement form): x_pred = A x_hat_{t-1} + B u_{t-1}, then
  x_hat_t = x_pred + M (o_t - C x_pred), so u_t already reacts to o_t.
  Estimation error: e_{t+1} = (I - M C) A e_t + (I - M C) w_t - M v_{t+1}.

With C = I, any real discrete poles lam_i are placed exactly and in closed form:
predictor L = (A - diag(lam)) C^-1 gives A - L C = diag(lam); filter M = (I - diag(lam) A^-1) C^-1
gives (I - M C) A = diag(lam).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from tubeaug.errors import require

ObserverForm = Literal["predictor", "filter"]
OBSERVER_FORMS: tuple[str, ...] = ("predictor", "filter")


def discrete_poles(rates: float | np.ndarray, dt: float, n: int,
                   field: str = "expert.observer_pole_rate") -> np.ndarray:
    """Discrete poles exp(-rate dt) (n,) of continuous pole rates [rad/s] (scalar or (n,)).

    Raises:
        ConfigError: a rate that is not a positive finite number (its pole would not lie strictly
            inside the unit circle), or a wrong number of rates.
    """
    r = np.broadcast_to(np.asarray(rates, dtype=float), (n,)) if np.ndim(rates) == 0 \
        else np.asarray(rates, dtype=float)
    require(r.shape == (n,), field, f"needs 1 or {n} pole rates, got shape {r.shape}")
    require(bool(np.all(np.isfinite(r))), field, f"pole rates must be finite, got {r}")
    require(bool(np.all(r > 0)), field,
            f"continuous observer poles must be positive rates [rad/s] (a pole at -rate), "
            f"got {r}: exp(-rate*dt) would lie on or outside the unit circle")
    return np.exp(-r * dt)


def observer_gain(a: np.ndarray, c: np.ndarray, poles: np.ndarray,
                  form: ObserverForm = "predictor",
                  field: str = "expert.observer_pole_rate") -> np.ndarray:
    """Observer gain (n, n_o) placing the estimation-error eigenvalues at ``poles``.

    Args:
        a: (n, n) state matrix.
        c: (n_o, n) output matrix; must be square and invertible (the expert measures x).
        poles: (n,) real discrete poles, all strictly inside the unit circle.
        form: "predictor" (returns L, error matrix A - L C) or "filter" (returns M, error
            matrix (I - M C) A).
        field: config field named in error messages.

    Raises:
        ConfigError: poles on/outside the unit circle, non-invertible C, unknown form.
    """
    n = a.shape[0]
    poles = np.asarray(poles, dtype=float)
    require(poles.shape == (n,), field, f"needs {n} discrete poles, got shape {poles.shape}")
    require(bool(np.all(np.abs(poles) < 1.0)), field,
            f"discrete observer poles must lie strictly inside the unit circle, got {poles}")
    require(c.shape == (n, n) and np.linalg.matrix_rank(c) == n, "expert.output_matrix",
            "the closed-form placement needs a square invertible C (observability index 1)")
    require(form in OBSERVER_FORMS, "expert.observer_form", f"must be one of {OBSERVER_FORMS}")
    lam = np.diag(poles)
    c_inv = np.linalg.inv(c)
    if form == "predictor":
        return (a - lam) @ c_inv
    return (np.eye(n) - lam @ np.linalg.inv(a)) @ c_inv


def estimation_error_matrix(a: np.ndarray, c: np.ndarray, gain: np.ndarray,
                            form: ObserverForm = "predictor") -> np.ndarray:
    """The matrix E of the noise-free estimation error recursion e_{t+1} = E e_t."""
    if form == "predictor":
        return a - gain @ c
    return (np.eye(a.shape[0]) - gain @ c) @ a
