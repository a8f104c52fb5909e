"""The commands without a config file build their task one way: :func:`task_config`, the same
reference choice as the ``--trajectory`` shortcut of a loaded config
(:meth:`TaskConfig.with_trajectory`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

import tubeaug.envs.task as task_module
from tubeaug.cli import main
from tubeaug.configs import PRESET_DIR
from tubeaug.envs.task import TaskConfig, task_config
from tubeaug.errors import ConfigError
from tubeaug.trajectories.config import TrajectoryConfig

SQUARE = str(PRESET_DIR / "trajectories" / "square.csv")


@pytest.mark.parametrize("choice", ["lemniscate", "circle", SQUARE])
def test_task_config_is_the_hand_built_task(choice: str) -> None:
    expert = dataclasses.replace(TaskConfig().expert, tube_method="empirical",
                                 empirical_episodes=7)
    assert task_config(choice, tube_method="empirical", empirical_episodes=7) == TaskConfig(
        trajectory=TrajectoryConfig().choose(choice), expert=expert)
    assert task_config(choice) == TaskConfig(trajectory=TrajectoryConfig().choose(choice))


def test_with_trajectory_changes_only_the_reference() -> None:
    task = task_config("circle", tube_method="support")
    flown = task.with_trajectory(SQUARE)
    assert flown.trajectory.kind == "waypoints" and flown.trajectory.waypoints == Path(SQUARE)
    assert dataclasses.replace(flown, trajectory=task.trajectory) == task


def test_an_unknown_expert_field_or_reference_is_refused() -> None:
    with pytest.raises(ConfigError) as info:
        task_config("lemniscate", tube_methd="support")
    assert info.value.field == "expert.tube_methd"
    with pytest.raises(ConfigError, match="trajectory: must be 'lemniscate', 'circle'"):
        task_config("spiral")


@pytest.mark.parametrize("argv, expected", [
    (["expert", "--trajectory", "circle", "--tube", "support"],
     ("circle", {"tube_method": "support"})),
    (["tube-coverage", "--trajectory", "circle", "--tube", "empirical",
      "--calibration-episodes", "5"],
     ("circle", {"tube_method": "empirical", "empirical_episodes": 5})),
    (["sample-coverage", "--trajectory", SQUARE], (SQUARE, {})),
    (["replay", "--out", "x.mp4", "--trajectory", "circle"], ("circle", {})),
    (["reconstruct", "--out", "rec", "--trajectory", "circle"], ("circle", {})),
])
def test_each_command_builds_its_task_through_task_config(
        argv: list[str], expected: tuple[str, dict[str, Any]],
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    calls: list[tuple[str, dict[str, Any]]] = []

    def probe(trajectory: str = "lemniscate", **expert: Any) -> TaskConfig:
        calls.append((trajectory, expert))
        raise ConfigError("probe", "stop before the work")

    monkeypatch.setattr(task_module, "task_config", probe)
    assert main(argv) == 2
    assert calls == [expected]
    assert capsys.readouterr().err == "tubeaug: error: probe: stop before the work\n"


def test_a_bad_reference_is_one_line_before_any_work(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["expert", "--trajectory", "spiral"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "trajectory: must be 'lemniscate'" in err


def test_the_trajectory_shortcut_of_a_loaded_config_chooses_the_same_reference() -> None:
    from tubeaug.cli import TRAJECTORY_HELP, _with_trajectory
    from tubeaug.configs import Shortcut, config_cli
    from tubeaug.experiments.learn import LearnConfig

    shortcut = Shortcut("--trajectory", TRAJECTORY_HELP, _with_trajectory)
    for choice in ("circle", SQUARE):
        cfg, _ = config_cli(LearnConfig, "learn", ["--trajectory", choice], "tubeaug learn", "",
                            [shortcut])
        assert cfg.task == task_config(choice)  # the quick preset keeps the default task
