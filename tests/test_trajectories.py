"""The trajectory library: the contract every reference keeps, the circle, waypoint files, the
config that selects a reference, and the feasibility message."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

import tubeaug.trajectories as trajectories_pkg
from tubeaug.configs import from_dict
from tubeaug.errors import ConfigError
from tubeaug.trajectories.base import Trajectory, check_reference_feasible, reference_windows
from tubeaug.trajectories.circle import Circle
from tubeaug.trajectories.config import CircleParams, LemniscateParams, TrajectoryConfig
from tubeaug.trajectories.lemniscate import Lemniscate
from tubeaug.trajectories.waypoints import Waypoints, example_waypoints, read_waypoints_csv

G = 9.81
DT_WINDOW, HORIZON = 0.1, 30  # the MPC's reference windows: N + 1 = 31 states at 0.1 s


def _two_points() -> Waypoints:
    return Waypoints(times=(0.0, 4.0), positions=((0.0, 0.0, 1.5), (2.0, -1.0, 2.0)))


# One example per trajectory class (the contract test fails for a class missing here), plus
# variants exercising non-default options.
EXAMPLES: dict[str, list[Callable[[], Trajectory]]] = {
    "Lemniscate": [Lemniscate, lambda: Lemniscate(a=3.0, b=1.0, ramp=1.0, duration=12.0)],
    "Circle": [Circle, lambda: Circle(radius=1.0, speed=1.5, height=2.0, centre=(1.0, -0.5),
                                      direction="cw", start_angle=2.0, ramp=1.5, duration=9.0)],
    "Waypoints": [lambda: Waypoints.from_csv(example_waypoints()), _two_points],
}


def _trajectory_classes() -> dict[str, type]:
    """Every class in tubeaug.trajectories.* with ``states`` and ``duration`` (not the protocol)."""
    found = {}
    for info in pkgutil.iter_modules(trajectories_pkg.__path__):
        module = importlib.import_module(f"{trajectories_pkg.__name__}.{info.name}")
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if (cls.__module__ == module.__name__ and callable(getattr(cls, "states", None))
                    and hasattr(cls, "duration") and not getattr(cls, "_is_protocol", False)):
                found[name] = cls
    return found


def _examples() -> list:
    return [pytest.param(make, id=f"{name}-{i}")
            for name, makes in EXAMPLES.items() for i, make in enumerate(makes)]


def test_every_trajectory_class_has_a_contract_example() -> None:
    found = _trajectory_classes()
    assert {"Lemniscate", "Circle", "Waypoints"} <= set(found)
    assert set(found) <= set(EXAMPLES), f"add contract examples for {set(found) - set(EXAMPLES)}"
    for name, makes in EXAMPLES.items():
        assert all(type(make()) is found[name] for make in makes)


@pytest.mark.parametrize("make", _examples())
def test_trajectory_contract(make: Callable[[], Trajectory]) -> None:
    traj = make()
    assert isinstance(traj, Trajectory) and traj.duration > 0
    g = traj.gravity  # type: ignore[attr-defined]
    # shapes: scalar -> (8,), (n,) -> (n, 8), (a, b) -> (a, b, 8), elementwise
    assert traj.states(np.float64(1.0)).shape == (8,)
    grid = np.linspace(0.0, traj.duration, 12).reshape(3, 4)
    x_grid = traj.states(grid)
    assert x_grid.shape == (3, 4, 8)
    np.testing.assert_allclose(x_grid[1, 2], traj.states(np.array(grid[1, 2])), atol=1e-12)
    # defined from 0 to past the end of the last reference window, on a 1 ms grid
    h = 1e-3
    t_end = traj.duration + (HORIZON + 5) * DT_WINDOW
    t = np.arange(0.0, t_end, h)
    x = traj.states(t)
    assert x.shape == (t.size, 8) and np.isfinite(x).all()
    # starts at rest, level (hover)
    np.testing.assert_allclose(x[0, 3:], 0.0, atol=1e-12)
    # continuous: the largest step-to-step change shrinks with the step (a jump would not)
    fine = traj.states(np.arange(0.0, t_end, h / 10))
    jumps, fine_jumps = (np.abs(np.diff(a, axis=0)).max(axis=0) for a in (x, fine))
    assert (fine_jumps <= 0.2 * jumps + 1e-12).all(), (jumps, fine_jumps)
    # v = dp/dt and tilt = flatness of the numerical acceleration (central differences)
    dp = np.gradient(x[:, 0:3], t, axis=0)
    np.testing.assert_allclose(dp[1:-1], x[1:-1, 3:6], atol=1e-4)
    acc = np.gradient(x[:, 3:6], t, axis=0)
    np.testing.assert_allclose(x[2:-2, 7], acc[2:-2, 0] / g, atol=1e-4)
    np.testing.assert_allclose(x[2:-2, 6], -acc[2:-2, 1] / g, atol=1e-4)
    # the windows of a whole episode are defined
    n_steps = int(round(traj.duration / DT_WINDOW)) + 1
    windows = reference_windows(traj, DT_WINDOW, HORIZON, n_steps)
    assert windows.shape == (n_steps, HORIZON + 1, 8) and np.isfinite(windows).all()


# --- circle ----------------------------------------------------------------------------------

def test_circle_radius_height_constant_speed_and_tilt_after_the_ramp() -> None:
    c = Circle(radius=1.2, speed=1.8, height=1.7, centre=(0.5, -0.3), ramp=2.0)
    x = c.states(np.arange(c.ramp, 40.0, 0.01))
    rel = x[:, :2] - np.array(c.centre)
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 1.2, atol=1e-12)
    np.testing.assert_allclose(x[:, 2], 1.7, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(x[:, 3:6], axis=1), 1.8, atol=1e-12)
    np.testing.assert_allclose(x[:, 5], 0.0, atol=1e-12)
    # centripetal acceleration speed^2 / r, so |tilt| = speed^2 / (r g), pointing to the centre
    np.testing.assert_allclose(np.hypot(x[:, 6], x[:, 7]), 1.8**2 / (1.2 * G), atol=1e-12)
    acc = np.stack([x[:, 7] * G, -x[:, 6] * G], axis=1)
    assert (np.einsum("ij,ij->i", acc, rel) < 0).all()
    # speed rises monotonically from rest during the ramp, never exceeding the cruise speed
    ramp = np.linalg.norm(c.states(np.arange(0.0, c.ramp, 0.01))[:, 3:5], axis=1)
    assert ramp[0] == 0.0 and (np.diff(ramp) >= 0).all() and ramp.max() <= 1.8


def test_circle_start_point_and_direction() -> None:
    for direction, sign in (("ccw", 1.0), ("cw", -1.0)):
        c = Circle(radius=2.0, centre=(1.0, 0.5), start_angle=np.pi / 2, direction=direction)
        np.testing.assert_allclose(c.states(np.array(0.0))[:3], [1.0, 2.5, c.height],
                                   atol=1e-12)
        x = c.states(np.arange(0.0, 20.0, 0.1))
        rel = x[:, :2] - np.array(c.centre)
        spin = rel[:, 0] * x[:, 4] - rel[:, 1] * x[:, 3]  # z of r x v
        assert (sign * spin[1:] > 0).all()
        assert c.omega == pytest.approx(sign * c.speed / c.radius)


def test_circle_defaults_and_bad_values() -> None:
    c = Circle()
    assert (c.radius, c.speed, c.height, c.centre, c.direction) == (1.5, 2.0, 1.5, (0.0, 0.0),
                                                                   "ccw")
    for kwargs, name in (({"radius": 0.0}, "radius"), ({"speed": -1.0}, "speed"),
                         ({"direction": "up"}, "direction"), ({"centre": (1.0,)}, "centre"),
                         ({"ramp": -1.0}, "ramp"), ({"duration": 0.0}, "duration"),
                         ({"height": float("nan")}, "height")):
        with pytest.raises(ConfigError, match=f"circle.{name}"):
            Circle(**kwargs)


# --- waypoints ------------------------------------------------------------------------------

def test_waypoints_pass_through_each_waypoint_at_rest_at_both_ends_and_hold() -> None:
    w = Waypoints.from_csv(example_waypoints("square"))
    times, points = np.array(w.times), np.array(w.positions)
    x = w.states(times)
    np.testing.assert_allclose(x[:, :3], points, atol=1e-9)
    for t in (times[0], times[-1]):  # zero velocity and acceleration (tilt) at the ends
        np.testing.assert_allclose(w.states(np.array(t))[3:], 0.0, atol=1e-9)
    assert w.duration == times[-1]
    after = w.states(times[-1] + np.array([1e-3, 0.5, 3.1, 100.0]))
    np.testing.assert_allclose(after, np.tile(np.r_[points[-1], np.zeros(5)], (4, 1)),
                               atol=1e-12)


def test_waypoint_spline_velocity_and_acceleration_are_continuous_at_the_waypoints() -> None:
    w = Waypoints.from_csv(example_waypoints("square"))
    inner = np.array(w.times[1:-1])
    eps = 1e-7
    left, right = w.states(inner - eps), w.states(inner + eps)
    np.testing.assert_allclose(left, right, atol=1e-5)  # velocity and tilt = acceleration / g
    # one derivative further (jerk ~ tilt rate) is continuous too: a quintic spline is C4
    h = 1e-5
    rate = lambda t: (w.states(t + h)[:, 6:] - w.states(t - h)[:, 6:]) / (2 * h)  # noqa: E731
    np.testing.assert_allclose(rate(inner - 3 * h), rate(inner + 3 * h), atol=1e-3)


def test_two_waypoints_are_the_rest_to_rest_minimum_jerk_move() -> None:
    w = _two_points()
    start, end = np.array(w.positions[0]), np.array(w.positions[1])
    np.testing.assert_allclose(w.states(np.array(2.0))[:3], (start + end) / 2, atol=1e-12)
    # peak speed of the quintic 10u^3 - 15u^4 + 6u^5 is 15/8 of the mean speed, at mid-time
    speed = np.linalg.norm(w.states(np.linspace(0, 4, 4001))[:, 3:6], axis=1)
    assert speed.max() == pytest.approx(15 / 8 * np.linalg.norm(end - start) / 4.0, rel=1e-9)


def _csv(tmp_path: Path, text: str, name: str = "wp.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD = "t,x,y,z\n0,0,0,1.5\n2,1,0,1.5\n4,1,1,1.5\n"


def test_waypoint_csv_reads_and_tolerates_spaces_and_blank_lines(tmp_path: Path) -> None:
    path = _csv(tmp_path, " t, x ,y,z\n0, 0, 0, 1.5\n\n2,1,0,1.5\n4,1,1,1.5\n\n")
    times, positions = read_waypoints_csv(path)
    assert times == (0.0, 2.0, 4.0) and positions[2] == (1.0, 1.0, 1.5)
    assert Waypoints.from_csv(path, gravity=9.0).gravity == 9.0


@pytest.mark.parametrize(("text", "where", "reason"), [
    ("", "", "empty file"),
    ("time,x,y,z\n0,0,0,1.5\n2,1,0,1.5\n", ", line 1", "expected the header t,x,y,z"),
    ("0,0,0,1.5\n2,1,0,1.5\n", ", line 1", "expected the header t,x,y,z"),
    ("t,x,y\n0,0,0\n2,1,0\n", ", line 1", "expected the header t,x,y,z"),
    ("t,x,y,z\n0,0,0,1.5\n2,1,abc,1.5\n", ", row 2 (line 3)", "y must be a number, got 'abc'"),
    ("t,x,y,z\n0,0,0,1.5\n2,1,0\n", ", row 2 (line 3)", "expected 4 values"),
    ("t,x,y,z\n0,0,0,1.5\n2,1,0,nan\n", ", row 2 (line 3)", "z must be a finite number"),
    ("t,x,y,z\n0,0,0,1.5\n2,1,0,1.5\n2,2,0,1.5\n", ", row 3 (line 4)", "strictly increase"),
    ("t,x,y,z\n0,0,0,1.5\n3,1,0,1.5\n2,2,0,1.5\n", ", row 3 (line 4)", "strictly increase"),
    ("t,x,y,z\n0,0,0,1.5\n", ", row 1 (line 2)", "at least 2 waypoints"),
    ("t,x,y,z\n", "", "at least 2 waypoints"),
    ("t,x,y,z\n0.5,0,0,1.5\n2,1,0,1.5\n", ", row 1 (line 2)", "first waypoint's time must be 0"),
])
def test_waypoint_csv_errors_name_the_file_and_the_row(tmp_path: Path, text: str, where: str,
                                                       reason: str) -> None:
    path = _csv(tmp_path, text)
    with pytest.raises(ConfigError, match=re.escape(f"{path}{where}: ") + ".*"
                       + re.escape(reason)):
        Waypoints.from_csv(path)


def test_missing_waypoint_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=re.escape(f"{tmp_path / 'none.csv'}: waypoint file "
                                                    "not found")):
        read_waypoints_csv(tmp_path / "none.csv")
    with pytest.raises(ConfigError, match="available: square"):
        example_waypoints("nope")


def test_waypoints_built_directly_are_validated() -> None:
    with pytest.raises(ConfigError, match=r"waypoints\[1\].*strictly increase"):
        Waypoints(times=(0.0, 0.0), positions=((0, 0, 1), (1, 0, 1)))
    with pytest.raises(ConfigError, match="waypoints.positions"):
        Waypoints(times=(0.0, 1.0), positions=((0, 0, 1),))
    w = Waypoints(times=[0, 1], positions=[[0, 0, 1], [1, 0, 1]])  # type: ignore[arg-type]
    assert w.times == (0.0, 1.0) and w == _copy(w) and hash(w) == hash(_copy(w))


def _copy(w: Waypoints) -> Waypoints:
    return Waypoints(times=w.times, positions=w.positions, gravity=w.gravity)


# --- config ---------------------------------------------------------------------------------

def test_default_config_is_the_papers_figure_eight_bit_for_bit() -> None:
    cfg = TrajectoryConfig()
    traj = cfg.build(G)
    assert traj == Lemniscate()
    t = np.arange(0.0, 35.0, 0.1)
    assert np.array_equal(traj.states(t), Lemniscate().states(t))
    assert cfg.duration == 30.0 and cfg.episode_steps(0.1) == 300
    assert LemniscateParams() == LemniscateParams(a=4.0, b=2.0, height=1.5, peak_speed=3.5,
                                                  duration=30.0, ramp=3.0)


def test_config_loads_every_kind_from_a_mapping(tmp_path: Path) -> None:
    text = """
