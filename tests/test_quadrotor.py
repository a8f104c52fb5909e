"""Facts about the batched nonlinear multirotor and its geometric attitude loop."""

from __future__ import annotations

import numpy as np
import pytest

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import AttitudeConfig, Quadrotor
from tubeaug.dynamics.state import full_to_linear, linear_to_full, quat_to_rotmat
from tubeaug.errors import ConfigError


def _hover(b: int = 1, z: float = 1.5) -> np.ndarray:
    x = np.zeros((b, 8))
    x[:, 2] = z
    return linear_to_full(x)


def _random_states(rng: np.random.Generator, b: int) -> np.ndarray:
    s = np.zeros((b, 13))
    s[:, :6] = rng.normal(size=(b, 6))
    q = rng.normal(size=(b, 4))
    s[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    s[:, 10:] = rng.normal(size=(b, 3))
    return s


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=1)


def test_derivative_matches_textbook_rigid_body() -> None:
    """ds/dt equals Newton-Euler written with rotation matrices and cross products."""
    rng = np.random.default_rng(0)
    quad = Quadrotor()
    p = quad.params
    b = 7
    s = _random_states(rng, b)
    thrust = rng.uniform(5.0, 20.0, b)
    moment = rng.normal(size=(b, 3)) * 0.1
    f_ext = rng.normal(size=(b, 3))
    got = quad.derivative(s, thrust, moment, f_ext)

    r = quat_to_rotmat(s[:, 6:10])
    v = s[:, 3:6]
    speed = np.linalg.norm(v, axis=1, keepdims=True)
    drag = -(p.drag_linear * speed + p.drag_quadratic * speed**2) * v / speed
    acc = (thrust[:, None] * r[:, :, 2] + drag + f_ext) / p.mass - np.array([0, 0, p.gravity])
    j = np.asarray(p.inertia)
    om = s[:, 10:]
    om_dot = (moment - np.cross(om, om * j)) / j
    q_dot = 0.5 * _quat_mul(s[:, 6:10], np.hstack([np.zeros((b, 1)), om]))
    want = np.hstack([v, acc, q_dot, om_dot])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_hover_is_an_equilibrium_for_10_s() -> None:
    quad = Quadrotor()
    s0 = _hover()
    s = s0
    for _ in range(100):  # 100 control periods of 0.1 s
        s, _ = quad.integrate(s, np.zeros((1, 3)), np.zeros((1, 3)), 20)
    assert np.max(np.abs(s - s0)) < 1e-9


def test_roll_step_accelerates_towards_minus_y_and_pitch_towards_plus_x() -> None:
    quad = Quadrotor()
    u = np.array([[0.2, 0.0, 0.0], [0.0, 0.2, 0.0]])
    s, _ = quad.integrate(_hover(2), u, None, 100)  # 0.5 s
    x = full_to_linear(s)
    assert x[0, 4] < -0.5 and abs(x[0, 3]) < 1e-3  # roll: vy < 0, vx ~ 0
    assert x[1, 3] > 0.5 and abs(x[1, 4]) < 1e-3  # pitch: vx > 0, vy ~ 0
    # Tilt compensation holds altitude (drag and the tilt transient leave a small residual).
    assert np.all(np.abs(x[:, 5]) < 0.02)
    # The attitude loop settles on the commanded tilt with zero steady-state error.
    s, _ = quad.integrate(s, u, None, 200)
    x = full_to_linear(s)
    np.testing.assert_allclose(x[0, 6], 0.2, atol=1e-6)
    np.testing.assert_allclose(x[1, 7], 0.2, atol=1e-6)


def test_level_flight_drag_follows_the_analytic_deceleration() -> None:
    """Level (u = 0) with vx(0) = v0: m v' = -(c1 v + c2 v^2), whose solution is
    v(t) = a v0 e^{-a t} / (a + b v0 (1 - e^{-a t})), a = c1/m, b = c2/m."""
    quad = Quadrotor()
    p = quad.params
    s0 = _hover()
    v0 = 4.0
    s0[0, 3] = v0
    _, subs = quad.integrate(s0, np.zeros((1, 3)), None, 400)  # 2 s
    t = np.arange(1, 401) * quad.physics_dt
    a, b = p.drag_linear / p.mass, p.drag_quadratic / p.mass
    v_exact = a * v0 * np.exp(-a * t) / (a + b * v0 * (1 - np.exp(-a * t)))
    np.testing.assert_allclose(subs[0, :, 3], v_exact, rtol=0, atol=1e-10)
    assert np.all(np.diff(subs[0, :, 3]) < 0)
    np.testing.assert_allclose(subs[0, :, [4, 5]], 0.0, atol=1e-12)


