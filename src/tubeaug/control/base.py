"""The control contract: a stateful controller with one step verb.

    ctrl.reset(o0)
    for t in range(T):
        u = ctrl.act(o, t, X_des[t])
        o = env.step(u)
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A position-level controller of the multirotor running at the control period."""

    def reset(self, o0: np.ndarray) -> None:
        """Start an episode from the first measurement o0 (8,) [p, v, roll, pitch] (noisy)."""
        ...

    def act(self, o: np.ndarray, t_index: int, x_des: np.ndarray) -> np.ndarray:
        """Command u (3,) [roll_cmd, pitch_cmd, thrust_cmd] for measurement o (8,) at step
        t_index, given the reference window x_des (N+1, 8) starting at that step."""
        ...
