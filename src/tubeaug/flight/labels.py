"""Labels for a logged flight without a plan: the expert replayed offline on the estimates.

At every control step t the expert (the task's, designed once for the task's vehicle) receives
the logged estimate as its measurement o_t and the task's reference window, runs its own
observer and its QP exactly as in flight, and its command is applied to its observer's
prediction: the labels (u, x_hat, x_bar, u_bar) are the expert's, not the logged commands,
whoever flew (any controller near the reference).

A demonstration leaves the tube's domain at the first step where the expert's QP has no
feasible solution (the estimate too far from any nominal state that stays in the tightened
set X_bar with the error inside the tube) or where the estimate leaves the constraint box X;
its augmentation would sample a tube that does not exist there, so it is refused, naming the
step and the reason.
"""

from __future__ import annotations

import numpy as np

from tubeaug.agent import Observation
from tubeaug.dynamics.state import STATE_NAMES
from tubeaug.envs.task import Task
from tubeaug.errors import ConfigError
from tubeaug.learning.data.records import Demonstration


def expert_labels(task: Task, o: np.ndarray, images: np.ndarray | None, seed: int = 0,
                  domain: str = "flight", field: str = "flight") -> Demonstration:
    """The demonstration of estimates ``o`` (T, 8) (project frames) labelled by the expert.

    Args:
        task: the task (reference windows, expert design).
        o: (T, 8) the logged estimates at the control steps.
        images: (T, 1, H, W) uint8 the policy's view at each step, or None.
        seed: the record's seed; domain: its domain label.
        field: what refusals name (the log).

    Raises:
        ConfigError: the flight leaves X or the tube's domain (naming the step).
    """
    o = np.asarray(o, dtype=float)
    n = len(o)
    lo, hi = task.design.X.lower, task.design.X.upper
    out = np.flatnonzero(np.any((o < lo) | (o > hi), axis=1))
    if out.size:
        t = int(out[0])
        axis = int(np.flatnonzero((o[t] < lo) | (o[t] > hi))[0])
        raise ConfigError(field, f"the estimate leaves the constraint box X at control step "
                          f"{t} (t = {t * task.flight.dt:.1f} s): {STATE_NAMES[axis]} = "
                          f"{o[t, axis]:.3f} outside [{lo[axis]:.3f}, {hi[axis]:.3f}]")
    expert = task.new_expert()
    for t in range(n):
        obs = Observation(t_index=t, o=o[t].copy(), reference=task.windows[t])
        if t == 0:
            expert.reset(obs)
        expert.act(obs)
        if expert.n_fallbacks:
            raise ConfigError(field, f"the demonstration leaves the tube's domain at control "
                              f"step {t} (t = {t * task.flight.dt:.1f} s): the expert's QP has "
                              "no feasible plan from this estimate (no nominal trajectory in the "
                              "tightened constraints keeps it inside the tube); only a flight "
                              "inside the tube's domain can be augmented")
    rec = expert.record()
    return Demonstration(other=o[:, 3:8], reference=task.windows[:n], u=rec.u, x_hat=rec.x_hat,
                         x_bar=rec.x_bar0, u_bar=rec.u_bar0, x=o,
                         timing_ms=1e3 * rec.action_time_s, seed=seed, domain=domain,
                         image=images)