def test_thrust_is_tilt_compensated_and_clipped() -> None:
    quad = Quadrotor()
    p = quad.params
    x = np.zeros((4, 8))
    x[:, 2] = 1.5
    x[1, 6], x[1, 7] = 0.3, -0.2  # tilted vehicle, hover command
    s = linear_to_full(x)
    u = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 50.0], [0.0, 0.0, -50.0]])
    thrust, moment = quad.attitude_wrench(s, u)
    np.testing.assert_allclose(thrust[0], p.weight, rtol=1e-14)
    np.testing.assert_allclose(thrust[1], p.weight / (np.cos(0.3) * np.cos(0.2)), rtol=1e-12)
    np.testing.assert_allclose(thrust[2], p.thrust_max_ratio * p.weight, rtol=1e-14)
    np.testing.assert_allclose(thrust[3], p.thrust_min_ratio * p.weight, rtol=1e-14)
    np.testing.assert_allclose(moment[[0, 2, 3]], 0.0, atol=1e-15)
    # The tilted vehicle is driven back towards level: negative roll and positive pitch moment.
    assert moment[1, 0] < 0 < moment[1, 1]
    lo, hi = quad.thrust_cmd_range
    assert lo == pytest.approx((p.thrust_min_ratio - 1) * p.gravity)
    assert hi == pytest.approx((p.thrust_max_ratio - 1) * p.gravity)


def test_closed_loop_equals_open_loop_with_held_controller_wrench() -> None:
    """integrate() holds the controller output for one attitude period, exactly like
    integrate_wrench() fed with attitude_wrench() of the period's first state (to rounding: the
    moments go through M = J (M/J) and back)."""
    rng = np.random.default_rng(1)
    quad = Quadrotor()
    s = _random_states(rng, 3) * np.array([1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0.1, 0.1, 0.1])
    s[:, 6:10] /= np.linalg.norm(s[:, 6:10], axis=1, keepdims=True)
    u = rng.uniform(-0.3, 0.3, (3, 3))
    closed, _ = quad.integrate(s, u, None, quad.substeps_per_control)
    thrust, moment = quad.attitude_wrench(s, u)
    n = quad.substeps_per_control
    opened, _ = quad.integrate_wrench(s, np.repeat(thrust[:, None], n, 1),
                                      np.repeat(moment[:, None], n, 1))
    np.testing.assert_allclose(closed, opened, rtol=0, atol=1e-14)


def test_batch_is_bit_identical_to_single_vehicles() -> None:
    rng = np.random.default_rng(2)
    quad = Quadrotor()
    x = np.zeros((6, 8))
    x[:, :6] = rng.normal(size=(6, 6))
    x[:, 6:] = rng.uniform(-0.3, 0.3, (6, 2))
    s = linear_to_full(x)
    u = rng.uniform(-0.5, 0.5, (6, 3))
    f = rng.normal(size=(6, 3))
    batch, batch_subs = quad.integrate(s, u, f, 20)
    for i in range(6):
        one, one_subs = quad.integrate(s[i:i + 1], u[i:i + 1], f[i:i + 1], 20)
        np.testing.assert_array_equal(one[0], batch[i])
        np.testing.assert_array_equal(one_subs[0], batch_subs[i])


def test_large_tilt_command_converges_and_quaternion_stays_unit() -> None:
    quad = Quadrotor()
    u = np.array([[0.55, -0.5, 2.0]])
    s, subs = quad.integrate(_hover(), u, None, 400)
    np.testing.assert_allclose(full_to_linear(s)[0, 6:8], [0.55, -0.5], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(subs[0, :, 6:10], axis=1), 1.0, atol=1e-14)
    # Yaw stays at zero (R_d has zero yaw).
    r = quat_to_rotmat(s[0, 6:10])
    assert abs(np.arctan2(r[1, 0], r[0, 0])) < 1e-6


def test_external_force_accelerates_the_vehicle() -> None:
    quad = Quadrotor()
    p = quad.params
    f = np.array([[0.2 * p.weight, 0.0, 0.0]])
    _, subs = quad.integrate(_hover(), np.zeros((1, 3)), f, 2)
    # After 10 ms (drag negligible, attitude level) vx = f/m t.
    np.testing.assert_allclose(subs[0, -1, 3], 0.2 * p.gravity * 0.01, rtol=1e-3)


def test_invalid_settings_are_rejected() -> None:
    with pytest.raises(ConfigError, match="attitude_dt"):
        Quadrotor(physics_dt=0.004, control_dt=0.01)
    with pytest.raises(ConfigError, match="attitude.damping"):
        AttitudeConfig(damping=(1.0, -1.0, 1.0))
    with pytest.raises(ConfigError, match="n_physics_steps"):
        Quadrotor().integrate(_hover(), np.zeros((1, 3)), None, 3)
    with pytest.raises(ConfigError, match="vehicle.mass"):
        Quadrotor(VehicleParams(mass=-1.0))


def test_sim_bench_reports_consistent_throughput() -> None:
    from tubeaug.bench.sim import run

    out = run(n_steps=4, batch=3, rotorpy=False)
    assert out["sim_realtime_factor_1"] == pytest.approx(0.1 * out["sim_steps_per_s_1"])
    assert out["sim_vehicle_steps_per_s_3"] == pytest.approx(
        3e3 / out["sim_step_ms_median_3"])
    assert "rotorpy_steps_per_s" not in out
    assert all(isinstance(v, int | float) and v > 0 for v in out.values())
