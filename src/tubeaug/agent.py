"""The agent contract: one observation type and one ``act(obs)`` for every controller.

Every controller of the project — the RTMPC expert (:mod:`tubeaug.control.expert`), the learned
policies and DAgger's labelling agent (:mod:`tubeaug.learning.deployment.agents`) — is an
:class:`Agent` that receives one :class:`Observation` per control step::

    agent.reset(obs0)
    u = agent.act(obs)          # (3,) [roll_cmd, pitch_cmd, thrust_cmd]

The loop that flies agents (:func:`tubeaug.sim.loop.rollout`) and the agents themselves both
import this module; it imports nothing above :mod:`tubeaug.dynamics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from tubeaug.dynamics.state import OTHER_INDEX


@dataclass(frozen=True)
class Observation:
    """What an agent receives at control step ``t_index`` (world frame, SI units, rad).

    Attributes:
        t_index: control step since reset.
        o: the noisy measurement (8,) [p, v, roll, pitch] o = x + n. The expert uses all of it; a
            visuomotor policy must use only :attr:`other` and :attr:`image` (it never sees its
            position).
        reference: the reference window X_des_t (N+1, 8), x_des(t Ts + i Ts), i = 0..N.
        image: the camera image (1, H, W) uint8 rendered at the TRUE pose, or None when the
            loop renders no images.
        state: the true linear state (8,); for labels and logs only, never an agent's input.
    """

    t_index: int
    o: np.ndarray
    reference: np.ndarray
    image: np.ndarray | None = None
    state: np.ndarray | None = None

    @property
    def other(self) -> np.ndarray:
        """o_other = S C x + n: noisy velocity and tilt (5,) [m/s, rad]."""
        return self.o[OTHER_INDEX]


@runtime_checkable
class Agent(Protocol):
    """A controller at the control period: ``reset(obs0)``, then ``act(obs) -> u`` per step."""

    def reset(self, obs: Observation) -> None:
        """Start an episode from its first observation."""
        ...

    def act(self, obs: Observation) -> np.ndarray:
        """The command u (3,) [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2)]."""
        ...
