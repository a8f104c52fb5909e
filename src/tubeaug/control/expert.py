"""The output-feedback robust tube MPC expert: observer + RTMPC QP + ancillary controller.

Per step (``act``), for the default ``observer_form = "filter"``:

1. predict with the last command and correct with the current measurement,
   x_pred = A x_hat + B u_prev,  x_hat = x_pred + M (o_t - C x_pred);
   (``"predictor"``, the paper's literal recursion, instead uses
   x_hat_t = A x_hat_{t-1} + B u_{t-1} + L (o_{t-1} - C x_hat_{t-1}), so o_t enters x_hat_{t+1});
2. solve the condensed RTMPC QP for (x_bar*_0, u_bar*_0) given x_hat and X_des_t;
3. u = clip(u_bar*_0 + K (x_hat - x_bar*_0), U).

Steps 2 and 3 are :meth:`RTMPCExpert.decide`, for any estimate and previous plan: the expert's
own labels of tube samples use it (:mod:`tubeaug.learning.imitation.expert_labels`).

If the QP is infeasible or the solver fails the expert does not raise: it shifts its previous
plan by one step (or, with no plan yet, uses LQR on the reference with a least-squares
feed-forward), counts the fallback and marks the step in the record.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import numpy as np

from tubeaug.agent import Observation
from tubeaug.control.config import ExpertConfig
from tubeaug.control.design import ExpertDesign, design_expert
from tubeaug.control.plant import Plant
from tubeaug.control.rtmpc import CondensedRTMPC, QPSolution
from tubeaug.control.tube import Tube
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import ConfigError, require

__all__ = ["Decision", "ExpertRecord", "Plan", "RTMPCExpert"]

#: A nominal plan: states x_bar (N+1, 8) and inputs u_bar (N, 3).
Plan = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True, eq=False)
class Decision:
    """One decision of the expert (:meth:`RTMPCExpert.decide`).

    Attributes:
        u: (3,) command u = clip(u_bar_0 + K (x_hat - x_bar_0), U).
        plan: the nominal plan it used, the QP's or the fallback one.
        solution: the QP's solve (its status, time and iterations).
        fallback: True where the QP failed and the fallback plan was used.
    """

    u: np.ndarray
    plan: Plan
    solution: QPSolution
    fallback: bool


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
    """Output-feedback RTMPC expert (paper §IV-B) behind the agent contract.

    ``reset(obs0)`` starts the observer from the first measurement; ``act(obs)`` estimates the
    state from ``obs.o``, solves the QP for ``obs.reference`` and returns the command. The
    reference is checked against the tightened constraints once, by the task set-up
    (:class:`tubeaug.envs.task.Task`), not per expert.

    Args:
        design: the offline design (shared, see :func:`tubeaug.control.design.design_expert`).
        horizon: prediction horizon N of the QP (the design's config's).
        qp_primal_tol: DAQP primal feasibility tolerance.
    """

    def __init__(self, design: ExpertDesign, horizon: int, qp_primal_tol: float = 1e-9) -> None:
        self.design = design
        self.horizon = horizon
        d = design
        self.qp = CondensedRTMPC(d.model.A, d.model.B, d.Q, d.R, d.P, horizon, d.X_bar,
                                 d.U_bar, d.X_N, d.initial_box, qp_primal_tol)
        self.observer = d.observer()
        self._b_pinv = np.linalg.pinv(d.model.B)
        self._u_lo, self._u_hi = d.U.lower.copy(), d.U.upper.copy()
        self.n_fallbacks = 0
        self._started = False
        self._log: dict[str, list] = {}

    @classmethod
    def of(cls, config: ExpertConfig, plant: Plant) -> RTMPCExpert:
        """An expert with the (cached) design of ``config`` for ``plant``."""
        return cls(design_expert(config, plant), config.horizon, config.qp_primal_tol)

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
        """The latest state estimate (8,)."""
        return self.observer.x_hat

    # --- the agent contract -----------------------------------------------------------------
    def reset(self, obs: Observation) -> None:
        """Start an episode: x_hat_0 = C^-1 o_0, clear the plan and the record."""
        self.observer.reset(obs.o)
        self._plan: Plan | None = None
        self._started = True
        self.n_fallbacks = 0
        self.qp.reset_working_set()
        self._log = {f.name: [] for f in fields(ExpertRecord)}

    def act(self, obs: Observation) -> np.ndarray:
        """Command u (3,) for the measurement ``obs.o`` and the window ``obs.reference``."""
        t0 = time.perf_counter()
        if not self._started:
            raise ConfigError("expert.act", "call reset(obs) before act")
        x_des = obs.reference
        if x_des.shape != (self.horizon + 1, NX):
            raise ConfigError("expert.act", f"the reference window must have shape "
                              f"({self.horizon + 1}, {NX}), got {x_des.shape}")
        x_hat = self.observer.update(obs.o)
        step = self.decide(x_hat, x_des, self._plan)
        sol, u, fallback = step.solution, step.u, step.fallback
        self._plan = step.plan
        x_plan, u_plan = step.plan
        self.n_fallbacks += int(fallback)
        self.observer.applied(u)
        log = self._log
        log["t_index"].append(obs.t_index)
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
        self.observer.applied(np.clip(np.asarray(u, dtype=float).reshape(NU), self._u_lo,
                                      self._u_hi))

    def decide(self, x_hat: np.ndarray, x_des: np.ndarray, previous: Plan | None) -> Decision:
        """What the expert commands at the estimate ``x_hat`` (8,) for the window ``x_des``
        (N+1, 8) when its plan of the step before was ``previous``: the QP's plan, or the
        fallback plan where the QP fails, and u = clip(u_bar_0 + K (x_hat - x_bar_0), U).

        Touches neither the observer nor the record nor the expert's own plan; only the QP's
        working set (the next solve is hot-started from it; forgotten after a failed solve).
        :meth:`act` is this after the observer's update.
        """
        sol = self.qp.solve(x_hat, x_des)
        if sol.ok:
            plan = self.qp.plan(sol.z)
        else:
            plan = self._fallback_plan(x_des, previous)
            self.qp.reset_working_set()
        x_plan, u_plan = plan
        u = u_plan[0] + self.design.K @ (x_hat - x_plan[0])
        np.clip(u, self._u_lo, self._u_hi, out=u)
        return Decision(u=u, plan=plan, solution=sol, fallback=not sol.ok)

    def _fallback_plan(self, x_des: np.ndarray, previous: Plan | None) -> Plan:
        """The ``previous`` plan shifted by one step (tail extended with LQR towards x_des[N]);
        with no previous plan, the reference itself with its least-squares feed-forward input."""
        a, b, k = self.design.model.A, self.design.model.B, self.design.K
        if previous is None:
            u_ff = (x_des[1:] - x_des[:-1] @ a.T) @ self._b_pinv.T
            return x_des.copy(), np.clip(u_ff, self.design.U_bar.lower, self.design.U_bar.upper)
        xp, up = previous
        u_last = k @ (xp[-1] - x_des[-1])
        x_next = a @ xp[-1] + b @ u_last
        return np.vstack([xp[1:], x_next]), np.vstack([up[1:], u_last])

    # --- helpers ----------------------------------------------------------------------------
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
        n, h = NX, self.horizon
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
