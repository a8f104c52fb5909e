"""Closed-loop rollouts of any controller on the batched flight environment.

The loop reads ``u = agent.act(obs)``, ``state = env.step(u)``: one agent per episode (the expert
solves one QP per vehicle anyway; a policy agent may batch internally), the environment batched
over episodes. Each episode's randomness comes from its own seed (see
:mod:`tubeaug.envs.flight`), so the same seeds give every method and the expert the same initial
states, noise and wind.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.control.expert import ExpertRecord, RTMPCExpert
from tubeaug.dynamics.state import NX
from tubeaug.envs.flight import FlightConfig, FlightEnv
from tubeaug.envs.outcome import Outcome
from tubeaug.trajectories.base import Trajectory, reference_windows


@dataclass(frozen=True)
class Observation:
    """What an agent receives at control step ``t_index`` (world frame, SI units, rad).

    Attributes:
        t_index: control step since reset.
        o: the expert's noisy measurement (8,) [p, v, roll, pitch]; a visuomotor policy must use
            only ``other`` (= o[3:8], noisy velocity and tilt) and ``image``.
        reference: reference window X_des_t (N+1, 8).
        image: camera image (1, H, W) uint8 rendered at the true pose, or None when the rollout
            renders no images.
        state: the true linear state (8,); for data collection and labels only, never an input.
    """

    t_index: int
    o: np.ndarray
    reference: np.ndarray
    image: np.ndarray | None = None
    state: np.ndarray | None = None

    @property
    def other(self) -> np.ndarray:
        """Noisy velocity and tilt (5,)."""
        return self.o[3:8]


class Agent:
    """The rollout contract: ``reset(obs0)`` then ``act(obs) -> u (3,)`` once per step."""

    def reset(self, obs: Observation) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def act(self, obs: Observation) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


class ExpertAgent(Agent):
    """The RTMPC expert behind the rollout contract (it measures o, never the image)."""

    def __init__(self, expert: RTMPCExpert) -> None:
        self.expert = expert

    def reset(self, obs: Observation) -> None:
        self.expert.reset(obs.o)

    def act(self, obs: Observation) -> np.ndarray:
        return self.expert.act(obs.o, obs.t_index, obs.reference)


@dataclass(frozen=True)
class EpisodeResult:
    """One flown episode; T = number of control steps taken (up to the failure or the end).

    Attributes:
        seed: the episode's seed.
        domain: deployment domain name.
        outcome: how it ended.
        x: true linear states (T+1, 8), x[0] the initial state.
        x_des: reference states (T+1, 8).
        o: noisy measurements (T+1, 8).
        u: applied commands (T, 3), clipped to U.
        wind: wind force applied during each step (T, 3) [N].
        action_ms: wall time of each ``act`` call (T,) [ms].
        expert: the expert's per-step record when the agent was the expert, else None.
    """

    seed: int
    domain: str
    outcome: Outcome
    x: np.ndarray
    x_des: np.ndarray
    o: np.ndarray
    u: np.ndarray
    wind: np.ndarray
    action_ms: np.ndarray
    expert: ExpertRecord | None = None

    @property
    def success(self) -> bool:
        return self.outcome == Outcome.SUCCESS

    @property
    def n_steps(self) -> int:
        return int(self.u.shape[0])

    @property
    def fallbacks(self) -> int:
        return 0 if self.expert is None else self.expert.n_fallbacks


Renderer = Callable[[np.ndarray], np.ndarray]
"""Maps true linear states (B, 8) to camera images (B, H, W) uint8."""


def rollout(
    agents: Sequence[Agent],
    seeds: Sequence[int],
    trajectory: Trajectory,
    flight: FlightConfig,
    horizon: int = 30,
    render: Renderer | None = None,
    on_step: Callable[[int], None] | None = None,
) -> list[EpisodeResult]:
    """Fly one agent per seed, batched in one environment, and return the episodes.

    Args:
        agents: one agent per episode (same length as ``seeds``).
        seeds: episode seeds.
        trajectory: the reference.
        flight: environment configuration (domain, constraints, noise, wind).
        horizon: N of the reference window.
        render: optional image source called on the true states of the running episodes.
        on_step: optional progress callback, called with the step index after each step.
    """
    if len(agents) != len(seeds):
        raise ValueError("one agent per seed")
    env = FlightEnv(flight)
    n_steps = flight.episode_steps
    windows = reference_windows(trajectory, flight.dt, horizon, n_steps + 1)
    st = env.reset(seeds, windows[0, 0])
    b = len(seeds)
    xs = np.zeros((b, n_steps + 1, NX))
    os_ = np.zeros((b, n_steps + 1, NX))
    us = np.zeros((b, n_steps, 3))
    winds = np.zeros((b, n_steps, 3))
    ms = np.zeros((b, n_steps))
    steps = np.zeros(b, dtype=int)
    xs[:, 0], os_[:, 0] = st.x, st.o

    def observe(t: int, i: int, images: np.ndarray | None, row: int) -> Observation:
        return Observation(t_index=t, o=st.o[i].copy(), reference=windows[t],
                           image=None if images is None else images[row], state=st.x[i].copy())

    active = np.flatnonzero(~st.done)
    images = render(st.x[active])[:, None] if (render is not None and active.size) else None
    for row, i in enumerate(active):
        agents[i].reset(observe(0, i, images, row))
    for t in range(n_steps):
        active = np.flatnonzero(~st.done)
        if active.size == 0:
            break
        if t > 0 and render is not None:
            images = render(st.x[active])[:, None]
        u = np.zeros((b, 3))
        for row, i in enumerate(active):
            obs = observe(t, i, images, row)
            t0 = time.perf_counter()
            u[i] = agents[i].act(obs)
            ms[i, t] = 1e3 * (time.perf_counter() - t0)
        st = env.step(u)
        us[active, t] = st.u[active]
        winds[active, t] = st.wind[active]
        xs[active, t + 1] = st.x[active]
        os_[active, t + 1] = st.o[active]
        steps[active] = t + 1
        if on_step is not None:
            on_step(t)
    results = []
    for i, seed in enumerate(seeds):
        n = steps[i]
        agent = agents[i]
        record = agent.expert.record() if isinstance(agent, ExpertAgent) else None
        results.append(EpisodeResult(
            seed=int(seed), domain=flight.domain, outcome=Outcome(int(st.outcome[i])),
            x=xs[i, :n + 1], x_des=windows[:n + 1, 0], o=os_[i, :n + 1], u=us[i, :n],
            wind=winds[i, :n], action_ms=ms[i, :n], expert=record))
    return results
