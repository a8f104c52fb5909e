"""The batched flight environment: outcomes, reproducibility, wind and noise statistics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tubeaug.dynamics.params import VehicleParams
from tubeaug.errors import ConfigError
from tubeaug.sim.disturbances import NoiseConfig, WindConfig, draw_wind_steps
from tubeaug.sim.flight import FlightConfig, FlightEnv
from tubeaug.sim.outcome import InputConstraints, Outcome, StateConstraints

HOVER = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
# The tests fix their own constraint values (the design's starting values), independent of the
# calibrated defaults.
ROOM = StateConstraints(position_lower=(-4.75, -2.75, 0.5), position_upper=(4.75, 2.75, 3.0),
                        max_velocity=4.5, max_tilt=0.6)
QUIET = dict(init_position_xy=0.0, init_position_z=0.0, init_velocity=0.0, init_tilt=0.0,
             noise=NoiseConfig(three_sigma=(0.0,) * 8), constraints=ROOM,
             inputs=InputConstraints(max_tilt_cmd=0.6))


def pd_hover(o: np.ndarray, ref: np.ndarray = HOVER) -> np.ndarray:
    """A simple stabilising PD law (roll > 0 accelerates towards -y, pitch > 0 towards +x)."""
    e = o - ref
    g = 9.81
    return np.stack([(1.0 * e[:, 1] + 1.2 * e[:, 4]) / g,
                     -(1.0 * e[:, 0] + 1.2 * e[:, 3]) / g,
                     -(2.0 * e[:, 2] + 2.0 * e[:, 5])], axis=1)


def test_wall_is_detected_at_the_right_physics_step() -> None:
    """Level flight (u = 0) towards the +x wall: x(t) = x0 + ln(1 + b v0 (1 - e^{-a t}) / a) / b
    with a = c1/m, b = c2/m. The failure is reported at the first physics step whose end state
    is beyond 4.75 m, the state is frozen there and stays frozen."""
    cfg = FlightConfig(**QUIET)
    env = FlightEnv(cfg)
    x0, v0 = 4.0, 2.0
    start = HOVER.copy()
    start[0], start[3] = x0, v0
    env.reset([0], start)
    p = cfg.vehicle
    a, b = p.drag_linear / p.mass, p.drag_quadratic / p.mass
    wall = cfg.constraints.position_upper[0]
    # Solve x(t*) = wall analytically.
    t_star = -np.log(1.0 - (np.exp(b * (wall - x0)) - 1.0) * a / (b * v0)) / a
    k_star = t_star / cfg.physics_dt
    assert abs(k_star - round(k_star)) > 0.05  # the crossing is not ambiguous at RK4 accuracy
    expected = int(np.ceil(k_star))
    assert expected == 77  # t* = 0.3816 s, in the 4th control step
    result = None
    for _ in range(10):
        result = env.step(np.zeros((1, 3)))
        if result.done[0]:
            break
    assert result is not None and result.done[0]
    assert Outcome(result.outcome[0]) is Outcome.WALL
    assert result.failed_at[0] == expected
    assert result.s[0, 0] > wall
    x_prev = x0 + np.log(1 + b * v0 * (1 - np.exp(-a * (expected - 1) * cfg.physics_dt)) / a) / b
    assert x_prev <= wall
    frozen = result.s.copy()
    later = env.step(np.array([[0.5, 0.5, 5.0]]))
    np.testing.assert_array_equal(later.s, frozen)
    assert Outcome(later.outcome[0]) is Outcome.WALL and later.failed_at[0] == expected
    np.testing.assert_array_equal(later.u, 0.0)


def test_each_constraint_gives_its_outcome_in_one_batch() -> None:
    cfg = FlightConfig(**{**QUIET, "inputs": InputConstraints(max_tilt_cmd=0.9)})
    env = FlightEnv(cfg)
    starts = np.tile(HOVER, (6, 1))
    starts[0, [1, 4]] = -2.6, -2.0  # towards the -y wall
    starts[1, [2, 5]] = 0.6, -2.0  # down to the floor
    starts[2, [2, 5]] = 2.9, 2.0  # up to the ceiling
    starts[3, 3] = 4.45  # speeding up past 4.5 m/s with a pitch command
    starts[5] = [0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.7, 0.0]  # outside X at reset
    env.reset(range(6), starts)
    u = np.zeros((6, 3))
    u[3, 1] = 0.5
    u[4, 0] = 0.9  # tilt command beyond the 0.6 rad state limit
    for _ in range(15):
        res = env.step(u)
    assert [Outcome(c) for c in res.outcome] == [
        Outcome.WALL, Outcome.FLOOR, Outcome.CEILING, Outcome.VELOCITY_LIMIT,
        Outcome.TILT_LIMIT, Outcome.TILT_LIMIT]
    assert res.failed_at[5] == 0
    assert np.all(res.failed_at[:5] > 0)
    # Constraint codes agree with the box on the linear state of each frozen state.
    lo, hi = cfg.constraints.as_box()
    assert np.all(np.any((res.x < lo) | (res.x > hi), axis=1))


def test_diverged_and_clipped_commands() -> None:
    cons = ROOM
    s = np.zeros((3, 13))
    s[:, 2] = 1.5
    s[:, 6] = 1.0
    s[1, 3] = np.nan
    s[2, 12] = 1e6
    assert [Outcome(c) for c in cons.check(s)] == [Outcome.RUNNING, Outcome.DIVERGED,
                                                   Outcome.DIVERGED]
    env = FlightEnv(FlightConfig(**QUIET))
    env.reset([0, 1, 2], HOVER)
    res = env.step(np.array([[5.0, -5.0, 100.0], [np.nan, 0.1, -100.0], [0.1, np.inf, 0.0]]))
    g = env.config.vehicle.gravity
    np.testing.assert_allclose(res.u, [[0.6, -0.6, g], [0.0, 0.1, -0.7 * g], [0.1, 0.0, 0.0]])


def test_episode_alone_equals_episode_in_batch_bit_for_bit() -> None:
    cfg = FlightConfig(domain="noise+wind", episode_steps=60)
    seeds = [3, 7, 11, 5]

    def fly(env_seeds: list[int]) -> list:
        env = FlightEnv(cfg)
        obs = env.reset(env_seeds, HOVER)
        log = [obs]
        while not obs.done.all():
            obs = env.step(pd_hover(obs.o))
            log.append(obs)
        return log

    batch = fly(seeds)
    for i in (0, 2):
        alone = fly([seeds[i]])
        assert len(alone) == len(batch)
        for one, many in zip(alone, batch, strict=True):
            np.testing.assert_array_equal(one.s[0], many.s[i])
            np.testing.assert_array_equal(one.o[0], many.o[i])
            assert one.outcome[0] == many.outcome[i]
    again = fly(seeds)
    np.testing.assert_array_equal(again[-1].s, batch[-1].s)
    assert all(Outcome(c) is Outcome.SUCCESS for c in batch[-1].outcome)
    # The same seed starts from the same state and sees the same noise in every domain.
    quiet = FlightEnv(dataclasses.replace(cfg, domain="noise")).reset(seeds, HOVER)
    np.testing.assert_array_equal(quiet.o, batch[0].o)


def test_initial_perturbation_is_uniform_in_the_configured_box() -> None:
    cfg = FlightConfig(noise=NoiseConfig(three_sigma=(0.0,) * 8))
    obs = FlightEnv(cfg).reset(range(400), HOVER)
    dev = obs.x - HOVER
    half = cfg.init_half_width
    assert np.all(np.abs(dev) <= half + 1e-12)
    # Uniform on [-h, h]: mean 0, std h / sqrt(3).
    np.testing.assert_allclose(dev.std(axis=0), half / np.sqrt(3), rtol=0.15)
    np.testing.assert_allclose(dev.mean(axis=0), 0.0, atol=0.15 * half.max())


def test_wind_steps_are_redrawn_every_4_s_with_magnitudes_in_range() -> None:
    cfg = FlightConfig(domain="noise+wind", episode_steps=100)
    env = FlightEnv(cfg)
    obs = env.reset(range(8), HOVER)
    winds = []
    while not obs.done.all():
        obs = env.step(pd_hover(obs.o))
        winds.append(obs.wind)
    assert np.all(obs.outcome == Outcome.SUCCESS)
    w = np.stack(winds, axis=1)  # (8, 100, 3)
    weight = cfg.vehicle.weight
    mag = np.linalg.norm(w, axis=2) / weight
    assert np.all((mag >= 0.15) & (mag <= 0.20))
    changes = np.any(np.diff(w, axis=1) != 0, axis=(0, 2))
    assert list(np.flatnonzero(changes) + 1) == [40, 80]  # 4.0 s = 40 control steps

    rng = np.random.default_rng(0)
    gusts = draw_wind_steps(rng, 20000, (0.15 * weight, 0.20 * weight))
    m = np.linalg.norm(gusts, axis=1) / weight
    assert m.min() >= 0.15 and m.max() <= 0.20
    assert m.mean() == pytest.approx(0.175, abs=1e-3)
    assert m.std() == pytest.approx(0.05 / np.sqrt(12), rel=0.03)
    d = gusts / np.linalg.norm(gusts, axis=1, keepdims=True)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=0.02)
    np.testing.assert_allclose(d.T @ d / len(d), np.eye(3) / 3, atol=0.02)

    wind = WindConfig()
    assert wind.magnitude_range("dr", weight) == pytest.approx((0.02 * weight, 0.22 * weight))
    assert wind.magnitude_range("noise", weight) == (0.0, 0.0)
    calm = FlightEnv(FlightConfig(domain="noise"))
    calm.reset([1], HOVER)
    np.testing.assert_array_equal(calm.step(np.zeros((1, 3))).wind, 0.0)


def test_sensing_noise_has_the_configured_std() -> None:
    cfg = FlightConfig(init_position_xy=0.0, init_position_z=0.0, init_velocity=0.0,
                       init_tilt=0.0)
    env = FlightEnv(cfg)
    obs = env.reset(range(600), HOVER)
    samples = [obs.o - obs.x]
    for _ in range(2):
        obs = env.step(np.zeros((600, 3)))
        samples.append(obs.o - obs.x)
    n = np.concatenate(samples)  # 1800 samples
    np.testing.assert_allclose(n.std(axis=0), cfg.noise.std, rtol=0.1)
    np.testing.assert_allclose(n.mean(axis=0), 0.0, atol=0.2 * cfg.noise.std.max())
    corr = np.corrcoef(n.T)
    assert np.max(np.abs(corr - np.eye(8))) < 0.1
    np.testing.assert_array_equal(obs.o_other, obs.o[:, 3:8])


def test_episode_ends_in_success_and_refuses_further_steps() -> None:
    env = FlightEnv(FlightConfig(**QUIET, episode_steps=5))
    obs = env.reset([0, 1], HOVER)
    for _ in range(5):
        assert not obs.done.any()
        obs = env.step(np.zeros((2, 3)))
    assert obs.done.all() and np.all(obs.outcome == Outcome.SUCCESS)
    assert obs.time == pytest.approx(0.5)
    np.testing.assert_allclose(obs.x, np.tile(HOVER, (2, 1)), atol=1e-12)
    with pytest.raises(ConfigError, match="reset"):
        env.step(np.zeros((2, 3)))


def test_invalid_configuration_is_rejected_with_clear_messages() -> None:
    with pytest.raises(ConfigError, match=r"flight\.domain.*'noise'.*'noise\+wind'.*'dr'"):
        FlightConfig(domain="windy")
    with pytest.raises(ConfigError, match="wind.period"):
        FlightConfig(wind=WindConfig(period=0.25))
    with pytest.raises(ConfigError, match="constraints.position_lower"):
        StateConstraints(position_lower=(0.0, 0.0, 3.5))
    with pytest.raises(ConfigError, match="noise.three_sigma"):
        NoiseConfig(three_sigma=(0.1, 0.1))
    with pytest.raises(ConfigError, match="vehicle.thrust_max_ratio"):
        FlightConfig(vehicle=VehicleParams(thrust_max_ratio=0.9))
    with pytest.raises(ConfigError, match="seeds"):
        FlightEnv().reset([-1], HOVER)
