"""Gymnasium environments: the figure-eight task seen through the downward camera.

``tubeaug/QuadrotorFigureEight-v0`` (registered on ``import tubeaug.envs.registration``, or
``gym.make("tubeaug.envs.registration:tubeaug/QuadrotorFigureEight-v0")``) wraps the batched
:class:`~tubeaug.envs.flight.FlightEnv` (a batch of one) and a renderer of the world mesh.

Observation (a Dict): ``image`` (1, H, W) uint8 rendered at the TRUE pose; ``other`` (5,) float32
noisy velocity and tilt; ``reference`` (N+1, 8) float32, the reference window X_des_t. The
policy never sees its position. Action: Box of the commands [roll_cmd, pitch_cmd, thrust_cmd]
inside U. Reward: minus the expert's stage cost of the step, ||x - x_des||_Q^2 + ||u||_R^2.
``terminated`` on a constraint violation, ``truncated`` at the end of the figure-eight (success).
``info``: true linear and full state, the expert's noisy measurement, the outcome name, the domain.
The domain ("noise", "noise+wind" or "dr") is set at construction or per episode with
``reset(options={"domain": ...})``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tubeaug.control.config import ExpertConfig
from tubeaug.envs.disturbances import check_domain
from tubeaug.envs.flight import FlightConfig, FlightEnv, FlightState, episode_reference
from tubeaug.envs.outcome import Outcome
from tubeaug.eval.metrics import stage_cost
from tubeaug.vision.camera import CameraConfig
from tubeaug.vision.world import WorldConfig

ENV_ID = "tubeaug/QuadrotorFigureEight-v0"
HORIZON = 30
# the reward is minus the expert's stage cost, with the expert's weights
DEFAULT_Q = ExpertConfig().q_diag
DEFAULT_R = ExpertConfig().r_diag


def observation_space(camera: CameraConfig, horizon: int = HORIZON) -> spaces.Dict:
    """The Dict observation space shared by the single and the vector environment."""
    return spaces.Dict({
        "image": spaces.Box(0, 255, (1, camera.height, camera.width), np.uint8),
        "other": spaces.Box(-np.inf, np.inf, (5,), np.float32),
        "reference": spaces.Box(-np.inf, np.inf, (horizon + 1, 8), np.float32),
    })


class QuadrotorFigureEightEnv(gym.Env):
    """One multirotor flying the figure-eight from camera images; see the module docstring.

    Args:
        domain: "noise", "noise+wind" or "dr".
        flight: environment configuration (its domain is replaced by ``domain``).
        world: the world mesh to render (default: the procedural room).
        camera: the onboard camera.
        q_diag, r_diag: stage-cost weights of the reward.
        render_mode: None or "rgb_array" (the camera image as RGB).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, domain: str = "noise", flight: FlightConfig | None = None,
                 world: WorldConfig | None = None, camera: CameraConfig | None = None,
                 q_diag: tuple[float, ...] = DEFAULT_Q, r_diag: tuple[float, ...] = DEFAULT_R,
                 render_mode: str | None = None) -> None:
        from tubeaug.vision.renderer import Renderer

        check_domain(domain, "env.domain")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            from tubeaug.errors import ConfigError

            raise ConfigError("env.render_mode",
                              f"must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.flight = dataclasses.replace(flight or FlightConfig(), domain=domain)
        self.camera = camera or CameraConfig()
        self._renderer = Renderer(world or WorldConfig(), self.camera, max_batch=1)
        self._traj, windows = episode_reference(self.flight, HORIZON)
        self._windows = windows.astype(np.float32)
        self._q, self._r = np.asarray(q_diag), np.asarray(r_diag)
        self._env = FlightEnv(self.flight)
        lo, hi = self._env.u_lower, self._env.u_upper
        self.action_space = spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                       dtype=np.float32)
        self.observation_space = observation_space(self.camera)
        self._state: FlightState | None = None
        self._image: np.ndarray | None = None

    def _obs(self, st: FlightState) -> dict[str, np.ndarray]:
        self._image = self._renderer.render_states(st.x)[:, None]
        return {"image": self._image[0], "other": st.o_other[0].astype(np.float32),
                "reference": self._windows[min(st.step, len(self._windows) - 1)].copy()}

    def _info(self, st: FlightState) -> dict[str, Any]:
        return {"state": st.x[0].copy(), "full_state": st.s[0].copy(),
                "measurement": st.o[0].copy(), "outcome": Outcome(int(st.outcome[0])).name,
                "domain": self.flight.domain, "step": st.step}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        domain = options.get("domain", self.flight.domain)
        if domain != self.flight.domain:
            check_domain(domain, "reset.options.domain")
            self.flight = dataclasses.replace(self.flight, domain=domain)
            self._env = FlightEnv(self.flight)
        episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        self._state = self._env.reset([episode_seed], self._windows[0, 0].astype(float))
        return self._obs(self._state), self._info(self._state)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool,
                                                dict[str, Any]]:
        if self._state is None:
            from tubeaug.errors import ConfigError

            raise ConfigError("env", "call reset() before step()")
        x_prev, t = self._state.x[0], self._state.step
        st = self._env.step(np.asarray(action, dtype=float)[None])
        reward = -stage_cost(x_prev[None], self._windows[t, :1], st.u[:1], self._q, self._r)
        self._state = st
        outcome = Outcome(int(st.outcome[0]))
        terminated = outcome.is_failure
        truncated = outcome == Outcome.SUCCESS
        return self._obs(st), reward, terminated, truncated, self._info(st)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._image is None:
            return None
        return np.repeat(self._image[0, 0][..., None], 3, axis=2)

    def close(self) -> None:
        self._renderer.close()
