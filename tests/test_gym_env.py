"""The Gymnasium environments: API conformance, seeding, domains, autoreset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tubeaug.envs.registration  # noqa: F401  (registers the environment)
from tubeaug.envs.gym_env import ENV_ID
from tubeaug.errors import ConfigError


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID)
    yield e
    e.close()


def test_passes_the_gymnasium_checker(env) -> None:
    check_env(env.unwrapped, skip_render_check=True)


def test_observation_layout_and_info(env) -> None:
    obs, info = env.reset(seed=7)
    assert obs["image"].shape == (1, 64, 64) and obs["image"].dtype == np.uint8
    assert obs["other"].shape == (5,) and obs["reference"].shape == (31, 8)
    assert env.observation_space.contains(obs)
    # the policy never sees its position: `other` is the noisy velocity and tilt
    np.testing.assert_allclose(obs["other"], info["measurement"][3:8].astype(np.float32))
    assert info["outcome"] == "RUNNING" and info["domain"] == "noise"
    # the reference window starts at hover over the origin
    np.testing.assert_allclose(obs["reference"][0], [0, 0, 1.5, 0, 0, 0, 0, 0], atol=1e-6)


def test_same_seed_same_episode_and_domain_option(env) -> None:
    a, _ = env.reset(seed=11)
    a1 = env.step(np.array([0.05, -0.05, 0.2], np.float32))[0]
    b, _ = env.reset(seed=11)
    b1 = env.step(np.array([0.05, -0.05, 0.2], np.float32))[0]
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(a1[k], b1[k])
    _, info = env.reset(seed=11, options={"domain": "noise+wind"})
    assert info["domain"] == "noise+wind"
    with pytest.raises(ConfigError, match="domain"):
        env.reset(seed=1, options={"domain": "hurricane"})


def test_failure_terminates(env) -> None:
    env.reset(seed=3, options={"domain": "noise"})
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.array([0.6, 0.6, 9.0], np.float32))
        if terminated:
            break
    assert terminated and not truncated and info["outcome"] != "SUCCESS"


def test_vector_env_batches_and_autoresets() -> None:
    from tubeaug.envs.vector_env import QuadrotorFigureEightVectorEnv

    venv = QuadrotorFigureEightVectorEnv(3, domain="noise")
    try:
        obs, _ = venv.reset(seed=0)
        assert venv.observation_space.contains(obs)
        # full tilt and thrust: every sub-environment fails, then resets on the next step
        for _ in range(60):
            obs, rew, term, _, info = venv.step(np.tile([0.6, 0.6, 9.0], (3, 1)))
            if term.all():
                break
        assert term.all()
        obs, rew, term, _, info = venv.step(np.zeros((3, 3)))
        assert (info["step"] == 0).all() and (rew == 0).all() and not term.any()
    finally:
        venv.close()


def test_the_expert_flies_the_gym_env_through_the_loop_contract() -> None:
    """The environment's internals are the loop's: the expert, fed agent_observation(), flies
    the same episode (seed 5, noise+wind) as in sim.loop.rollout, to the same states."""
    from helpers import short, short_task

    from tubeaug.envs.gym_env import QuadrotorFigureEightEnv, agent_observation

    task = short_task(3.0)
    reference = task.fly([task.new_expert()], [5], "noise+wind")[0]
    env = QuadrotorFigureEightEnv("noise+wind", task=short(3.0))
    try:
        obs, info = env.reset(seed=0, options={"episode_seed": 5})
        expert = task.new_expert()
        expert.reset(agent_observation(obs, info))
        states = [info["state"]]
        done = False
        while not done:
            u = expert.act(agent_observation(obs, info))
            obs, _, terminated, truncated, info = env.step(u.astype(np.float32))
            states.append(info["state"])
            done = terminated or truncated
    finally:
        env.close()
    assert info["outcome"] == reference.outcome.name == "SUCCESS"
    np.testing.assert_allclose(np.array(states), reference.x, rtol=0, atol=1e-6)
