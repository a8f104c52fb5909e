"""Closed-loop rollouts of agents on the batched flight environment.

Every controller of the project is an :class:`~tubeaug.agent.Agent` (the contract, in
:mod:`tubeaug.agent`) that receives one :class:`~tubeaug.agent.Observation` per control step.
:func:`rollout` flies one agent per episode with the environment batched over episodes. Each
episode's randomness comes from its own seed (see :mod:`tubeaug.sim.flight`), so the same seeds
give every method and the expert the same initial states, noise and wind.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.agent import Agent, Observation
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import require
from tubeaug.sim.disturbances import Domain
from tubeaug.sim.flight import FlightConfig, FlightEnv
from tubeaug.sim.outcome import Outcome
from tubeaug.vision.camera.pinhole import EpisodeImages, ImageSource


@dataclass(frozen=True)
class EpisodeResult:
    """One flown episode; T = control steps taken (up to the failure or the end).

    Attributes:
        seed: the episode's seed.
        domain: where it was flown.
        outcome: how it ended.
        x: true linear states (T+1, 8), x[0] the initial state.
        x_des: reference states (T+1, 8).
        o: noisy measurements (T+1, 8).
        u: applied commands (T, 3), clipped to U.
        wind: wind force applied during each step (T, 3) [N], world frame.
        action_ms: wall time of each ``act`` call (T,) [ms].
        images: the camera image of each step's observation (T, 1, H, W) uint8, when the
            rollout was asked to keep them, else None.
    """

    seed: int
    domain: Domain
    outcome: Outcome
    x: np.ndarray
    x_des: np.ndarray
    o: np.ndarray
    u: np.ndarray
    wind: np.ndarray
    action_ms: np.ndarray
    images: np.ndarray | None = None

    @property
    def success(self) -> bool:
        return self.outcome == Outcome.SUCCESS

    @property
    def n_steps(self) -> int:
        return int(self.u.shape[0])


def rollout(agents: Sequence[Agent], seeds: Sequence[int], flight: FlightConfig,
            windows: np.ndarray, render: ImageSource | None = None,
            on_step: Callable[[int], object] | None = None, keep_images: bool = False,
            ) -> list[EpisodeResult]:
    """Fly one agent per seed, batched in one environment, and return the episodes.

    Args:
        agents: one agent per episode (same length as ``seeds``).
        seeds: episode seeds.
        flight: environment configuration (domain, constraints, noise, wind).
        windows: reference windows (episode_steps + 1, N + 1, 8) of the task.
        render: optional image source called on the true states of the running episodes; an
            :class:`~tubeaug.vision.camera.pinhole.EpisodeImages` (a real camera) is started
            with the seeds and keeps its state per episode.
        on_step: optional progress callback, called with the step index after each step (its
            result is ignored).
        keep_images: store each step's image in :attr:`EpisodeResult.images`.
    """
    require(len(agents) == len(seeds), "rollout.agents", "one agent per seed")
    n_steps = flight.episode_steps
    require(windows.ndim == 3 and windows.shape[0] >= n_steps + 1 and windows.shape[2] == NX,
            "rollout.windows", f"need ({n_steps + 1}, N+1, {NX}) reference windows, got "
                               f"{windows.shape}")
    require(not keep_images or render is not None, "rollout.keep_images",
            "needs an image source")
    env = FlightEnv(flight)
    st = env.reset(seeds, windows[0, 0])
    b = len(seeds)
    xs = np.zeros((b, n_steps + 1, NX))
    os_ = np.zeros((b, n_steps + 1, NX))
    us = np.zeros((b, n_steps, NU))
    winds = np.zeros((b, n_steps, 3))
    ms = np.zeros((b, n_steps))
    steps = np.zeros(b, dtype=int)
    kept: list[list[np.ndarray]] = [[] for _ in range(b)]
    xs[:, 0], os_[:, 0] = st.x, st.o

    def observe(t: int, i: int, images: np.ndarray | None, row: int) -> Observation:
        return Observation(t_index=t, o=st.o[i].copy(), reference=windows[t],
                           image=None if images is None else images[row], state=st.x[i].copy())

    images: np.ndarray | None = None
    capture = render.start(seeds) if isinstance(render, EpisodeImages) else None
    for t in range(n_steps):
        active = np.flatnonzero(~st.done)
        if active.size == 0:
            break
        if capture is not None:
            images = capture(st.x[active], active)[:, None]
        elif render is not None:
            images = render(st.x[active])[:, None]
        u = np.zeros((b, NU))
        for row, i in enumerate(map(int, active)):
            obs = observe(t, i, images, row)
            if t == 0:
                agents[i].reset(obs)
            t0 = time.perf_counter()
            u[i] = agents[i].act(obs)
            ms[i, t] = 1e3 * (time.perf_counter() - t0)
            if keep_images and images is not None:
                kept[i].append(images[row])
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
        results.append(EpisodeResult(
            seed=int(seed), domain=flight.domain, outcome=Outcome(int(st.outcome[i])),
            x=xs[i, :n + 1], x_des=windows[:n + 1, 0], o=os_[i, :n + 1], u=us[i, :n],
            wind=winds[i, :n], action_ms=ms[i, :n],
            images=np.stack(kept[i]) if keep_images and kept[i] else None))
    return results
