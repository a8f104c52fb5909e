"""RTMPC QP: equality with LQR when no constraint is active, with the CVXPY reference, fallback."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from helpers import act, expert_of, short

from tubeaug.agent import Agent
from tubeaug.control.expert import RTMPCExpert
from tubeaug.control.reference_qp import ReferenceRTMPC
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError
from tubeaug.trajectories.base import reference_windows
from tubeaug.trajectories.config import LemniscateParams, TrajectoryConfig
from tubeaug.trajectories.lemniscate import Lemniscate

HOVER = np.array([0.3, -0.2, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def expert() -> RTMPCExpert:
    return expert_of(mc_trajectories=300, mc_steps=120)


@pytest.fixture(scope="module")
def reference(expert: RTMPCExpert) -> ReferenceRTMPC:
    d, n = expert.design, expert.horizon
    return ReferenceRTMPC(d.model.A, d.model.B, d.Q, d.R, d.P, n, d.X_bar, d.U_bar, d.X_N,
                          d.tube.z)


def _lqr_plan_is_strictly_feasible(ex: RTMPCExpert, x_bar0: np.ndarray) -> bool:
    d = ex.design
    acl = d.model.A + d.model.B @ d.K
    e = x_bar0 - HOVER
    for i in range(ex.horizon + 1):
        if i >= 1 and not d.X_bar.contains(HOVER + e, tol=-1e-6):
            return False
        if i < ex.horizon and not d.U_bar.contains(d.K @ e, tol=-1e-6):
            return False
        e = acl @ e
    return True


def test_mpc_equals_lqr_inside_the_tube(expert: RTMPCExpert) -> None:
    """Hover reference, x_hat - x_des in Z: x_bar*_0 = x_des, u_bar*_0 = 0, u = K (x_hat - x_des).

    With terminal cost P and no active constraint, the optimal plan from any x_bar_0 is the LQR
    one, of cost (x_bar_0 - x_des)' P (x_bar_0 - x_des); minimising that over the box
    x_bar_0 in x_hat - Z picks x_bar_0 = x_des when x_des lies in it.
    """
    win = np.tile(HOVER, (expert.horizon + 1, 1))
    rng = np.random.default_rng(1)
    for _ in range(5):
        x_hat = HOVER + rng.uniform(-0.9, 0.9, 8) * expert.tube.z.upper
        sol = expert.qp.solve(x_hat, win)
        assert sol.ok
        x_plan, u_plan = expert.qp.plan(sol.z)
        assert np.allclose(x_plan[0], HOVER, atol=1e-6)
        assert np.allclose(u_plan[0], 0.0, atol=1e-6)
        u = u_plan[0] + expert.K @ (x_hat - x_plan[0])
        assert np.allclose(u, expert.K @ (x_hat - HOVER), atol=1e-6)


def test_mpc_equals_lqr_outside_the_tube(expert: RTMPCExpert) -> None:
    """x_hat outside x_des ⊕ Z, constraints inactive: x_bar*_0 = argmin of the P-norm over the
    box, the plan is the LQR plan from it, the cost is ||x_bar_0 - x_des||_P^2, and the applied
    u = u_bar*_0 + K (x_hat - x_bar*_0) = K (x_hat - x_des) exactly as LQR."""
    d = expert.design
    win = np.tile(HOVER, (expert.horizon + 1, 1))
    z = d.tube.z
    x_hat = HOVER + np.array([1.3, -1.2, 1.1, 1.2, 0.0, 0.0, 0.0, 0.0]) * z.upper
    sol = expert.qp.solve(x_hat, win)
    assert sol.ok
    x_plan, u_plan = expert.qp.plan(sol.z)
    # the small box QP  min (x0 - x_des)' P (x0 - x_des)  s.t. x_hat - x0 in Z
    x0 = cp.Variable(8)
    cp.Problem(cp.Minimize(cp.quad_form(x0 - HOVER, d.P)),
               [x_hat - x0 >= z.lower, x_hat - x0 <= z.upper]).solve(solver=cp.CLARABEL)
    assert _lqr_plan_is_strictly_feasible(expert, x_plan[0])
    assert np.allclose(x_plan[0], x0.value, atol=1e-5)
    assert np.allclose(u_plan, (x_plan[:-1] - HOVER) @ d.K.T, atol=1e-6)
    e0 = x_plan[0] - HOVER
    assert expert.qp.cost(sol.z, win) == pytest.approx(e0 @ d.P @ e0, rel=1e-8)
    u = u_plan[0] + d.K @ (x_hat - x_plan[0])
    assert np.allclose(u, d.K @ (x_hat - HOVER), atol=1e-6)


def test_fast_qp_equals_cvxpy_reference(expert: RTMPCExpert, reference: ReferenceRTMPC) -> None:
    """Random feasible instances along the figure-eight, some with active constraints."""
    wins = reference_windows(Lemniscate(), 0.1, expert.horizon, 300)
    rng = np.random.default_rng(0)
    spread = np.array([1.2, 1.2, 0.5, 1.5, 1.5, 0.5, 0.3, 0.3])
    n_active = 0
    for t in rng.choice(300, 16, replace=False):
        x_hat = wins[t, 0] + rng.uniform(-1, 1, 8) * spread
        sol = expert.qp.solve(x_hat, wins[t])
        ref = reference.solve(x_hat, wins[t])
        assert sol.ok and ref.status == "optimal"
        x_plan, u_plan = expert.qp.plan(sol.z)
        assert np.abs(x_plan - ref.x_bar).max() < 1e-6
        assert np.abs(u_plan - ref.u_bar).max() < 1e-6
        assert expert.qp.cost(sol.z, wins[t]) == pytest.approx(ref.cost, rel=1e-7, abs=1e-7)
        d = expert.design
        n_active += int(np.any(np.isclose(u_plan, d.U_bar.upper, atol=1e-7))
                        | np.any(np.isclose(u_plan, d.U_bar.lower, atol=1e-7))
                        | np.any(np.isclose(x_plan[1:], d.X_bar.upper, atol=1e-7))
                        | np.any(np.isclose(x_plan[1:], d.X_bar.lower, atol=1e-7)))
    assert n_active >= 3  # the comparison covered active input or state constraints


def test_infeasible_step_falls_back_to_shifted_plan() -> None:
    ex = expert_of(mc_trajectories=100, mc_steps=100)
    win = np.tile(HOVER, (ex.horizon + 1, 1))
    for t in range(3):
        act(ex, HOVER, t, win)
    plan_before = ex.record().x_bar_plan[-1]
    far = HOVER + np.array([0.0, 9.0, 0, 0, 0, 0, 0, 0])  # way outside the room
    u = act(ex, far, 3, win)
    rec = ex.record()
    assert ex.n_fallbacks == 1 and rec.n_fallbacks == 1
    assert rec.fallback.tolist() == [False, False, False, True]
    assert rec.status[-1] < 0
    assert np.allclose(rec.x_bar_plan[-1][:-1], plan_before[1:])
    assert np.all(np.isfinite(u)) and ex.design.U.contains(u)
    # the solver recovers on the next feasible instance
    act(ex, HOVER, 4, win)
    assert not ex.record().fallback[-1]


def test_infeasible_first_step_uses_lqr_on_reference() -> None:
    ex = expert_of(mc_trajectories=100, mc_steps=100)
    win = np.tile(HOVER, (ex.horizon + 1, 1))
    far = HOVER + np.array([0.0, 9.0, 0, 0, 0, 0, 0, 0])
    u = act(ex, far, 0, win)
    rec = ex.record()
    assert rec.fallback[0] and ex.n_fallbacks == 1
    assert np.allclose(rec.x_bar0[0], HOVER)
    assert np.allclose(u, ex.lqr_action(far, win))


def test_record_shapes_and_expert_protocol(expert: RTMPCExpert) -> None:
    wins = reference_windows(Lemniscate(), 0.1, expert.horizon, 20)
    for t in range(20):
        u = act(expert, wins[t, 0], t, wins[t])
        assert u.shape == (3,)
    rec = expert.record()
    n = expert.horizon
    assert isinstance(expert, Agent)
    assert rec.x_hat.shape == (20, 8) and rec.u.shape == (20, 3) and rec.u_bar0.shape == (20, 3)
    assert rec.x_bar_plan.shape == (20, n + 1, 8) and rec.u_bar_plan.shape == (20, n, 3)
    assert rec.fallback.dtype == bool and rec.n_fallbacks == 0
    assert np.allclose(rec.x_bar0, rec.x_bar_plan[:, 0])
    # the ancillary law u = clip(u_bar + K (x_hat - x_bar), U) reproduces the applied command
    d = expert.design
    u = np.clip(rec.u_bar0 + (rec.x_hat - rec.x_bar0) @ d.K.T, d.U.lower, d.U.upper)
    assert np.allclose(u, rec.u)


def test_a_reference_leaving_the_tightened_box_is_refused_by_the_task() -> None:
    build_task(short(3.0))  # the paper's fits
    x_bar = build_task().design.X_bar
    too_wide = LemniscateParams(a=float(x_bar.upper[0]) + 0.05, duration=3.0)
    with pytest.raises(ConfigError, match="trajectory.*on x.*first at t = "):
        build_task(TaskConfig(trajectory=TrajectoryConfig(lemniscate=too_wide)))
