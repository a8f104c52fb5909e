"""Simulator throughput: our batched multirotor against RotorPy, in one process.

Measured:

- closed loop (attitude controller at 100 Hz + RK4 physics at 200 Hz), one vehicle: the median
  wall time of one 0.1 s control step -> ``sim_steps_per_s_1`` and ``sim_realtime_factor_1``;
- the same for a batch -> ``sim_vehicle_steps_per_s_<batch>`` (vehicle control steps per second);
- the full environment step for the batch (physics + constraint checks at every physics step +
  measurements) -> ``env_vehicle_steps_per_s_<batch>``;
- open loop, one vehicle, a recorded thrust/moment sequence (one value per 5 ms physics step),
  timed step by step in alternation: ours (``integrate_wrench``) and RotorPy's ``Multirotor``
  (``cmd_ctbm``, its default RK45 integrator called once per physics step, same mass, inertia
  and quadratic drag, rotor aerodynamics off, rotor speeds preset so its motor model does not
  lag; RotorPy has no linear drag term, which changes nothing in the work done). Same sequence, same
  simulated duration -> ``rotorpy_steps_per_s`` and ``sim_speedup_vs_rotorpy`` (open loop,
  like for like); ``sim_closed_loop_speedup_vs_rotorpy`` compares our closed loop, which does
  more work, with RotorPy's open loop.

Times are medians over the control steps (p99 also reported); the whole run takes a few seconds
to a minute (RotorPy dominates).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import Quadrotor
from tubeaug.dynamics.state import linear_to_full
from tubeaug.sim.flight import FlightConfig, FlightEnv

CONTROL_DT = 0.1


def _commands(n_steps: int, batch: int) -> np.ndarray:
    """A deterministic, smooth command sequence (n_steps, batch, 3) near hover."""
    t = np.arange(n_steps)[:, None] * CONTROL_DT + 0.37 * np.arange(batch)[None, :]
    return np.stack([0.08 * np.sin(0.9 * t), 0.08 * np.cos(0.7 * t), 0.5 * np.sin(1.3 * t)],
                    axis=-1)


def _start(batch: int) -> np.ndarray:
    x = np.zeros((batch, 8))
    x[:, 2] = 1.5
    return linear_to_full(x)


def _record_wrench(quad: Quadrotor, n_steps: int, n_phys: int) -> tuple[np.ndarray, np.ndarray]:
    """Thrust (n,) and moments (n, 3) per physics step of the one-vehicle closed loop."""
    u = _commands(n_steps, 1)
    s = _start(1)
    n_ctrl = quad.substeps_per_control
    thrust, moment = [], []
    for k in range(n_steps):
        for _ in range(n_phys // n_ctrl):
            t, m = quad.attitude_wrench(s, u[k])
            thrust += [t[0]] * n_ctrl
            moment += [m[0]] * n_ctrl
            s, _ = quad.integrate(s, u[k], None, n_ctrl)
    return np.asarray(thrust), np.asarray(moment)


def _rotorpy_params(vehicle: VehicleParams) -> dict:
    arm, c = 0.2, np.sqrt(0.5)
    return {
        "mass": vehicle.mass, "Ixx": vehicle.inertia[0], "Iyy": vehicle.inertia[1],
        "Izz": vehicle.inertia[2], "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0, "num_rotors": 4,
        "rotor_radius": 0.1,
        "rotor_pos": {"r1": arm * np.array([c, c, 0.0]), "r2": arm * np.array([c, -c, 0.0]),
                      "r3": arm * np.array([-c, -c, 0.0]), "r4": arm * np.array([-c, c, 0.0])},
        "rotor_directions": np.array([1, -1, 1, -1]), "rI": np.zeros(3),
        "c_Dx": vehicle.drag_quadratic, "c_Dy": vehicle.drag_quadratic,
        "c_Dz": vehicle.drag_quadratic, "k_eta": 1e-5, "k_m": 2e-7, "k_d": 0.0, "k_z": 0.0,
        "k_h": 0.0, "k_flap": 0.0, "tau_m": 0.005, "rotor_speed_min": 0.0,
        "rotor_speed_max": 1e5, "motor_noise_std": 0.0,
    }


class _RotorPyReplay:
    """RotorPy's Multirotor replaying a thrust/moment sequence, one control step per call."""

    def __init__(self, vehicle: VehicleParams, s0: np.ndarray, physics_dt: float) -> None:
        from rotorpy.vehicles.multirotor import Multirotor

        self.model = Multirotor(_rotorpy_params(vehicle), control_abstraction="cmd_ctbm",
                                aero=True)
        self.state = {"x": s0[0:3].copy(), "v": s0[3:6].copy(), "q": np.r_[s0[7:10], s0[6]],
                      "w": s0[10:13].copy(), "wind": np.zeros(3), "rotor_speeds": np.zeros(4)}
        self.dt = physics_dt

    def step(self, thrust: np.ndarray, moment: np.ndarray) -> None:
        for t, m in zip(thrust, moment, strict=True):
            control = {"cmd_thrust": t, "cmd_moment": m}
            self.state["rotor_speeds"] = self.model.get_cmd_motor_speeds(self.state, control)
            self.state = self.model.step(self.state, control, self.dt)


