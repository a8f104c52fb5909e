"""The RTMPC QP written plainly in CVXPY (uncondensed) and solved by Clarabel.

This is the readable statement of paper eq. "ofrtmpc" that the tests and the benchmark check the
fast condensed DAQP solver (:mod:`tubeaug.control.rtmpc`) against. It is built once with
``cp.Parameter`` for the estimate and the reference window (DPP), so each solve only re-binds
parameters; it is still ~100x slower than the condensed solver and is not used in the loop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from tubeaug.control.sets import Box


def _sqrt_psd(w: np.ndarray) -> np.ndarray:
    """W_half with W_half' W_half = W for a symmetric PSD W."""
    vals, vecs = np.linalg.eigh(0.5 * (w + w.T))
    return np.sqrt(np.clip(vals, 0.0, None))[:, None] * vecs.T


@dataclass(frozen=True, eq=False)
class ReferenceSolution:
    """Solution of the reference QP.

    Attributes:
        x_bar: (N+1, n) nominal states.
        u_bar: (N, m) nominal inputs.
        status: CVXPY status string ("optimal", "infeasible", ...).
        cost: objective value (paper's cost).
        solve_time_s: wall time of ``problem.solve`` [s].
    """

    x_bar: np.ndarray
    u_bar: np.ndarray
    status: str
    cost: float
    solve_time_s: float


class ReferenceRTMPC:
    """Same arguments as :class:`tubeaug.control.rtmpc.CondensedRTMPC` (except ``primal_tol``)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
                 p: np.ndarray, horizon: int, x_bar: Box, u_bar: Box, terminal: Box,
                 tube_z: Box, tol: float = 1e-10) -> None:
        n, m = b.shape
        self.x_hat = cp.Parameter(n, name="x_hat")
        self.x_des = cp.Parameter((horizon + 1, n), name="x_des")
        xb = cp.Variable((horizon + 1, n), name="x_bar")
        ub = cp.Variable((horizon, m), name="u_bar")
        e = xb - self.x_des
        cost = (cp.sum_squares(e[:horizon] @ _sqrt_psd(q).T)
                + cp.sum_squares(ub @ _sqrt_psd(r).T)
                + cp.sum_squares(_sqrt_psd(p) @ e[horizon]))
        cons = [
            xb[1:] == xb[:-1] @ a.T + ub @ b.T,  # nominal dynamics
            self.x_hat - xb[0] >= tube_z.lower,  # x_hat in x_bar_0 ⊕ Z
            self.x_hat - xb[0] <= tube_z.upper,
            ub >= u_bar.lower[None, :],
            ub <= u_bar.upper[None, :],
            xb[horizon] >= terminal.lower,
            xb[horizon] <= terminal.upper,
        ]
        if horizon > 1:
            cons += [xb[1:horizon] >= x_bar.lower[None, :], xb[1:horizon] <= x_bar.upper[None, :]]
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        assert self.problem.is_dpp()
        self._xb, self._ub = xb, ub
        self._opts = {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol,
                      "tol_ktratio": 1e-8, "max_iter": 500}

    def solve(self, x_hat: np.ndarray, x_des: np.ndarray) -> ReferenceSolution:
        """Solve for the estimate x_hat (n,) and the reference window x_des (N+1, n)."""
        self.x_hat.value = np.asarray(x_hat, dtype=float)
        self.x_des.value = np.asarray(x_des, dtype=float)
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=cp.CLARABEL, **self._opts)
        except cp.error.SolverError:
            return ReferenceSolution(np.full(self._xb.shape, np.nan),
                                     np.full(self._ub.shape, np.nan), "solver_error",
                                     float("nan"), time.perf_counter() - t0)
        dt = time.perf_counter() - t0
        status = str(self.problem.status)
        if self._xb.value is None:
            return ReferenceSolution(np.full(self._xb.shape, np.nan),
                                     np.full(self._ub.shape, np.nan), status, float("nan"), dt)
        return ReferenceSolution(np.array(self._xb.value), np.array(self._ub.value), status,
                                 float(self.problem.value), dt)
