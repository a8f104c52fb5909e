"""The identified tilt time constant against the nonlinear loop and a hand-computed value."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from tubeaug.dynamics.identification import (
    first_order_response,
    fit_time_constant,
    identify_tilt_time_constant,
    tilt_step_responses,
)
from tubeaug.dynamics.linear import discrete_hover_model
from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import AttitudeConfig
from tubeaug.errors import ConfigError


def test_first_order_model_predicts_the_nonlinear_step_responses() -> None:
    """Roll and pitch steps of 0.1 and 0.2 rad: with the fitted tau, 1 - exp(-t/tau) stays within
    14 % of the step (max) and 5 % (RMS) of the nonlinear response over 1 s. The residual is the
    S-shape of the second-order loop, the model uncertainty the expert's tube absorbs."""
    t, y = tilt_step_responses(amplitudes=(0.1, 0.2), duration=1.0)
    tau = fit_time_constant(t, y)
    assert tau == pytest.approx(identify_tilt_time_constant())
    assert 0.1 <= tau <= 0.2
    err = y - first_order_response(t, tau)
    assert np.max(np.abs(err)) < 0.14
    assert np.sqrt(np.mean(err**2)) < 0.05
    # Small-angle behaviour: the normalised responses of both amplitudes nearly coincide.
    assert np.max(np.abs(y[0] - y[1])) < 0.01
    # No overshoot and zero steady-state error (critically damped default gains).
    assert np.max(y) < 1.0 + 1e-3
    np.testing.assert_allclose(y[:, -1], 1.0, atol=1e-3)
    # The linear model built from tau reproduces the fitted exponential at the control period.
    model = discrete_hover_model(VehicleParams(), tau, dt=0.1)
    assert model.A[6, 6] == pytest.approx(np.exp(-0.1 / tau))


@pytest.mark.parametrize("method", ["lsq", "rise63"])
def test_identified_tau_matches_the_hand_computed_critically_damped_loop(method: str) -> None:
    """With the attitude loop run at 1 kHz and a 0.01 rad step, every axis is the linear
    critically damped loop e'' + 2 w e' + w^2 e = 0, whose unit step response is
    1 - (1 + w t) e^{-w t}. Its 63.2 % rise time is x/w with (1 + x) e^{-x} = e^{-1}
    (x = 2.1462); its least-squares first-order fit is computed from the formula."""
    wn = 15.0
    att = AttitudeConfig(natural_frequency=(wn, wn, 10.0), damping=(1.0, 1.0, 1.0))
    tau = identify_tilt_time_constant(None, att, physics_dt=0.001, control_dt=0.001,
                                      amplitudes=(0.01,), duration=1.0, method=method)
    t = np.arange(1, 1001) * 0.001
    analytic = 1.0 - (1.0 + wn * t) * np.exp(-wn * t)
    if method == "rise63":
        x63 = brentq(lambda x: (1 + x) * np.exp(-x) - np.exp(-1.0), 1.0, 3.0)
        expected = x63 / wn
        assert expected == pytest.approx(0.14308, abs=1e-5)
    else:
        expected = fit_time_constant(t, analytic, "lsq")
    assert tau == pytest.approx(expected, rel=0.01)


def test_fit_recovers_an_exact_exponential_and_rejects_bad_input() -> None:
    t = np.linspace(0.005, 1.0, 200)
    y = first_order_response(t, 0.17)
    assert fit_time_constant(t, y, "lsq") == pytest.approx(0.17, rel=1e-6)
    assert fit_time_constant(t, y, "rise63") == pytest.approx(0.17, rel=1e-3)
    with pytest.raises(ConfigError, match="identification.method"):
        fit_time_constant(t, y, "bogus")
    with pytest.raises(ConfigError, match="identification.amplitudes"):
        tilt_step_responses(amplitudes=(0.7,))
