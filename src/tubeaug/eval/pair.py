"""A policy's episode beside the expert's on the same seed: the data of the paper's Fig. 6.

Written by the evaluation of a round from the episodes it just flew (the first noise+wind
evaluation episode), read by the main job's plots and the sweep report, never re-flown.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tubeaug.errors import ConfigError, one_line
from tubeaug.eval.plots import plot_trajectory
from tubeaug.io import atomic_path
from tubeaug.sim.loop import EpisodeResult

_ARRAYS = ("x", "x_des", "u", "wind", "expert_x", "expert_x_des", "expert_wind", "lower",
           "upper")


@dataclass(frozen=True, eq=False)
class EpisodePair:
    """Attributes: episode ``seed``; control period ``dt`` [s]; outcome names; the policy's and
    the expert's true states (T+1, 8), references (T+1, 8), commands (T, 3) and wind (T, 3) [N];
    the position constraint box ``lower``/``upper`` (8,)."""

    seed: int
    dt: float
    outcome: str
    x: np.ndarray
    x_des: np.ndarray
    u: np.ndarray
    wind: np.ndarray
    expert_outcome: str
    expert_x: np.ndarray
    expert_x_des: np.ndarray
    expert_wind: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, policy: EpisodeResult, expert: EpisodeResult, dt: float, lower: np.ndarray,
           upper: np.ndarray) -> EpisodePair:
        return cls(policy.seed, dt, policy.outcome.name, policy.x, policy.x_des, policy.u,
                   policy.wind, expert.outcome.name, expert.x, expert.x_des, expert.wind,
                   np.asarray(lower), np.asarray(upper))

    def save(self, path: Path) -> Path:
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, seed=self.seed, dt=self.dt, outcome=self.outcome,
                     expert_outcome=self.expert_outcome,
                     **{k: getattr(self, k) for k in _ARRAYS})
        return Path(path)

    @classmethod
    def load(cls, path: Path) -> EpisodePair:
        try:
            with np.load(path) as d:
                return cls(int(d["seed"]), float(d["dt"]), str(d["outcome"]),
                           expert_outcome=str(d["expert_outcome"]),
                           **{k: d[k] for k in _ARRAYS})
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise ConfigError(str(path), f"is not an episode-pair file ({one_line(err)})"
                              ) from err

    def plot(self, stem: Path, who: str, formats: tuple[str, ...] = ("png", "svg")) -> None:
        """``stem``.png/svg (the policy) and ``stem``_expert.png/svg (the expert)."""
        plot_trajectory(self.x, self.x_des, self.dt, self.lower, self.upper, wind=self.wind,
                        title=f"{who} policy, noise+wind episode {self.seed}: {self.outcome}",
                        path=stem, formats=formats)
        plot_trajectory(self.expert_x, self.expert_x_des, self.dt, self.lower, self.upper,
                        wind=self.expert_wind, title=f"expert, same episode {self.seed}: "
                                                     f"{self.expert_outcome}",
                        path=stem.with_name(stem.name + "_expert"), formats=formats)
