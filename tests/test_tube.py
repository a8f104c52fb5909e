"""Tube: boxes, exact support functions, Monte Carlo, the error system vs the real loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import PLANT, act, expert_of
from hypothesis import given, settings
from hypothesis import strategies as st

from tubeaug.control.config import ExpertConfig
from tubeaug.control.design import compute_tube, design_expert
from tubeaug.control.sets import Box, UncertaintySets, tighten
from tubeaug.control.tube import (
    ErrorSystem,
    _tube_directions,
    error_system,
    sample_uncertainty,
    simulate_errors,
    support_function,
    tube_monte_carlo,
)
from tubeaug.errors import ConfigError

FORMS = ["filter", "predictor"]


@pytest.fixture(scope="module", params=FORMS)
def design(request: pytest.FixtureRequest):
    cfg = ExpertConfig(observer_form=request.param, mc_trajectories=400, mc_steps=120)
    d = design_expert(cfg, PLANT)
    return cfg, d, compute_tube(cfg, d.errors, d.K, "support")


def test_box_operations() -> None:
    x = Box(np.array([-1.0, 0.0]), np.array([2.0, 1.0]))
    z = Box.symmetric([0.5, 0.25])
    xt = x.pontryagin(z)
    assert np.allclose(xt.lower, [-0.5, 0.25]) and np.allclose(xt.upper, [1.5, 0.75])
    back = xt.minkowski(z)
    assert np.allclose(back.lower, x.lower) and np.allclose(back.upper, x.upper)
    pts = xt.sample(np.random.default_rng(0), 200)[:, None, :] + z.sample(
        np.random.default_rng(1), 50)[None]
    assert x.contains(pts).all()
    assert Box(np.array([0.0]), np.array([1.0])).pontryagin(Box.symmetric([0.6])).is_empty()


def test_support_function_analytic_scalar_case() -> None:
    """xi+ = diag(a) xi + d, |d_i| <= r_i: h_S(e_i) = r_i / (1 - |a_i|)."""
    a = np.array([0.9, -0.5])
    sys = ErrorSystem(a_xi=np.diag(a), g=np.eye(2), eps_max=np.array([0.3, 2.0]))
    h = support_function(sys, np.eye(2), tol=1e-10)
    exact = sys.eps_max / (1 - np.abs(a))
    assert np.all(h >= exact - 1e-12) and np.all(h <= exact + 1e-9)


def test_support_box_contains_monte_carlo_box(design) -> None:
    cfg, d, sup = design
    mc = d.tube  # the default method is monte_carlo
    assert mc.method == "monte_carlo" and sup.method == "support"
    assert np.all(mc.z.upper <= sup.z.upper + 1e-12)
    assert np.all(mc.ks.upper <= sup.ks.upper + 1e-12)
    # and with persistent (held) samples too
    held = tube_monte_carlo(d.errors, d.K, 200, 120, seed=3, max_hold=60)
    assert np.all(held.z.upper <= sup.z.upper + 1e-12)


def test_monte_carlo_box_contains_its_own_samples(design) -> None:
    cfg, d, _ = design
    rng = np.random.default_rng(cfg.mc_seed)
    eps = sample_uncertainty(d.errors.eps_max, rng, 250, cfg.mc_steps, cfg.mc_vertex_fraction)
    proj = simulate_errors(d.errors, eps) @ _tube_directions(8, d.K)
    assert d.tube.z.contains(proj[..., :8], tol=1e-12).all()
    assert d.tube.ks.contains(proj[..., 8:], tol=1e-12).all()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), vertex_fraction=st.floats(0.0, 1.0),
       max_hold=st.integers(1, 80), form=st.sampled_from(FORMS))
def test_errors_from_zero_never_leave_support_tube(seed: int, vertex_fraction: float,
                                                   max_hold: int, form: str) -> None:
    d = _support_designs()[form]
    sup = _support_designs()[form + "_tube"]
    eps = sample_uncertainty(d.errors.eps_max, np.random.default_rng(seed), 20, 100,
                             vertex_fraction, max_hold)
    proj = simulate_errors(d.errors, eps) @ _tube_directions(8, d.K)
    assert sup.z.contains(proj[..., :8]).all()
    assert sup.ks.contains(proj[..., 8:]).all()


_CACHE: dict = {}


def _support_designs() -> dict:
    if not _CACHE:
        for form in FORMS:
            cfg = ExpertConfig(observer_form=form, mc_trajectories=10, mc_steps=10)
            d = design_expert(cfg, PLANT)
            _CACHE[form] = d
            _CACHE[form + "_tube"] = compute_tube(cfg, d.errors, d.K, "support")
    return _CACHE


@pytest.mark.parametrize("form", FORMS)
def test_error_system_matches_the_real_loop(form: str) -> None:
    """Simulate plant + the expert's observer + ancillary control around a nominal plan and
    compare xi = [x - x_hat; x_hat - x_bar] with the error system driven by the same f, v."""
    ex = expert_of(observer_form=form, mc_trajectories=10, mc_steps=10)
    d = ex.design
    a, b, bw, k, gain = d.model.A, d.model.B, d.model.Bw, d.K, d.L
    rng = np.random.default_rng(7)
    steps = 40
    f = rng.uniform(-1, 1, (steps, 3)) * d.sets.f_max
    v = rng.uniform(-1, 1, (steps + 1, 8)) * d.sets.v_max
    x = np.array([0.3, -0.2, 1.5, 0.1, 0.0, 0.0, 0.02, -0.01])
    x_bar, u_bar = x.copy(), np.array([0.01, -0.02, 0.1])
    # start at xi = 0: estimate and plan equal the true state
    x_hat = x.copy()
    xi = [np.zeros(16)]
    eps = []
    for t in range(steps):
        u = u_bar + k @ (x_hat - x_bar)
        x_new = a @ x + b @ u + bw @ f[t]
        if form == "filter":  # predict with u, correct with o_{t+1}
            o = x_new + v[t + 1]
            pred = a @ x_hat + b @ u
            x_hat = pred + gain @ (o - pred)
            eps.append(np.concatenate([f[t], v[t + 1]]))
        else:  # paper: x_hat+ = A x_hat + B u + L (o_t - x_hat)
            o = x + v[t]
            x_hat = a @ x_hat + b @ u + gain @ (o - x_hat)
            eps.append(np.concatenate([f[t], v[t]]))
        x = x_new
        x_bar = a @ x_bar + b @ u_bar
        xi.append(np.concatenate([x - x_hat, x_hat - x_bar]))
    sim = simulate_errors(d.errors, np.array(eps)[None])[0]
    assert np.allclose(sim, np.array(xi), atol=1e-9)


def test_expert_observer_matches_documented_recursion() -> None:
    for form in FORMS:
        ex = expert_of(observer_form=form, mc_trajectories=10, mc_steps=10)
        a, b, gain = ex.design.model.A, ex.design.model.B, ex.design.L
        win = np.tile(np.array([0.0, 0, 1.5, 0, 0, 0, 0, 0]), (31, 1))
        o0 = win[0] + 0.05
        o1 = win[0] - 0.03
        u0 = act(ex, o0, 0, win)
        act(ex, o1, 1, win)
        x_hat1 = ex.record().x_hat[1]
        if form == "filter":
            pred = a @ o0 + b @ u0
            expected = pred + gain @ (o1 - pred)
        else:
            expected = a @ o0 + b @ u0 + gain @ (o0 - o0)
        assert np.allclose(x_hat1, expected, atol=1e-12)


def test_error_system_block_structure() -> None:
    d = _support_designs()["predictor"]
    a, b, k, gain = d.model.A, d.model.B, d.K, d.L
    es = error_system(a, b, np.eye(8), k, gain, d.sets, "predictor")
    assert np.allclose(es.a_xi[:8, :8], a - gain) and np.allclose(es.a_xi[:8, 8:], 0)
    assert np.allclose(es.a_xi[8:, :8], gain) and np.allclose(es.a_xi[8:, 8:], a + b @ k)
    d_mat = np.block([[np.eye(8), -gain], [np.zeros((8, 8)), gain]])
    lift = np.zeros((16, 11))
    lift[:8, :3] = d.sets.w_map
    lift[8:, 3:] = np.eye(8)
    assert np.allclose(es.g, d_mat @ lift)


def test_tightening_that_empties_a_constraint_names_axis_and_excess() -> None:
    cfg = ExpertConfig(mc_trajectories=50, mc_steps=50)
    low_ceiling = dataclasses.replace(PLANT, state_upper=(4.75, 2.75, 0.9, 4.5, 4.5, 4.5, 0.6,
                                                          0.6))
    with pytest.raises(ConfigError, match=r"flight.constraints.*on z.*exceeds it by"):
        design_expert(cfg, low_ceiling)
    narrow = dataclasses.replace(PLANT, input_lower=(-0.2, -0.2, -6.0),
                                 input_upper=(0.2, 0.2, 9.0))
    with pytest.raises(ConfigError, match=r"flight.inputs.*roll_cmd"):
        design_expert(cfg, narrow)
    tube = Box.symmetric([0.6])
    with pytest.raises(ConfigError, match="by 0.2"):
        tighten(Box(np.array([0.0]), np.array([1.0])), tube, ["q"], "f")


def test_uncertainty_set_is_the_paper_force_box() -> None:
    d = _support_designs()["filter"]
    sets: UncertaintySets = d.sets
    assert np.allclose(sets.f_max, 0.25 * 1.3 * 9.81)
    assert np.allclose(sets.v_max, [0.2, 0.2, 0.4, 0.2, 0.2, 0.2, 0.05, 0.05])
    assert np.allclose(sets.w_map, d.model.Bw)
