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


class Observer:
    """The Luenberger observer as a stateful estimator: the one used by the expert and by the
    state-input policy of SA (which the paper feeds with the expert's own estimator).

    Per step, :meth:`update` takes the current measurement o_t and returns x_hat_t; the command
    applied at that step is reported with :meth:`applied`, so that the next prediction uses the
    command that was actually flown (the learner's, when the expert only labels in DAgger).
    Both forms are one product x_hat = E [x_hat; u_prev; o] with E built once:
    ``"filter"``: E = [(I - M C) A, (I - M C) B, M] with o = o_t;
    ``"predictor"``: E = [A - L C, B, L] with o = o_{t-1}.

    Args:
        a, b: (n, n), (n, m) model matrices.
        c: (n, n) output matrix (invertible).
        gain: (n, n) L (predictor) or M (filter) from :func:`observer_gain`.
        form: the update order.
    """

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, gain: np.ndarray,
                 form: ObserverForm = "filter") -> None:
        require(form in OBSERVER_FORMS, "expert.observer_form", f"must be one of {OBSERVER_FORMS}")
        n, m = b.shape
        if form == "filter":
            imc = np.eye(n) - gain @ c
            self._e = np.hstack([imc @ a, imc @ b, gain])
        else:
            self._e = np.hstack([a - gain @ c, b, gain])
        self.form = form
        self._c = c
        self._n, self._m = n, m
        self._buf = np.zeros(2 * n + m)
        self._x_hat = np.zeros(n)
        self._o_prev = np.zeros(n)
        self._started = False
        self._first = True

    @property
    def x_hat(self) -> np.ndarray:
        """The latest estimate (n,) (a copy)."""
        return self._x_hat.copy()

    def reset(self, o0: np.ndarray) -> np.ndarray:
        """Start from the first measurement: x_hat_0 = C^-1 o0; the previous command is 0."""
        o0 = np.asarray(o0, dtype=float)
        require(o0.shape == (self._n,), "observer.reset",
                f"o0 must have shape ({self._n},), got {o0.shape}")
        self._x_hat = np.linalg.solve(self._c, o0)
        self._o_prev = o0.copy()
        self._buf[self._n:self._n + self._m] = 0.0
        self._started = True
        self._first = True
        return self._x_hat

    def update(self, o: np.ndarray) -> np.ndarray:
        """x_hat_t from the measurement o_t (n,); the first call after reset returns x_hat_0."""
        require(self._started, "observer.update", "call reset(o0) first")
        o = np.asarray(o, dtype=float)
        if not self._first:
            buf, n, m = self._buf, self._n, self._m
            buf[:n] = self._x_hat
            buf[n + m:] = o if self.form == "filter" else self._o_prev
            self._x_hat = self._e @ buf
        self._first = False
        self._o_prev = o
        return self._x_hat

    def applied(self, u: np.ndarray) -> None:
        """The command (m,) applied after the latest update (used by the next prediction)."""
        self._buf[self._n:self._n + self._m] = u
