"""Gymnasium environments: the tracking task seen through the downward camera.

``tubeaug/QuadrotorFigureEight-v0`` (registered on ``import tubeaug.envs.registration``, or
``gym.make("tubeaug.envs.registration:tubeaug/QuadrotorFigureEight-v0")``) wraps the batched
:class:`~tubeaug.sim.flight.FlightEnv` (a batch of one) of a :class:`~tubeaug.envs.task.Task`
and a renderer of the world mesh.

Observation (a Dict): ``image`` (1, H, W) uint8 rendered at the TRUE pose; ``other`` (5,) float32
noisy velocity and tilt; ``reference`` (N+1, 8) float32, the reference window X_des_t. The
policy never sees its position. Action: Box of the commands [roll_cmd, pitch_cmd, thrust_cmd]
inside U. Reward: minus the task's stage cost of the step, ||x - x_des||_Q^2 + ||u||_R^2.
``terminated`` on a constraint violation, ``truncated`` at the end of the reference (success).
``info``: true linear and full state, the noisy measurement, the outcome name, the domain, the
step. Internally every step is the project's :class:`~tubeaug.agent.Observation`; any
:class:`~tubeaug.agent.Agent` (the expert included) flies the environment through
:func:`agent_observation`. The domain ("noise", "noise+wind" or "dr") is set at construction or
per episode with ``reset(options={"domain": ...})``; ``options={"episode_seed": s}`` flies the
episode of seed ``s`` of :func:`tubeaug.sim.loop.rollout` (same initial state, noise and wind).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tubeaug.agent import Observation
from tubeaug.envs.task import Task, TaskConfig, build_task
from tubeaug.errors import ConfigError
from tubeaug.sim.disturbances import Domain, check_domain
from tubeaug.sim.flight import FlightEnv, FlightState
from tubeaug.sim.outcome import Outcome
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import WorldConfig

ENV_ID = "tubeaug/QuadrotorFigureEight-v0"


def observation_space(camera: CameraConfig, window: int) -> spaces.Dict:
    """The Dict observation space shared by the single and the vector environment."""
    return spaces.Dict({
        "image": spaces.Box(0, 255, (1, camera.height, camera.width), np.uint8),
        "other": spaces.Box(-np.inf, np.inf, (5,), np.float32),
        "reference": spaces.Box(-np.inf, np.inf, (window, 8), np.float32),
    })


def observe(task: Task, st: FlightState, images: np.ndarray, row: int) -> Observation:
    """The loop's Observation of episode ``row`` of the batch state ``st``."""
    step = min(st.step, len(task.windows) - 1)
    return Observation(t_index=st.step, o=st.o[row].copy(), reference=task.windows[step],
                       image=images[row], state=st.x[row].copy())


def gym_observation(obs: Observation) -> dict[str, np.ndarray]:
    """The Dict observation of an Observation (what a policy may see)."""
    assert obs.image is not None
    return {"image": obs.image, "other": obs.other.astype(np.float32),
            "reference": obs.reference.astype(np.float32)}


def agent_observation(obs: dict[str, np.ndarray], info: dict[str, Any]) -> Observation:
    """An Observation for any Agent from the Dict observation and its ``info`` (which holds
    the full noisy measurement, so that the expert can fly the environment too)."""
    return Observation(t_index=int(info["step"]), o=np.asarray(info["measurement"], float),
                       reference=np.asarray(obs["reference"], float), image=obs["image"],
                       state=np.asarray(info["state"], float))


class QuadrotorFigureEightEnv(gym.Env):
    """One multirotor flying the task from camera images; see the module docstring.

    Args:
        domain: "noise", "noise+wind" or "dr".
        task: the task (default: the paper's figure-eight and expert).
        world: the world mesh to render (default: the procedural room).
        camera: the onboard camera.
        render_mode: None or "rgb_array" (the camera image as RGB).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, domain: str = "noise", task: TaskConfig | None = None,
                 world: WorldConfig | None = None, camera: CameraConfig | None = None,
                 render_mode: str | None = None) -> None:
        self.domain: Domain = check_domain(domain, "env.domain")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("env.render_mode",
                              f"must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.task = build_task(task)
        self.camera = camera or CameraConfig()
        self._renderer = Renderer(world or WorldConfig(), self.camera, max_batch=1)
        self._env = FlightEnv(self.task.flight.in_domain(self.domain))
        lo, hi = self._env.u_lower, self._env.u_upper
        self.action_space = spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                       dtype=np.float32)
        self.observation_space = observation_space(self.camera, self.task.horizon + 1)
        self._obs: Observation | None = None
        self._state: FlightState | None = None

    def _observe(self, st: FlightState) -> dict[str, np.ndarray]:
        images = self._renderer.render_states(st.x)[:, None]
        self._state, self._obs = st, observe(self.task, st, images, 0)
        return gym_observation(self._obs)

    def _info(self, st: FlightState) -> dict[str, Any]:
        return {"state": st.x[0].copy(), "full_state": st.s[0].copy(),
                "measurement": st.o[0].copy(), "outcome": Outcome(int(st.outcome[0])).name,
                "domain": str(self.domain), "step": st.step}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        domain = check_domain(options.get("domain", self.domain), "reset.options.domain")
        if domain != self.domain:
            self.domain = domain
            self._env = FlightEnv(self.task.flight.in_domain(domain))
        episode_seed = options.get("episode_seed")
        if episode_seed is None:
            episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        st = self._env.reset([int(episode_seed)], self.task.windows[0, 0])
        return self._observe(st), self._info(st)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool,
                                                dict[str, Any]]:
        if self._state is None or self._obs is None:
            raise ConfigError("env", "call reset() before step()")
        prev = self._obs
        assert prev.state is not None
        st = self._env.step(np.asarray(action, dtype=float)[None])
        reward = -self.task.cost(prev.state[None], prev.reference[:1], st.u[:1])
        outcome = Outcome(int(st.outcome[0]))
        obs = self._observe(st)
        return obs, reward, outcome.is_failure, outcome == Outcome.SUCCESS, self._info(st)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._obs is None or self._obs.image is None:
            return None
        return np.repeat(self._obs.image[0][..., None], 3, axis=2)

    def close(self) -> None:
        self._renderer.close()
