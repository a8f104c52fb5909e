"""A native vector version of the figure-eight environment: one renderer call per step.

Each sub-environment keeps its own :class:`~tubeaug.envs.flight.FlightEnv` (so it can reset on
its own), while the camera views of all sub-environments are drawn in ONE batched renderer call
per step, which is where the time goes. Autoreset follows Gymnasium's default "next step" mode:
the step after a sub-environment ends resets it and returns its first observation (reward 0).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from tubeaug.envs.disturbances import check_domain
from tubeaug.envs.flight import FlightConfig, FlightEnv, FlightState, episode_reference
from tubeaug.envs.gym_env import DEFAULT_Q, DEFAULT_R, HORIZON, observation_space
from tubeaug.envs.outcome import Outcome
from tubeaug.errors import require
from tubeaug.eval.metrics import stage_cost
from tubeaug.vision.camera import CameraConfig
from tubeaug.vision.world import WorldConfig


class QuadrotorFigureEightVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` multirotors on the figure-eight with batched rendering.

    Args:
        num_envs: number of sub-environments.
        domain: "noise", "noise+wind" or "dr" (all sub-environments).
        flight, world, camera, q_diag, r_diag: as for
            :class:`~tubeaug.envs.gym_env.QuadrotorFigureEightEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int, domain: str = "noise", flight: FlightConfig | None = None,
                 world: WorldConfig | None = None, camera: CameraConfig | None = None,
                 q_diag: tuple[float, ...] = DEFAULT_Q, r_diag: tuple[float, ...] = DEFAULT_R
                 ) -> None:
        from tubeaug.vision.renderer import Renderer

        require(num_envs > 0, "num_envs", f"must be positive, got {num_envs}")
        check_domain(domain, "env.domain")
        self.num_envs = num_envs
        self.flight = dataclasses.replace(flight or FlightConfig(), domain=domain)
        self.camera = camera or CameraConfig()
        self._renderer = Renderer(world or WorldConfig(), self.camera, max_batch=num_envs)
        self._windows = episode_reference(self.flight, HORIZON)[1].astype(np.float32)
        self._q, self._r = np.asarray(q_diag), np.asarray(r_diag)
        self._envs = [FlightEnv(self.flight) for _ in range(num_envs)]
        lo, hi = self._envs[0].u_lower, self._envs[0].u_upper
        self.single_action_space = gym.spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                                  dtype=np.float32)
        self.single_observation_space = observation_space(self.camera)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._states: list[FlightState | None] = [None] * num_envs
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    def _reset_one(self, i: int) -> None:
        seed = int(self.np_random.integers(0, 2**31 - 1))
        self._states[i] = self._envs[i].reset([seed], self._windows[0, 0].astype(float))

    def _observe(self) -> dict[str, np.ndarray]:
        sts = [s for s in self._states if s is not None]
        x = np.concatenate([s.x for s in sts])
        images = self._renderer.render_states(x)[:, None]
        other = np.concatenate([s.o_other for s in sts]).astype(np.float32)
        ref = np.stack([self._windows[min(s.step, len(self._windows) - 1)] for s in sts])
        return {"image": images, "other": other, "reference": ref}

    def _infos(self) -> dict[str, Any]:
        sts = [s for s in self._states if s is not None]
        return {"state": np.concatenate([s.x for s in sts]),
                "measurement": np.concatenate([s.o for s in sts]),
                "outcome": np.array([Outcome(int(s.outcome[0])).name for s in sts]),
                "step": np.array([s.step for s in sts])}

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed if isinstance(seed, int) or seed is None else seed[0])
        for i in range(self.num_envs):
            self._reset_one(i)
        self._needs_reset[:] = False
        return self._observe(), self._infos()

    def step(self, actions: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray,
                                                 np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions, dtype=float).reshape(self.num_envs, 3)
        rewards = np.zeros(self.num_envs)
        term = np.zeros(self.num_envs, dtype=bool)
        trunc = np.zeros(self.num_envs, dtype=bool)
        for i, env in enumerate(self._envs):
            if self._needs_reset[i]:
                self._reset_one(i)
                self._needs_reset[i] = False
                continue
            prev = self._states[i]
            assert prev is not None
            st = env.step(actions[i][None])
            rewards[i] = -stage_cost(prev.x[:1], self._windows[prev.step, :1], st.u[:1],
                                     self._q, self._r)
            outcome = Outcome(int(st.outcome[0]))
            term[i], trunc[i] = outcome.is_failure, outcome == Outcome.SUCCESS
            self._needs_reset[i] = term[i] or trunc[i]
            self._states[i] = st
        return self._observe(), rewards, term, trunc, self._infos()

    def close_extras(self, **kwargs: Any) -> None:
        self._renderer.close()
