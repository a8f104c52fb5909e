"""A native vector version of the figure-eight environment: one renderer call per step.

Each sub-environment keeps its own :class:`~tubeaug.sim.flight.FlightEnv` (so it can reset on
its own), while the camera views of all sub-environments are drawn in ONE batched renderer call
per step, which is where the time goes. Autoreset follows Gymnasium's default "next step" mode:
the step after a sub-environment ends resets it and returns its first observation (reward 0).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from tubeaug.envs.gym_env import gym_observation, observation_space, observe
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import require
from tubeaug.sim.disturbances import check_domain
from tubeaug.sim.flight import FlightEnv, FlightState
from tubeaug.sim.outcome import Outcome
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import WorldConfig


class QuadrotorFigureEightVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` multirotors on the figure-eight with batched rendering.

    Args:
        num_envs: number of sub-environments.
        domain: "noise", "noise+wind" or "dr" (all sub-environments).
        task, world, camera: as for :class:`~tubeaug.envs.gym_env.QuadrotorFigureEightEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int, domain: str = "noise", task: TaskConfig | None = None,
                 world: WorldConfig | None = None, camera: CameraConfig | None = None) -> None:
        require(num_envs > 0, "num_envs", f"must be positive, got {num_envs}")
        self.num_envs = num_envs
        self.task = build_task(task)
        self.flight = self.task.flight.in_domain(check_domain(domain, "env.domain"))
        self.camera = camera or CameraConfig()
        self._renderer = Renderer(world or WorldConfig(), self.camera, max_batch=num_envs)
        self._envs = [FlightEnv(self.flight) for _ in range(num_envs)]
        lo, hi = self._envs[0].u_lower, self._envs[0].u_upper
        self.single_action_space = gym.spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                                  dtype=np.float32)
        self.single_observation_space = observation_space(self.camera, self.task.horizon + 1)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._states: list[FlightState | None] = [None] * num_envs
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    def _reset_one(self, i: int) -> None:
        seed = int(self.np_random.integers(0, 2**31 - 1))
        self._states[i] = self._envs[i].reset([seed], self.task.windows[0, 0])

    def _observe(self) -> dict[str, np.ndarray]:
        sts = [s for s in self._states if s is not None]
        images = self._renderer.render_states(np.concatenate([s.x for s in sts]))[:, None]
        each = [gym_observation(observe(self.task, s, images[i:i + 1], 0))
                for i, s in enumerate(sts)]
        return {k: np.stack([e[k] for e in each]) for k in each[0]}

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
            rewards[i] = -self.task.cost(prev.x[:1], self.task.windows[prev.step, :1], st.u[:1])
            outcome = Outcome(int(st.outcome[0]))
            term[i], trunc[i] = outcome.is_failure, outcome == Outcome.SUCCESS
            self._needs_reset[i] = term[i] or trunc[i]
            self._states[i] = st
        return self._observe(), rewards, term, trunc, self._infos()

    def close_extras(self, **kwargs: Any) -> None:
        self._renderer.close()