def _timed(fn: Callable[..., object]) -> float:
    """Seconds one call ``fn()`` takes (``...``: a lambda binding a loop variable by default)."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def run(n_steps: int = 300, batch: int = 64, rotorpy: bool = True) -> dict:
    """Run the benchmark; returns a flat dict of numbers (see the module docstring).

    All candidates advance one control step in turn inside one loop, so that each sees the same
    machine load and the ratios stay meaningful on a shared machine.
    """
    cfg = FlightConfig()
    quad = Quadrotor(cfg.vehicle, cfg.attitude, physics_dt=cfg.physics_dt,
                     control_dt=cfg.attitude_dt)
    n_phys = cfg.physics_steps_per_control
    if rotorpy:
        try:
            import rotorpy as _rotorpy  # noqa: F401
        except ImportError:
            rotorpy = False
    thrust, moment = _record_wrench(quad, n_steps, n_phys)
    u1, ub = _commands(n_steps, 1), _commands(n_steps, batch)
    s1, sb, s_open = _start(1), _start(batch), _start(1)
    env = FlightEnv(cfg)
    hover = np.array([0.0, 0.0, 1.5, 0, 0, 0, 0, 0])
    env.reset(range(batch), hover)
    replay = _RotorPyReplay(cfg.vehicle, _start(1)[0], cfg.physics_dt) if rotorpy else None
    times = np.full((5, n_steps), np.nan)
    for _ in range(3):  # warm-up
        quad.integrate(s1, u1[0], None, n_phys)
    for k in range(n_steps):
        sl = slice(k * n_phys, (k + 1) * n_phys)
        t0 = time.perf_counter()
        s1, _ = quad.integrate(s1, u1[k], None, n_phys)
        t1 = time.perf_counter()
        sb, _ = quad.integrate(sb, ub[k], None, n_phys)
        t2 = time.perf_counter()
        if env.state.step == cfg.episode_steps:
            env.reset(range(batch), hover)
        t3 = time.perf_counter()
        env.step(ub[k])
        t4 = time.perf_counter()
        s_open, _ = quad.integrate_wrench(s_open, thrust[None, sl], moment[None, sl])
        t5 = time.perf_counter()
        times[:4, k] = t1 - t0, t2 - t1, t4 - t3, t5 - t4
        if replay is not None:
            times[4, k] = _timed(lambda sl=sl: replay.step(thrust[sl], moment[sl]))
    med1, med_b, med_env, med_open = (float(np.median(t)) for t in times[:4])
    out: dict = {
        "n_steps": n_steps,
        "batch": batch,
        "sim_step_ms_median_1": med1 * 1e3,
        "sim_step_ms_p99_1": float(np.percentile(times[0], 99)) * 1e3,
        "sim_steps_per_s_1": 1.0 / med1,
        "sim_realtime_factor_1": cfg.dt / med1,
        f"sim_step_ms_median_{batch}": med_b * 1e3,
        f"sim_vehicle_steps_per_s_{batch}": batch / med_b,
        f"sim_realtime_factor_{batch}": batch * cfg.dt / med_b,
        f"env_step_ms_median_{batch}": med_env * 1e3,
        f"env_vehicle_steps_per_s_{batch}": batch / med_env,
        "sim_open_loop_steps_per_s_1": 1.0 / med_open,
    }
    if replay is not None:
        rp = float(np.median(times[4]))
        out["rotorpy_steps_per_s"] = 1.0 / rp
        out["rotorpy_step_ms_median"] = rp * 1e3
        out["sim_speedup_vs_rotorpy"] = rp / med_open
        out["sim_closed_loop_speedup_vs_rotorpy"] = rp / med1
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
