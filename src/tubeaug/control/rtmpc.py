"""The output-feedback RTMPC quadratic program (paper eq. "ofrtmpc"), condensed, solved by DAQP.

Decision vector z = [x_bar_0 (n); u_bar_0 .. u_bar_{N-1} (N m)]: the nominal states are
eliminated with x_bar_i = A^i x_bar_0 + sum_{j<i} A^{i-1-j} B u_bar_j, i.e. x_bar = S z with
S = [Phi | Gamma] ((N+1) n, n + N m). For N = 30, n = 8, m = 3 that is 98 variables.

    min_z   sum_{i<N} ||x_bar_i - x_des_i||_Q^2 + ||u_bar_i||_R^2 + ||x_bar_N - x_des_N||_P^2
    s.t.    x_hat - x_bar_0 in Z          (simple bounds on z[:n], the only x_hat dependence)
            u_bar_i in U_bar              (simple bounds on z[n:], constant)
            x_bar_i in X_bar, i = 1..N-1  (general constraints, constant)
            x_bar_N in X_N                (general constraints, constant)

The Hessian H = S' Qb S + Rb and the constraint matrix are built once; per solve only the
linear term f = F vec(X_des) (F = -S' Qb, precomputed) and the 2 n bounds of x_bar_0 change.
x_bar_0 in X_bar is not imposed: the true state x_t is already realised when the QP is solved,
so that constraint cannot protect it; it would only make the QP infeasible earlier when the
estimate drifts near a wall (the shifted previous plan satisfies it anyway).

The DAQP workspace (``daqp.Model``) is set up once; ``update`` refreshes f and the bounds and
keeps the previous working set, so every solve is hot-started from the last active set.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import daqp
import numpy as np

from tubeaug.control.sets import Box

DAQP_INF = 1e30
DAQP_OPTIMAL = (1, 2)  # 1: optimal, 2: optimal (soft constraints satisfied)


@dataclass(frozen=True, eq=False)
class QPSolution:
    """One solve of the RTMPC QP.

    Attributes:
        z: (n + N m,) decision vector [x_bar_0; u_bar_0..u_bar_{N-1}] (views of a fresh array).
        status: DAQP exit flag (1 optimal; -1 infeasible; other negatives: failure).
        solve_time_s: wall time of update + solve [s].
        iterations: active-set iterations used.
    """

    z: np.ndarray
    status: int
    solve_time_s: float
    iterations: int

    @property
    def ok(self) -> bool:
        return self.status in DAQP_OPTIMAL and bool(np.all(np.isfinite(self.z)))


def prediction_matrices(a: np.ndarray, b: np.ndarray, horizon: int) -> np.ndarray:
    """S ((N+1) n, n + N m) with stacked x_bar = S [x_bar_0; u_bar_0; ...; u_bar_{N-1}]."""
    n, m = b.shape
    s = np.zeros(((horizon + 1) * n, n + horizon * m))
    s[:n, :n] = np.eye(n)
    for i in range(1, horizon + 1):
        rows, prev = slice(i * n, (i + 1) * n), slice((i - 1) * n, i * n)
        s[rows, :] = a @ s[prev, :]
        s[rows, n + (i - 1) * m: n + i * m] = b
    return s


class CondensedRTMPC:
    """The RTMPC QP in condensed form with a persistent, hot-started DAQP workspace.

    Args:
        a, b: (n, n), (n, m) nominal model.
        q, r, p: (n, n), (m, m), (n, n) stage, input and terminal weights.
        horizon: N >= 1.
        x_bar: tightened state box X_bar (n,).
        u_bar: tightened input box U_bar (m,).
        terminal: terminal box X_N (n,).
        tube_z: tube box Z (n,); x_hat - x_bar_0 must lie in it.
        primal_tol: DAQP primal feasibility tolerance.
    """

    def __init__(self, a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
                 p: np.ndarray, horizon: int, x_bar: Box, u_bar: Box, terminal: Box,
                 tube_z: Box, primal_tol: float = 1e-9) -> None:
        n, m = b.shape
        self.n, self.m, self.horizon = n, m, horizon
        self.nz = n + horizon * m
        s = prediction_matrices(a, b, horizon)
        qb = np.kron(np.eye(horizon + 1), q)
        qb[horizon * n:, horizon * n:] = p
        rb = np.zeros((self.nz, self.nz))
        rb[n:, n:] = np.kron(np.eye(horizon), r)
        self.S = s
        self.Qb = qb
        self.Rb = rb
        h = s.T @ qb @ s + rb
        self.H = 0.5 * (h + h.T)
        self.F = -s.T @ qb  # f = F @ vec(X_des)
        self.A_con = np.ascontiguousarray(s[n:, :])  # x_bar_1..x_bar_N
        lo_g = np.concatenate([np.tile(x_bar.lower, horizon - 1), terminal.lower])
        hi_g = np.concatenate([np.tile(x_bar.upper, horizon - 1), terminal.upper])
        self._z_lo, self._z_hi = tube_z.lower.copy(), tube_z.upper.copy()
        self._bl = np.clip(np.concatenate([np.zeros(n), np.tile(u_bar.lower, horizon), lo_g]),
                           -DAQP_INF, DAQP_INF)
        self._bu = np.clip(np.concatenate([np.zeros(n), np.tile(u_bar.upper, horizon), hi_g]),
                           -DAQP_INF, DAQP_INF)
        self._f = np.zeros(self.nz)
        self._sense = np.zeros(self._bu.shape[0], dtype=np.int32)
        self._model = daqp.Model()
        self._model.settings = {"primal_tol": primal_tol}
        self._set_x_hat(np.zeros(n))
        flag, _ = self._model.setup(self.H, self._f, self.A_con, self._bu, self._bl, self._sense)
        if flag < 0:
            raise RuntimeError(f"DAQP setup failed with exit flag {flag}")

    def _set_x_hat(self, x_hat: np.ndarray) -> None:
        n = self.n
        np.subtract(x_hat, self._z_hi, out=self._bl[:n])
        np.subtract(x_hat, self._z_lo, out=self._bu[:n])

    def solve(self, x_hat: np.ndarray, x_des: np.ndarray) -> QPSolution:
        """Solve for the estimate x_hat (n,) and the reference window x_des (N+1, n)."""
        t0 = time.perf_counter()
        np.dot(self.F, x_des.reshape(-1), out=self._f)
        self._set_x_hat(x_hat)
        self._model.update(f=self._f, bupper=self._bu, blower=self._bl)
        z, _, flag, info = self._model.solve()
        dt = time.perf_counter() - t0
        return QPSolution(z=z, status=int(flag), solve_time_s=dt,
                          iterations=int(info.get("iterations", -1)))

    def reset_working_set(self) -> None:
        """Forget the hot-start working set (after a failed solve)."""
        self._model.update(sense=self._sense)

    def plan(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nominal plan of a decision vector: x_bar (N+1, n), u_bar (N, m)."""
        return (self.S @ z).reshape(self.horizon + 1, self.n), \
            z[self.n:].reshape(self.horizon, self.m)

    def cost(self, z: np.ndarray, x_des: np.ndarray) -> float:
        """The QP objective (paper's cost, not DAQP's halved one) at z."""
        e = self.S @ z - x_des.reshape(-1)
        return float(e @ self.Qb @ e + z @ self.Rb @ z)
