"""Registers the Gymnasium environments of tubeaug (importing this module is enough)."""

from __future__ import annotations

import gymnasium as gym

from tubeaug.envs.gym_env import ENV_ID


def register_envs() -> None:
    """Register ``tubeaug/QuadrotorFigureEight-v0`` (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="tubeaug.envs.gym_env:QuadrotorFigureEightEnv",
                     max_episode_steps=None)


register_envs()
