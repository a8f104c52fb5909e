"""Tube samples labelled by the expert itself: the RTMPC QP solved from each sampled state.

The ancillary label u+ = clip(u_bar*_t + K (x+ - x_bar*_t), U) keeps the demonstration's tube
centre x_bar*_t. Outside the tube (``tube_scale`` > 1) the real expert would re-plan: its QP's
initial constraint x_hat - x_bar_0 in Z picks another centre. The expert label is what the
expert commands at step t with its estimate equal to the sampled state x+: the QP for x+ and
the demonstration's reference window X_des_t (the time index enters the QP only through that
window), then the ancillary law about the QP's own x_bar_0
(:meth:`tubeaug.control.expert.RTMPCExpert.decide`). Where that QP fails, the label is the
expert's fallback: its plan of step t - 1, shifted by one step, and the ancillary law about it.

The plan of step t - 1 is recomputed as the demonstration's expert made it, by replaying its
decisions from its own estimates x_hat_0..x_hat_{t-1} (one QP per step; a demonstration's
labels are exactly those decisions, so the replay also gives back ``demo.u``). Inside the tube,
at a step where the QP's initial constraint is inactive, the expert label equals the ancillary
label: x_bar*_t stays feasible for every x+ in x_bar*_t + Z and remains the optimum.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tubeaug.control.expert import Plan, RTMPCExpert
from tubeaug.dynamics.state import NU
from tubeaug.errors import require
from tubeaug.learning.data.records import Demonstration


@dataclass
class LabelStats:
    """What an :class:`ExpertLabeller` has done so far.

    Attributes:
        labels: tube samples labelled.
        fallbacks: of those, the samples whose QP failed (labelled by the fallback plan).
        replayed: demonstration steps replayed for the plans of the steps before.
        time_s: wall time of the samples' labels (QP solve, plan, ancillary law) [s].
    """

    labels: int = 0
    fallbacks: int = 0
    replayed: int = 0
    time_s: float = 0.0

    def summary(self) -> str:
        """One line for a log: samples, fallbacks and the mean time per label."""
        per = 1e3 * self.time_s / max(self.labels, 1)
        return (f"expert labels: {self.labels} samples, {self.fallbacks} from the fallback "
                f"plan (QP failed), {per:.3f} ms per label")


class ExpertLabeller:
    """Labels tube samples with the expert's own command (see the module docstring).

    One expert and so one hot-started QP workspace serve every label: each solve starts from
    the working set of the one before (the samples of a step lie close together).

    Args:
        expert: the expert (e.g. ``task.new_expert()``); its observer, record and own plan are
            not used, only :meth:`~tubeaug.control.expert.RTMPCExpert.decide`.
    """

    def __init__(self, expert: RTMPCExpert) -> None:
        self.expert = expert
        self.stats = LabelStats()
        self._demo: Demonstration | None = None
        self._step = 0
        self._plan: Plan | None = None

    def previous_plan(self, demo: Demonstration, t: int) -> Plan | None:
        """The plan the demonstration's expert had after step t - 1 (None for t = 0), by
        replaying its decisions; successive steps of one demonstration replay one step each."""
        require(0 <= t < len(demo), "augment.source_step",
                f"step {t} is not a step of a demonstration of {len(demo)}")
        if demo is not self._demo or t < self._step:
            self._demo, self._step, self._plan = demo, 0, None
        while self._step < t:
            s = self._step
            self._plan = self.expert.decide(demo.x_hat[s], demo.reference[s], self._plan).plan
            self._step += 1
            self.stats.replayed += 1
        return self._plan

    def label(self, demo: Demonstration, t: int, x: np.ndarray) -> np.ndarray:
        """The expert's commands (S, 3) at the states ``x`` (S, 8) taken as its estimate at
        step ``t`` of ``demo``.

        Args:
            demo: the demonstration the samples were drawn around.
            t: the step: its reference window, and the plan of the step before for the
                fallback.
            x: sampled true states, world frame [m, m/s, rad], each used as the observer's
                estimate x_hat would be.
        """
        previous = self.previous_plan(demo, t)
        x_des = demo.reference[t]
        out = np.empty((len(x), NU))
        t0 = time.perf_counter()
        for i, xi in enumerate(x):
            d = self.expert.decide(xi, x_des, previous)
            out[i] = d.u
            self.stats.fallbacks += int(d.fallback)
        self.stats.time_s += time.perf_counter() - t0
        self.stats.labels += len(x)
        return out
