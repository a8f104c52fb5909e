"""The stage cost of the tracking task, with the expert's weights (paper Sec. V-D).

J = sum_t ||x_t - x_des_t||_Q^2 + ||u_t||_R^2 over an episode: the MPC's own objective, the
Gymnasium environment's reward (minus one step of it) and the basis of the expert gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tubeaug.control.config import ExpertConfig


@dataclass(frozen=True, eq=False)
class StageCost:
    """Diagonal weights of the stage cost.

    Attributes:
        q: (8,) state weights [1/m^2, s^2/m^2, 1/rad^2].
        r: (3,) input weights [1/rad^2, s^4/m^2].
    """

    q: np.ndarray
    r: np.ndarray

    @classmethod
    def of(cls, expert: ExpertConfig) -> StageCost:
        """The expert's Q and R."""
        return cls(np.asarray(expert.q_diag, dtype=float), np.asarray(expert.r_diag, dtype=float))

    def __call__(self, x: np.ndarray, x_des: np.ndarray, u: np.ndarray) -> float:
        """sum_t ||x_t - x_des_t||_Q^2 + ||u_t||_R^2 for x, x_des (T, 8) and u (T, 3)."""
        e = np.asarray(x) - np.asarray(x_des)
        return float(np.sum(e * e * self.q) + np.sum(np.asarray(u) ** 2 * self.r))
