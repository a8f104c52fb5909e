"""Expert timing: the condensed DAQP QP against the CVXPY + Clarabel reference, in one process.

A closed loop of ``n_steps`` control steps of the expert on the nonlinear flight environment
(domain ``noise``; on a failure the next seed starts a new episode) along the figure-eight. At
every step the expert acts (observer + hot-started DAQP solve + ancillary law, timed inside
``act``); the CVXPY reference then solves the SAME instance (the expert's x_hat and the step's
reference window) and the two first nominal inputs are compared. LQR on the reference is timed
on the same estimate. Afterwards the recorded instances are replayed back to back through the
hot-started DAQP workspace, without the simulator and CVXPY between solves, which shows the
solver's own cost with warm caches (``fast_replay_ms_*``); the in-loop ``fast_ms_*`` include the
cache misses caused by everything else the loop does.

Keys: ``fast_ms_median``/``fast_ms_p99`` (DAQP update + solve), ``reference_ms_median``/``_p99``
(CVXPY ``problem.solve`` with Clarabel), ``speedup`` (reference median / fast median),
``max_abs_du0`` (max over steps of |u_bar0_fast - u_bar0_ref|_inf), ``max_abs_dx0`` (same for
x_bar0), ``fast_replay_ms_median``/``_p99``, ``expert_action_ms_median``/``_p99`` (whole
``act``), ``lqr_ms_median``,
``fallbacks``, ``reference_failures``, ``episodes``, ``steps``.
"""

from __future__ import annotations

import time

import numpy as np

from tubeaug.agent import Observation
from tubeaug.control.reference_qp import ReferenceRTMPC
from tubeaug.envs.task import build_task
from tubeaug.sim.flight import FlightEnv


def _ms(x: list[float] | np.ndarray) -> tuple[float, float]:
    a = 1e3 * np.asarray(x, dtype=float)
    return float(np.median(a)), float(np.percentile(a, 99))


def run(n_steps: int = 300, seed: int = 0) -> dict:
    """Run the benchmark; returns a flat dict of numbers (see the module docstring)."""
    task = build_task()
    expert = task.new_expert()
    d, horizon = expert.design, task.horizon
    ref = ReferenceRTMPC(d.model.A, d.model.B, d.Q, d.R, d.P, horizon, d.X_bar, d.U_bar, d.X_N,
                         d.tube.z)
    env = FlightEnv(task.flight)
    windows = task.windows
    fast, act, refs, lqr, du0, dx0 = [], [], [], [], [], []
    instances: list[tuple[np.ndarray, int]] = []
    ref_fail = fallbacks = episodes = 0
    done_steps = 0
    while done_steps < n_steps:
        st = env.reset([seed + episodes], windows[0, 0])
        episodes += 1
        for t in range(task.episode_steps):
            if done_steps >= n_steps or st.done[0]:
                break
            obs = Observation(t_index=t, o=st.o[0], reference=windows[t])
            if t == 0:
                expert.reset(obs)
            u = expert.act(obs)
            x_hat = expert.x_hat
            instances.append((x_hat, t))
            t0 = time.perf_counter()
            expert.lqr_action(x_hat, windows[t])
            lqr.append(time.perf_counter() - t0)
            sol = ref.solve(x_hat, windows[t])
            rec_fast = expert.last_step()
            if rec_fast["fallback"]:
                fallbacks += 1
            elif sol.status == "optimal":
                fast.append(rec_fast["solve_time_s"])
                refs.append(sol.solve_time_s)
                du0.append(float(np.abs(rec_fast["u_bar0"] - sol.u_bar[0]).max()))
                dx0.append(float(np.abs(rec_fast["x_bar0"] - sol.x_bar[0]).max()))
            else:
                ref_fail += 1
            act.append(rec_fast["action_time_s"])
            st = env.step(u[None])
            done_steps += 1
    expert.qp.reset_working_set()
    replay = [expert.qp.solve(x_hat, windows[t]).solve_time_s for x_hat, t in instances]
    fast_med, fast_p99 = _ms(fast)
    ref_med, ref_p99 = _ms(refs)
    act_med, act_p99 = _ms(act)
    return {
        "fast_ms_median": fast_med,
        "fast_ms_p99": fast_p99,
        "reference_ms_median": ref_med,
        "reference_ms_p99": ref_p99,
        "speedup": ref_med / fast_med,
        "fast_replay_ms_median": _ms(replay)[0],
        "fast_replay_ms_p99": _ms(replay)[1],
        "max_abs_du0": max(du0) if du0 else float("nan"),
        "max_abs_dx0": max(dx0) if dx0 else float("nan"),
        "expert_action_ms_median": act_med,
        "expert_action_ms_p99": act_p99,
        "lqr_ms_median": _ms(lqr)[0],
        "fallbacks": fallbacks,
        "reference_failures": ref_fail,
        "episodes": episodes,
        "steps": done_steps,
    }
