"""LQR and observer: analytic facts (optimal cost x'Px, exact pole placement, error decay)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import act, expert_of

from tubeaug.control.config import ExpertConfig
from tubeaug.control.lqr import dlqr
from tubeaug.control.observer import discrete_poles, estimation_error_matrix, observer_gain
from tubeaug.dynamics.linear import discrete_hover_model
from tubeaug.dynamics.params import VehicleParams
from tubeaug.errors import ConfigError

MODEL = discrete_hover_model(VehicleParams(), tau=0.15, dt=0.1)
WEIGHTS = [
    (np.diag(ExpertConfig().q_diag), np.diag(ExpertConfig().r_diag)),
    (np.diag([10.0, 10, 10, 1, 1, 1, 1, 1]), np.diag([1.0, 1, 1])),
]


@pytest.mark.parametrize("q,r", WEIGHTS)
def test_lqr_cost_equals_xPx(q: np.ndarray, r: np.ndarray) -> None:
    """Infinite-horizon cost of u = K x from x0 equals x0' P x0 (python-control's LQR check)."""
    a, b = MODEL.A, MODEL.B
    k, p = dlqr(a, b, q, r)
    rng = np.random.default_rng(0)
    for _ in range(3):
        x0 = rng.normal(size=8)
        x, cost = x0.copy(), 0.0
        for _ in range(3000):
            u = k @ x
            cost += x @ q @ x + u @ r @ u
            x = a @ x + b @ u
        assert cost == pytest.approx(x0 @ p @ x0, rel=1e-9)


def test_lqr_gain_convention_and_riccati_residual() -> None:
    q, r = WEIGHTS[0]
    a, b = MODEL.A, MODEL.B
    k, p = dlqr(a, b, q, r)
    assert np.allclose(k, -np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a))
    residual = a.T @ p @ a - p - a.T @ p @ b @ np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a) + q
    assert np.abs(residual).max() < 1e-8 * np.abs(p).max()
    assert np.abs(np.linalg.eigvals(a + b @ k)).max() < 1.0


@pytest.mark.parametrize("form", ["predictor", "filter"])
def test_observer_poles_placed_exactly(form: str) -> None:
    lam = discrete_poles(30.0, 0.1, 8)
    gain = observer_gain(MODEL.A, np.eye(8), lam, form)  # type: ignore[arg-type]
    e = estimation_error_matrix(MODEL.A, np.eye(8), gain, form)  # type: ignore[arg-type]
    assert np.allclose(e, np.exp(-3.0) * np.eye(8), atol=1e-12)


@pytest.mark.parametrize("form", ["predictor", "filter"])
def test_expert_observer_error_shrinks_by_exp_minus_3(form: str) -> None:
    """Noise-free, the expert's own estimate error x - x_hat shrinks by exp(-30 Ts) per step."""
    ex = expert_of(observer_form=form, mc_trajectories=50, mc_steps=50)
    a, b = ex.design.model.A, ex.design.model.B
    x_des = np.tile(np.array([0.0, 0, 1.5, 0, 0, 0, 0, 0]), (31, 1))
    x = x_des[0] + np.array([0.05, -0.05, 0.02, 0.03, 0, 0, 0.01, 0])
    o0 = x + np.array([0.1, -0.1, 0.2, 0.1, 0.1, -0.1, 0.02, -0.02])  # wrong first estimate
    errors, x_true = [], []
    for t in range(6):
        # the filter form corrects with o_t; the predictor form's x_hat_t uses only o_{t-1}
        u = act(ex, x if t > 0 else o0, t, x_des)
        x_true.append(x)
        x = a @ x + b @ u
    rec = ex.record()
    errors = np.array(x_true) - rec.x_hat
    ratios = np.linalg.norm(errors[2:], axis=1) / np.linalg.norm(errors[1:-1], axis=1)
    assert np.allclose(ratios, np.exp(-3.0), rtol=1e-6)


def test_config_errors_name_the_field() -> None:
    with pytest.raises(ConfigError, match="expert.horizon"):
        ExpertConfig(horizon=0)
    with pytest.raises(ConfigError, match="expert.observer_pole_rate"):
        ExpertConfig(observer_pole_rate=-5.0)
    with pytest.raises(ConfigError, match="expert.observer_pole_rate"):
        discrete_poles(-5.0, 0.1, 8)
    with pytest.raises(ConfigError, match="unit circle"):
        observer_gain(MODEL.A, np.eye(8), np.full(8, 1.2))
    with pytest.raises(ConfigError, match="expert.r_diag"):
        ExpertConfig(r_diag=(1.0, 0.0, 1.0))
    with pytest.raises(ConfigError, match="expert.q_diag"):
        ExpertConfig(q_diag=(1.0,) * 7)
