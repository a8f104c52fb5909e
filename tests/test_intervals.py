"""Confidence intervals of success rates against values computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tubeaug.eval.metrics import confidence_interval, wilson_interval


def test_wilson_interval_matches_the_closed_form() -> None:
    # 20 of 20: lower bound n / (n + z^2) at the 95 % level (z = 1.959964)
    z = 1.959963984540054
    rate, lo, hi = wilson_interval(20, 20)
    assert rate == 1.0 and hi == 1.0 and lo == pytest.approx(20 / (20 + z * z))
    rate, lo, hi = wilson_interval(0, 20)
    assert rate == 0.0 and lo == 0.0 and hi == pytest.approx(z * z / (20 + z * z))
    # 8 of 10 (a textbook value): 0.4902-0.9433
    _, lo, hi = wilson_interval(8, 10)
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_student_t_interval_of_seed_means() -> None:
    mean, lo, hi = confidence_interval(np.array([0.8, 1.0, 0.9]))
    half = 4.302652729911275 * 0.1 / math.sqrt(3)  # t(0.975, 2) * s / sqrt(n)
    assert mean == pytest.approx(0.9) and (lo, hi) == pytest.approx((0.9 - half, 0.9 + half))
    assert confidence_interval(np.array([0.5])) == (0.5, 0.5, 0.5)
    # a success rate's interval stays inside [0, 1]; the mean is the mean
    mean, lo, hi = confidence_interval(np.array([0.9, 1.0, 1.0]), bounds=(0.0, 1.0))
    unclipped = confidence_interval(np.array([0.9, 1.0, 1.0]))
    assert unclipped[2] > 1.0 and hi == 1.0 and (mean, lo) == pytest.approx(unclipped[:2])