kind: circle
circle: {radius: 1.2, speed: 1.5, centre: [1.0, -0.5], direction: cw, duration: 20}
lemniscate: {peak_speed: 3.0}
"""
    cfg = from_dict(TrajectoryConfig, yaml.safe_load(text), "trajectory")
    assert cfg.circle.centre == (1.0, -0.5) and isinstance(cfg.circle.centre, tuple)
    circle = cfg.build(9.0)
    assert circle == Circle(radius=1.2, speed=1.5, centre=(1.0, -0.5), direction="cw",
                            duration=20.0, gravity=9.0)
    assert cfg.episode_steps(0.1) == 200
    lem = from_dict(TrajectoryConfig, {"lemniscate": {"peak_speed": 3.0, "b": 1.5}}).build(G)
    assert lem == Lemniscate(peak_speed=3.0, b=1.5)
    path = _csv(tmp_path, "t,x,y,z\n0,0,0,1.5\n12.35,1,0,1.5\n")
    cfg = from_dict(TrajectoryConfig, {"kind": "waypoints", "waypoints": str(path)})
    assert cfg.waypoints == path and isinstance(cfg.build(G), Waypoints)
    assert cfg.duration == 12.35 and cfg.episode_steps(0.1) == 124  # covers the whole reference
    shipped = TrajectoryConfig(kind="waypoints", waypoints=example_waypoints())
    assert shipped.episode_steps(0.1) == round(shipped.duration / 0.1)


@pytest.mark.parametrize(("data", "match"), [
    ({"kind": "spiral"}, "trajectory.kind: must be one of lemniscate, circle, waypoints"),
    ({"kind": "waypoints"}, "trajectory.waypoints: kind 'waypoints' needs a waypoint CSV"),
    ({"waypoints": "a.csv"}, "trajectory.waypoints: a waypoint file is set but kind is"),
    ({"kind": "waypoints", "waypoints": "no/such.csv"}, "no/such.csv: waypoint file not found"),
    ({"circle": {"radius": -1.0}}, "trajectory.circle.radius: must be a positive"),
    ({"circle": {"direction": "up"}}, "trajectory.circle.direction"),
    ({"circle": {"radiuss": 1.0}}, "trajectory.circle.radiuss: unknown field"),
    ({"lemniscate": {"peak_speed": "fast"}}, "trajectory.lemniscate.peak_speed: must be a number"),
    ({"lemniscate": {"a": 0.0}}, "trajectory.lemniscate.a: must be positive"),
])
def test_config_errors_name_the_field(data: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(match)):
        from_dict(TrajectoryConfig, data, "trajectory")


def test_config_params_share_the_trajectories_defaults() -> None:
    assert CircleParams().build(G) == Circle()
    assert LemniscateParams().build(G) == Lemniscate()
    with pytest.raises(ConfigError, match="dt"):
        TrajectoryConfig().episode_steps(0.0)


# --- feasibility check ----------------------------------------------------------------------

def test_feasibility_message_says_where_what_and_by_how_much() -> None:
    traj = Circle(radius=1.5, speed=2.0)  # |y| reaches 1.5 m
    windows = reference_windows(traj, 0.1, 30, 300)
    lo = np.array([-4.0, -1.4, 0.5, -4.5, -4.5, -4.5, -0.6, -0.6])
    hi = np.array([4.0, 1.4, 3.0, 4.5, 4.5, 4.5, 0.6, 0.6])
    with pytest.raises(ConfigError) as err:
        check_reference_feasible(windows, lo, hi, field="expert.reference", dt=0.1)
    msg = str(err.value)
    # the first state outside the box, on the step grid
    flat = traj.states(np.arange(330) * 0.1)
    k = int(np.flatnonzero(np.abs(flat[:, 1]) > 1.4)[0])
    x = flat[k]
    side = "below the lower bound -1.400" if x[1] < 0 else "above the upper bound 1.400"
    assert msg.startswith("expert.reference: ")
    assert f"on y: value {x[1]:.3f} {side} by {abs(x[1]) - 1.4:.3f} m" in msg
    assert f"first at t = {k * 0.1:.2f} s (step {k})" in msg
    assert f"(x, y, z) = ({x[0]:.3f}, {x[1]:.3f}, {x[2]:.3f}) m" in msg
    n_bad = int((np.abs(flat[:, 1]) > 1.4).sum())
    assert f"{n_bad} of 330 reference states leave the box" in msg
    assert "at most y by 0.100 m" in msg
    # without dt it reports steps; a single state vector works too
    with pytest.raises(ConfigError, match=rf"first at step {k} where"):
        check_reference_feasible(windows, lo, hi)
    with pytest.raises(ConfigError, match="1 of 1 reference states"):
        check_reference_feasible(flat[k], lo, hi)
    check_reference_feasible(windows, lo - 1.0, hi + 1.0)


def test_shipped_references_fit_the_experts_tightened_constraints_with_margin() -> None:
    from tubeaug.envs.task import build_task

    x_bar = build_task().design.X_bar
    margin = np.array([0.3, 0.3, 0.3, 0.5, 0.5, 0.5, 0.05, 0.05])  # m, m/s, rad
    for traj in (TrajectoryConfig(kind="circle").build(G),
                 TrajectoryConfig(kind="waypoints", waypoints=example_waypoints()).build(G)):
        steps = int(round(traj.duration / 0.1)) + 1
        windows = reference_windows(traj, 0.1, 30, steps)
        check_reference_feasible(windows, x_bar.lower + margin, x_bar.upper - margin)
