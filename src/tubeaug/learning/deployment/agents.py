"""Learned policies and the labelling expert behind the agent contract (``reset(obs)``,
``act(obs) -> u``, :class:`~tubeaug.agent.Agent`).

- :class:`PolicyAgent`: a policy runner (torch or ONNX Runtime). A visuomotor policy sees the
  camera image, the noisy velocity and tilt and the reference window, never its position. The
  state-input policy of SA (the authors' earlier method) is fed by the expert's own observer
  (:class:`~tubeaug.control.observer.Observer`) running on the noisy measurement with the
  applied commands, as the paper assumes the policy's estimation matches the expert's.
- :class:`LabellingAgent`: the expert labelling every step of an episode that it flies itself
  (BC, DAgger's first round) or that a learner flies (DAgger, beta = 0).
"""

from __future__ import annotations

import numpy as np

from tubeaug.agent import Agent, Observation
from tubeaug.control.expert import RTMPCExpert
from tubeaug.control.observer import Observer
from tubeaug.errors import ConfigError, require
from tubeaug.learning.deployment.inference import PolicyRunner


class PolicyAgent:
    """A policy flying in the loop.

    Args:
        runner: batch-1 inference of the policy.
        observer: the estimator feeding a state-input policy its ``state`` input (required for
            such a policy, refused for a visuomotor one).
    """

    def __init__(self, runner: PolicyRunner, observer: Observer | None = None) -> None:
        needs_state = "state" in runner.input_keys
        require(needs_state == (observer is not None), "agent.observer",
                "a state-input policy needs the expert's observer, a visuomotor policy none")
        self.runner = runner
        self.observer = observer
        self._needs_image = "image" in runner.input_keys

    def reset(self, obs: Observation) -> None:
        if self.observer is not None:
            self.observer.reset(obs.o)

    def act(self, obs: Observation) -> np.ndarray:
        inputs = {"other": obs.other, "reference": obs.reference}
        if self._needs_image:
            if obs.image is None:
                raise ConfigError("obs.image", "a visuomotor policy needs camera images; "
                                               "fly it with an image source")
            inputs["image"] = obs.image
        if self.observer is not None:
            inputs["state"] = self.observer.update(obs.o)
        u = self.runner.predict(inputs)
        if self.observer is not None:
            self.observer.applied(u)
        return u


class LabellingAgent:
    """The expert computing its command (the label) at every step; it flies ``learner`` (or
    itself when ``learner`` is None). The expert's observer always predicts with the command
    actually applied, so its labels at the learner's states are what it would command there.
    The labels, estimates and plans are in ``expert.record()``."""

    def __init__(self, expert: RTMPCExpert, learner: Agent | None = None) -> None:
        self.expert = expert
        self.learner = learner

    def reset(self, obs: Observation) -> None:
        self.expert.reset(obs)
        if self.learner is not None:
            self.learner.reset(obs)

    def act(self, obs: Observation) -> np.ndarray:
        u_expert = self.expert.act(obs)
        if self.learner is None:
            return u_expert
        u = self.learner.act(obs)
        self.expert.observe_applied(u)
        return u
