"""Cross-check of the rigid body and drag against RotorPy's Multirotor (an independent simulator).

What is compared: the same thrust/moment sequence (piecewise constant over each 5 ms physics
step, 1.5 s, a moving and tilting vehicle) flown open loop by
:meth:`Quadrotor.integrate_wrench` and by RotorPy's ``Multirotor`` in its ``cmd_ctbm``
abstraction. RotorPy is configured to have our model:

- same mass and inertia, gravity 9.81 (RotorPy's constant);
- our drag law restricted to its quadratic term: RotorPy's parasitic drag -|v_b| diag(c_D) v_b
  with c_Dx = c_Dy = c_Dz = c2 equals -c2 |v| v in any frame, so our side runs with c1 = 0
  (RotorPy has no pure linear parasitic drag; the linear term is checked against its analytic
  solution in ``test_quadrotor.py``); rotor drag, induced inflow, translational lift and
  flapping (k_d, k_z, k_h, k_flap) set to zero;
- no motor lag: before every step the rotor speeds are set to the speeds RotorPy itself
  allocates for the commanded thrust/moment, so its rotor-speed ODE is at rest and the wrench is
  exactly the commanded one (the quadrotor geometry only maps wrench to rotor speeds);
- RotorPy integrates with RK45 at rtol 1e-10, atol 1e-12 (a reference solution), ours with its
  fixed 200 Hz RK4.

Agreement required over the whole 1.5 s (the vehicle travels 3 m and rotates): positions within
1e-8 m, velocities within 1e-8 m/s, quaternion and body rates within 1e-9 (measured: 9e-12 m,
2e-11 m/s, 2e-13, 2e-15 rad/s).
"""

from __future__ import annotations

import numpy as np
import pytest

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import Quadrotor

multirotor = pytest.importorskip("rotorpy.vehicles.multirotor")


def rotorpy_params(vehicle: VehicleParams) -> dict:
    """RotorPy quad_params with our mass, inertia and quadratic drag, and no rotor aero."""
    arm = 0.2
    c = np.sqrt(0.5)
    return {
        "mass": vehicle.mass,
        "Ixx": vehicle.inertia[0], "Iyy": vehicle.inertia[1], "Izz": vehicle.inertia[2],
        "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
        "num_rotors": 4,
        "rotor_radius": 0.1,
        "rotor_pos": {"r1": arm * np.array([c, c, 0.0]), "r2": arm * np.array([c, -c, 0.0]),
                      "r3": arm * np.array([-c, -c, 0.0]), "r4": arm * np.array([-c, c, 0.0])},
        "rotor_directions": np.array([1, -1, 1, -1]),
        "rI": np.zeros(3),
        "c_Dx": vehicle.drag_quadratic, "c_Dy": vehicle.drag_quadratic,
        "c_Dz": vehicle.drag_quadratic,
        "k_eta": 1e-5, "k_m": 2e-7, "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "tau_m": 0.005, "rotor_speed_min": 0.0, "rotor_speed_max": 1e5, "motor_noise_std": 0.0,
    }


def wrench_sequence(vehicle: VehicleParams, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Smooth thrust (n,) [N] and moments (n, 3) [N m], sampled at the start of each step."""
    t = np.arange(n) * dt
    thrust = vehicle.weight * (1.0 + 0.15 * np.sin(3.0 * t))
    moment = np.stack([0.004 * np.sin(5.0 * t), 0.003 * np.cos(4.0 * t) - 0.003,
                       0.0005 * np.sin(2.0 * t)], axis=1)
    return thrust, moment


def test_rigid_body_and_quadratic_drag_match_rotorpy() -> None:
    vehicle = VehicleParams(drag_linear=0.0)
    quad = Quadrotor(vehicle)
    dt = quad.physics_dt
    n = 300  # 1.5 s
    thrust, moment = wrench_sequence(vehicle, n, dt)
    p0 = np.array([0.5, -0.3, 1.5])
    v0 = np.array([2.0, -1.0, 0.5])
    q0 = np.array([np.cos(0.1), np.sin(0.1) * 0.6, np.sin(0.1) * 0.8, 0.0])  # [w, x, y, z]
    w0 = np.array([0.3, -0.2, 0.1])
    s0 = np.concatenate([p0, v0, q0, w0])[None]
    _, ours = quad.integrate_wrench(s0, thrust[None], moment[None])

    vehicle_rp = multirotor.Multirotor(
        rotorpy_params(vehicle), control_abstraction="cmd_ctbm", aero=True,
        integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})
    state = {"x": p0.copy(), "v": v0.copy(), "q": np.r_[q0[1:], q0[0]], "w": w0.copy(),
             "wind": np.zeros(3), "rotor_speeds": np.zeros(4)}
    theirs = np.empty((n, 13))
    for k in range(n):
        control = {"cmd_thrust": thrust[k], "cmd_moment": moment[k]}
        speeds = vehicle_rp.get_cmd_motor_speeds(state, control)
        assert np.all(speeds > 0)  # every rotor force positive: the wrench is realisable
        state["rotor_speeds"] = speeds
        state = vehicle_rp.step(state, control, dt)
        qr = state["q"]
        theirs[k] = np.concatenate([state["x"], state["v"], [qr[3], *qr[:3]], state["w"]])

    ours = ours[0]
    dp = np.max(np.abs(ours[:, 0:3] - theirs[:, 0:3]))
    dv = np.max(np.abs(ours[:, 3:6] - theirs[:, 3:6]))
    dq = np.max(np.abs(ours[:, 6:10] - theirs[:, 6:10]))
    dw = np.max(np.abs(ours[:, 10:13] - theirs[:, 10:13]))
    # The run moves and turns: the comparison is not trivially at rest.
    assert np.ptp(ours[:, 0]) > 1.0 and np.ptp(ours[:, 10]) > 0.1
    assert dp < 1e-8, dp
    assert dv < 1e-8, dv
    assert dq < 1e-9, dq
    assert dw < 1e-9, dw
