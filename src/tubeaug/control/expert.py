"""The output-feedback robust tube MPC expert: observer + RTMPC QP + ancillary controller.

Per step (``act``), for the default ``observer_form = "filter"``:

1. predict with the last command and correct with the current measurement,
   x_pred = A x_hat + B u_prev,  x_hat = x_pred + M (o_t - C x_pred);
   (``"predictor"``, the paper's literal recursion, instead uses
   x_hat_t = A x_hat_{t-1} + B u_{t-1} + L (o_{t-1} - C x_hat_{t-1}), so o_t enters x_hat_{t+1});
2. solve the condensed RTMPC QP for (x_bar*_0, u_bar*_0) given x_hat and X_des_t;
3. u = clip(u_bar*_0 + K (x_hat - x_bar*_0), U).

If the QP is infeasible or the solver fails the expert does not raise: it shifts its previous
plan by one step (or, with no plan yet, uses LQR on the reference with a least-squares
feed-forward), counts the fallback and marks the step in the record.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import numpy as np

from tubeaug.control.config import ExpertConfig
from tubeaug.control.design import ExpertDesign, design_expert
from tubeaug.control.rtmpc import CondensedRTMPC
from tubeaug.control.tube import Tube
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import ConfigError, require
from tubeaug.trajectories.base import check_reference_feasible

__all__ = ["ExpertConfig", "ExpertRecord", "RTMPCExpert"]

FALLBACK_STATUS = -100  # status recorded when no solve was attempted


@dataclass(frozen=True, eq=False)
class ExpertRecord:
    """Per-step log of an episode, T steps, world frame, SI units.

    Attributes:
        t_index: (T,) step index passed to ``act``.
        x_hat: (T, 8) state estimate used for the command.
        x_bar0: (T, 8) x_bar*_0, centre of the tube at that step.
        u_bar0: (T, 3) u_bar*_0, nominal command.
        u: (T, 3) applied command u = clip(u_bar0 + K (x_hat - x_bar0), U).
        x_bar_plan: (T, N+1, 8) nominal state plan.
        u_bar_plan: (T, N, 3) nominal input plan.
        solve_time_s: (T,) QP update + solve wall time [s] (0 where not solved).
        action_time_s: (T,) whole ``act`` wall time (observer + QP + ancillary) [s].
        fallback: (T,) True where the QP failed and the fallback plan was used.
        status: (T,) DAQP exit flag (1 optimal, -1 infeasible, ...).
    """

    t_index: np.ndarray
    x_hat: np.ndarray
    x_bar0: np.ndarray
    u_bar0: np.ndarray
    u: np.ndarray
    x_bar_plan: np.ndarray
    u_bar_plan: np.ndarray
    solve_time_s: np.ndarray
    action_time_s: np.ndarray
    fallback: np.ndarray
    status: np.ndarray

    def __post_init__(self) -> None:
        n = self.t_index.shape[0]
        for f in fields(self):
            arr = getattr(self, f.name)
            require(arr.shape[0] == n, f"record.{f.name}",
                    f"has {arr.shape[0]} steps, t_index has {n}")

    @property
    def n_fallbacks(self) -> int:
        return int(self.fallback.sum())


class RTMPCExpert:
    """Output-feedback RTMPC expert (paper §IV-B) with the step verb ``act``.

    Args:
        config: expert configuration.
        reference_windows: optional (T, N+1, 8) windows checked against X_bar at construction.

    Raises:
        ConfigError: invalid config, a tube that empties a constraint, or a reference that
            leaves the tightened constraints.
    """

    def __init__(self, config: ExpertConfig | None = None,
                 reference_windows: np.ndarray | None = None) -> None:
        self.config = config if config is not None else ExpertConfig()
        self.design: ExpertDesign = design_expert(self.config)
        d, cfg = self.design, self.config
        if reference_windows is not None:
            self.check_reference(reference_windows)
        self.qp = CondensedRTMPC(d.model.A, d.model.B, d.Q, d.R, d.P, cfg.horizon, d.X_bar,
                                 d.U_bar, d.X_N, d.tube.z, cfg.qp_primal_tol)
        a, b, c, gain = d.model.A, d.model.B, d.C, d.L
        # x_hat_new = E [x_hat; u_prev; o] (one product per step)
        if cfg.observer_form == "filter":
            imc = np.eye(NX) - gain @ c
            self._obs = np.hstack([imc @ a, imc @ b, gain])
        else:
            self._obs = np.hstack([a - gain @ c, b, gain])
        self._buf = np.zeros(2 * NX + NU)
        self._b_pinv = np.linalg.pinv(b)
        self._u_lo, self._u_hi = d.U.lower.copy(), d.U.upper.copy()
        self.n_fallbacks = 0
        self._started = False
        self._log: dict[str, list] = {}

    # --- read-only views -------------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """(3, 8) ancillary gain, u = u_bar + K (x - x_bar)."""
        return self.design.K

    @property
    def tube(self) -> Tube:
        """The tube: ``tube.z`` (Z box, 8) and ``tube.ks`` ([0 K] S box, 3)."""
        return self.design.tube

    @property
    def x_hat(self) -> np.ndarray:
        return self._x_hat.copy()

    def check_reference(self, windows: np.ndarray) -> None:
        """ConfigError unless every reference state in ``windows`` (..., 8) lies in X_bar."""
        check_reference_feasible(np.asarray(windows), self.design.X_bar.lower,
                                 self.design.X_bar.upper, field="expert.reference",
                                 dt=self.config.dt)

    # --- step verb --------------------------------------------------------------------------
    def reset(self, o0: np.ndarray) -> None:
        """Start an episode: x_hat_0 = C^-1 o0 (8,), clear the plan and the record."""
        o0 = np.asarray(o0, dtype=float)
        require(o0.shape == (NX,), "expert.reset", f"o0 must have shape (8,), got {o0.shape}")
        self._x_hat = np.linalg.solve(self.design.C, o0)
        self._o_prev = o0.copy()
        self._u_prev = np.zeros(NU)
        self._plan: tuple[np.ndarray, np.ndarray] | None = None
        self._started = True
        self._first = True
        self.n_fallbacks = 0
        self.qp.reset_working_set()
        self._log = {f.name: [] for f in fields(ExpertRecord)}

    def act(self, o: np.ndarray, t_index: int, x_des: np.ndarray) -> np.ndarray:
        """Command u (3,) for measurement o (8,) at step t_index with window x_des (N+1, 8)."""
        t0 = time.perf_counter()
        if not self._started:
            raise ConfigError("expert.act", "call reset(o0) before act")
        if x_des.shape != (self.config.horizon + 1, NX):
            raise ConfigError("expert.act", f"x_des must have shape "
                              f"({self.config.horizon + 1}, {NX}), got {x_des.shape}")
        o = np.asarray(o, dtype=float)
        if not self._first:
            buf = self._buf
            buf[:NX] = self._x_hat
            buf[NX:NX + NU] = self._u_prev
            buf[NX + NU:] = o if self.config.observer_form == "filter" else self._o_prev
            self._x_hat = self._obs @ buf
        self._first = False
        x_hat = self._x_hat
        sol = self.qp.solve(x_hat, x_des)
        if sol.ok:
            x_plan, u_plan = self.qp.plan(sol.z)
            fallback = False
        else:
            x_plan, u_plan = self._fallback_plan(x_des)
            fallback = True
            self.n_fallbacks += 1
            self.qp.reset_working_set()
        self._plan = (x_plan, u_plan)
        u = u_plan[0] + self.design.K @ (x_hat - x_plan[0])
        np.clip(u, self._u_lo, self._u_hi, out=u)
        self._u_prev = u
        self._o_prev = o
        log = self._log
        log["t_index"].append(t_index)
        log["x_hat"].append(x_hat)
        log["x_bar0"].append(x_plan[0])
        log["u_bar0"].append(u_plan[0])
        log["u"].append(u)
        log["x_bar_plan"].append(x_plan)
        log["u_bar_plan"].append(u_plan)
        log["solve_time_s"].append(sol.solve_time_s)
        log["fallback"].append(fallback)
        log["status"].append(sol.status)
        log["action_time_s"].append(time.perf_counter() - t0)
        return u.copy()

    def observe_applied(self, u: np.ndarray) -> None:
        """Record the command actually applied after the last ``act`` (e.g. the learner's, when
        the expert only labels the steps in DAgger), so the observer predicts with it."""
        u = np.clip(np.asarray(u, dtype=float).reshape(NU), self._u_lo, self._u_hi)
        self._u_prev = u

    def _fallback_plan(self, x_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Previous plan shifted by one step (tail extended with LQR towards x_des[N]); with no
        previous plan, the reference itself with its least-squares feed-forward input."""
        a, b, k = self.design.model.A, self.design.model.B, self.design.K
        if self._plan is None:
            u_ff = (x_des[1:] - x_des[:-1] @ a.T) @ self._b_pinv.T
            return x_des.copy(), np.clip(u_ff, self.design.U_bar.lower, self.design.U_bar.upper)
        xp, up = self._plan
        u_last = k @ (xp[-1] - x_des[-1])
        x_next = a @ xp[-1] + b @ u_last
        return np.vstack([xp[1:], x_next]), np.vstack([up[1:], u_last])

    # --- helpers ----------------------------------------------------------------------------
    def ancillary(self, x: np.ndarray, x_bar: np.ndarray, u_bar: np.ndarray) -> np.ndarray:
        """u = clip(u_bar + K (x - x_bar), U) for states x (..., 8) around a plan point
        x_bar (..., 8), u_bar (..., 3): the label of tube-augmented samples."""
        u = u_bar + (np.asarray(x) - x_bar) @ self.design.K.T
        return np.clip(u, self._u_lo, self._u_hi)

    def lqr_action(self, x_hat: np.ndarray, x_des: np.ndarray) -> np.ndarray:
        """LQR on the reference, no constraints: u = clip(u_ff + K (x_hat - x_des[0]), U), with
        u_ff the least-squares input taking x_des[0] to x_des[1] on the nominal model."""
        a = self.design.model.A
        u_ff = self._b_pinv @ (x_des[1] - a @ x_des[0])
        return np.clip(u_ff + self.design.K @ (x_hat - x_des[0]), self._u_lo, self._u_hi)

    def last_step(self) -> dict:
        """The latest step's record entries (field name -> value), without stacking arrays."""
        require(bool(self._log) and bool(self._log["t_index"]), "expert.last_step",
                "no step recorded yet")
        return {k: v[-1] for k, v in self._log.items()}

    def record(self) -> ExpertRecord:
        """The episode so far as arrays (see :class:`ExpertRecord`)."""
        n, h = NX, self.config.horizon
        empty = {"x_hat": (0, n), "x_bar0": (0, n), "u_bar0": (0, NU), "u": (0, NU),
                 "x_bar_plan": (0, h + 1, n), "u_bar_plan": (0, h, NU)}
        out = {}
        for f in fields(ExpertRecord):
            vals = self._log.get(f.name, [])
            if vals:
                out[f.name] = np.array(vals)
            else:
                out[f.name] = np.zeros(empty.get(f.name, (0,)))
        out["t_index"] = out["t_index"].astype(int)
        out["fallback"] = out["fallback"].astype(bool)
        out["status"] = out["status"].astype(int)
        for v in out.values():
            v.setflags(write=False)
        return ExpertRecord(**out)
