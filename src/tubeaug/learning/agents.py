"""Learned policies behind the rollout contract (``reset(obs)``, ``act(obs) -> u``).

- :class:`VisuomotorAgent`: the image policy; it sees the camera image, the noisy velocity and
  tilt and the reference window, never its position.
- :class:`StateAgent`: the SA policy (the authors' earlier method), fed by the expert's own
  Luenberger observer running on the noisy measurement with the applied commands, as the paper
  assumes the policy's estimation dynamics match the observer's.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from tubeaug.control.design import ExpertDesign
from tubeaug.dynamics.state import NX
from tubeaug.eval.rollout import Agent, Observation
from tubeaug.learning.inference import PolicyObs


class _Acts(Protocol):
    def act(self, obs: PolicyObs) -> np.ndarray: ...


class VisuomotorAgent(Agent):
    """A visuomotor policy (:class:`~tubeaug.learning.inference.TorchPolicy` or
    :class:`~tubeaug.learning.inference.OnnxPolicy`) flying from images."""

    def __init__(self, policy: _Acts) -> None:
        self.policy = policy

    def reset(self, obs: Observation) -> None:
        return None

    def act(self, obs: Observation) -> np.ndarray:
        return self.policy.act(PolicyObs(other=obs.other, reference=obs.reference,
                                         image=obs.image))


class StateAgent(Agent):
    """A state-input policy behind the expert's observer (same gain, same recursion)."""

    def __init__(self, policy: _Acts, design: ExpertDesign, observer_form: str = "filter") -> None:
        self.policy = policy
        a, b, c, gain = design.model.A, design.model.B, design.C, design.L
        if observer_form == "filter":
            imc = np.eye(NX) - gain @ c
            self._e = np.hstack([imc @ a, imc @ b, gain])
        else:
            self._e = np.hstack([a - gain @ c, b, gain])
        self._form = observer_form
        self._c_inv = np.linalg.inv(c)

    def reset(self, obs: Observation) -> None:
        self.x_hat = self._c_inv @ obs.o
        self._o_prev = obs.o.copy()
        self._u_prev = np.zeros(3)
        self._first = True

    def act(self, obs: Observation) -> np.ndarray:
        if not self._first:
            o = obs.o if self._form == "filter" else self._o_prev
            self.x_hat = self._e @ np.concatenate([self.x_hat, self._u_prev, o])
        self._first = False
        u = self.policy.act(PolicyObs(other=obs.other, reference=obs.reference,
                                      state=self.x_hat))
        self._u_prev = u
        self._o_prev = obs.o.copy()
        return u
