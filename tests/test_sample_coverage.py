"""How much of the flown states lie in the region VSA samples around one demonstration.

Facts checked: the counts of the scaled boxes on constructed deviations (a deviation inside
at one scale and out at a smaller one); a larger box never holds fewer steps; the committed record
(docs/results/sample-coverage) is reproduced, flight for flight, by its first flights flown
again, and its table is the one in docs/results.md; bad input is refused before any flight.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import short_task

from tubeaug.cli import main
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError
from tubeaug.experiments.sample_coverage import (
    SampleCoverageReport,
    markdown,
    measure_sample_coverage,
    scale_coverage,
)
from tubeaug.io import read_json

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "results" / "sample-coverage" / "coverage.json"


def test_a_scaled_box_counts_the_deviations_it_holds() -> None:
    hw = np.ones(8)
    dev = np.zeros((4, 8))
    dev[1, 0] = 0.9   # inside at every scale
    dev[2, 6] = 1.2   # out of Z, inside 1.25 Z
    dev[3, 3] = -1.4  # out of Z and 1.25 Z, inside 1.5 Z
    episode = np.array([0, 0, 1, 1])
    counts = {s: scale_coverage(dev, hw, episode, s) for s in (1.0, 1.25, 1.5)}
    assert [counts[s].steps_any_out for s in (1.0, 1.25, 1.5)] == [2, 1, 0]
    assert counts[1.0].episode_fraction_any_out == (0.0, 1.0)
    roll = next(c for c in counts[1.0].components if c.name == "roll")
    assert roll.steps_out == 1 and roll.worst_ratio == pytest.approx(1.2)
    assert counts[1.25].components[3].worst_ratio == pytest.approx(1.4 / 1.25)


def test_a_larger_box_holds_every_step_a_smaller_one_holds() -> None:
    task = short_task(3.0)
    report = measure_sample_coverage(task, (0.0, 0.25), (1.0, 1.5), episodes=2)
    for level in report.levels:
        assert level.successes == level.episodes == 2 and level.steps == 2 * 30
        small, large = level.scales
        assert large.steps_any_out <= small.steps_any_out
        for a, b in zip(small.components, large.components, strict=True):
            assert b.steps_out <= a.steps_out and b.half_width == pytest.approx(1.5 * a.half_width)


def test_the_committed_record_reproduces_flight_for_flight_and_is_the_docs_table() -> None:
    committed = read_json(RECORD, SampleCoverageReport)
    task = build_task(TaskConfig())
    winds = (0.0, 0.25)
    again = measure_sample_coverage(task, winds, [s.scale for s in committed.levels[0].scales],
                                    episodes=3)
    for w in winds:
        for s_new in again.levels[winds.index(w)].scales:
            s_old = committed.get(w, s_new.scale)
            assert s_new.episode_fraction_any_out == s_old.episode_fraction_any_out[:3]
    assert markdown(committed) in (ROOT / "docs" / "results.md").read_text()


@pytest.mark.parametrize(("args", "field"), [
    (["--scales", "0"], "scales"),
    (["--wind", "5"], "levels.wind"),
    (["--episodes", "0"], "episodes"),
])
def test_bad_input_is_refused_naming_the_field(args, field, capsys) -> None:
    assert main(["sample-coverage", *args]) != 0
    assert field in capsys.readouterr().err


def test_measure_refuses_no_levels() -> None:
    with pytest.raises(ConfigError, match="wind"):
        measure_sample_coverage(short_task(1.0), (), (1.0,))
