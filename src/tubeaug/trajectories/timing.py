"""Time scaling shared by the periodic references: a smooth start from hover."""

from __future__ import annotations

import numpy as np


def quintic_ramp(t: np.ndarray, t_ramp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time scaling s(t) with s'(t) a quintic smoothstep from 0 to 1 over [0, t_ramp].

    A reference p(s) flown at unit parameter rate after the ramp starts at rest: s'(0) = 0, and
    s''(0) = s''(t_ramp) = 0, so acceleration (hence the flat tilt) is continuous. After the ramp
    s(t) = t - t_ramp / 2.

    Args:
        t: times (...) [s], t >= 0.
        t_ramp: ramp duration [s]; 0 means no ramp (s = t).

    Returns:
        s [s], s' [-], s'' [1/s], each the shape of t.
    """
    if t_ramp <= 0:
        return t.astype(float), np.ones_like(t, dtype=float), np.zeros_like(t, dtype=float)
    u = np.clip(t / t_ramp, 0.0, 1.0)
    sdot = 10 * u**3 - 15 * u**4 + 6 * u**5
    sddot = np.where(t < t_ramp, (30 * u**2 - 60 * u**3 + 30 * u**4) / t_ramp, 0.0)
    s_in = t_ramp * (2.5 * u**4 - 3 * u**5 + u**6)
    s = np.where(t < t_ramp, s_in, 0.5 * t_ramp + (t - t_ramp))
    return s, sdot, sddot
