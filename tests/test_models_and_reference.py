"""Facts about the state conventions, the hover linear model and the figure-eight reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tubeaug.dynamics.linear import continuous_hover_model, discrete_hover_model
from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.state import (
    euler_from_rotmat,
    full_to_linear,
    linear_to_full,
    quat_to_rotmat,
    rotmat_from_euler,
)
from tubeaug.errors import ConfigError
from tubeaug.trajectories.base import check_reference_feasible, reference_windows
from tubeaug.trajectories.lemniscate import Lemniscate


def test_euler_round_trip_and_body_z_axis() -> None:
    rng = np.random.default_rng(0)
    e = rng.uniform(-0.7, 0.7, size=(100, 3))
    r = rotmat_from_euler(e[:, 0], e[:, 1], e[:, 2])
    np.testing.assert_allclose(euler_from_rotmat(r), e, atol=1e-12)
    # yaw 0: body z = [cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)]
    phi, theta = 0.3, -0.2
    z = rotmat_from_euler(np.array(phi), np.array(theta))[:, 2]
    np.testing.assert_allclose(
        z, [np.cos(phi) * np.sin(theta), -np.sin(phi), np.cos(phi) * np.cos(theta)], atol=1e-12
    )
    assert np.allclose(quat_to_rotmat(np.array([1.0, 0, 0, 0])), np.eye(3))


def test_linear_full_round_trip() -> None:
    x = np.array([[1.0, -2.0, 1.5, 0.3, -0.2, 0.1, 0.25, -0.4]])
    np.testing.assert_allclose(full_to_linear(linear_to_full(x)), x, atol=1e-12)


def test_zoh_matches_integration_of_the_continuous_model() -> None:
    params = VehicleParams()
    tau, dt = 0.15, 0.1
    ac, bc, bwc = continuous_hover_model(params, tau)
    model = discrete_hover_model(params, tau, dt)
    x0 = np.array([0.1, -0.2, 1.5, 0.5, -0.3, 0.2, 0.05, -0.1])
    u = np.array([0.1, -0.2, 0.5])
    f = np.array([1.0, -2.0, 0.5])
    sol = solve_ivp(lambda _t, x: ac @ x + bc @ u + bwc @ f, (0, dt), x0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(model.A @ x0 + model.B @ u + model.Bw @ f, sol.y[:, -1], atol=1e-9)


def test_linear_model_signs() -> None:
    model = discrete_hover_model(VehicleParams(), 0.15, 0.1)
    # positive pitch command accelerates towards +x, positive roll towards -y, thrust up
    assert model.B[3, 1] > 0 and model.B[4, 0] < 0 and model.B[5, 2] > 0
    # the tilt is a stable first-order lag with pole exp(-dt / tau)
    assert model.A[6, 6] == pytest.approx(np.exp(-0.1 / 0.15))


def test_lemniscate_peak_speed_hover_start_and_flatness() -> None:
    traj = Lemniscate()
    assert traj.omega == pytest.approx(0.6187, abs=1e-4)
    t = np.arange(0, 60.0, 0.001)
    x = traj.states(t)
    speed = np.linalg.norm(x[:, 3:6], axis=1)
    assert speed.max() == pytest.approx(3.5, abs=1e-6)
    # starts at rest at hover
    np.testing.assert_allclose(x[0], [0, 0, 1.5, 0, 0, 0, 0, 0], atol=1e-12)
    # velocity is the derivative of position (finite differences)
    dp = np.gradient(x[:, 0:3], t, axis=0)
    np.testing.assert_allclose(dp[1:-1], x[1:-1, 3:6], atol=2e-4)
    # tilt = acceleration / g (flatness of the linear model)
    acc = np.gradient(x[:, 3:6], t, axis=0)
    np.testing.assert_allclose(x[2:-2, 7], acc[2:-2, 0] / 9.81, atol=2e-4)
    np.testing.assert_allclose(x[2:-2, 6], -acc[2:-2, 1] / 9.81, atol=2e-4)
    # stays inside the figure-eight's extent
    assert np.abs(x[:, 0]).max() <= 4.0 + 1e-9 and np.abs(x[:, 1]).max() <= 2.0 + 1e-9


def test_reference_windows_and_feasibility_check() -> None:
    traj = Lemniscate()
    w = reference_windows(traj, 0.1, 30, 300)
    assert w.shape == (300, 31, 8)
    np.testing.assert_allclose(w[5, 3], traj.states(np.array(0.8)), atol=1e-12)
    np.testing.assert_allclose(w[4, 1:], w[5, :-1], atol=1e-12)
    lo = np.array([-4.75, -2.75, 0.5, -4.5, -4.5, -4.5, -0.6, -0.6])
    hi = np.array([4.75, 2.75, 3.0, 4.5, 4.5, 4.5, 0.6, 0.6])
    check_reference_feasible(w, lo, hi)
    with pytest.raises(ConfigError, match="on x: value -3.7"):
        check_reference_feasible(w, lo + np.array([1.0, 0, 0, 0, 0, 0, 0, 0]), hi)
    with pytest.raises(ConfigError, match="horizon"):
        reference_windows(traj, 0.1, 0, 10)


def test_bad_vehicle_and_trajectory_values() -> None:
    with pytest.raises(ConfigError, match="vehicle.mass"):
        VehicleParams(mass=-1.0)
    with pytest.raises(ConfigError, match="vehicle.inertia"):
        VehicleParams(inertia=(0.1, 0.0, 0.1))
    with pytest.raises(ConfigError, match="trajectory.peak_speed"):
        Lemniscate(peak_speed=0.0)
