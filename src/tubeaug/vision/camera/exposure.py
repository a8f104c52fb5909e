"""Auto-exposure: a first-order feedback loop on the mean linear signal, state per episode.

Each frame k measures m_k, the mean linear signal as a fraction of full scale (before the
response curve, :func:`tubeaug.vision.camera.sensor.read_out`). The loop drives the product
b = t_e g (exposure time x analogue gain) [s] in the log domain:

    log b_{k+1} = log b_k + alpha (log target - log m_k),  alpha = 1 - exp(-dt / tau)

For a scene whose signal is proportional to b (unsaturated, linear), the log error
log(m_k / target) then decays as exp(-k dt / tau): a first-order lag of time constant tau, exact
at any frame interval dt. b is split with exposure first (less noise), then gain:
t_e = clip(b / g_min, t_min, t_max), g = clip(b / t_e, g_min, g_max). The measured mean is
floored at half a DN so that a black frame raises the exposure instead of dividing by zero.
"""

from __future__ import annotations

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.sensor import AutoExposureConfig


class AutoExposure:
    """Exposure and gain of B episodes' cameras, updated frame by frame.

    Attributes:
        exposure_s: (B,) current exposure times [s].
        gain: (B,) current analogue gains.
    """

    def __init__(self, config: AutoExposureConfig, exposure_s: float, gain: float, n: int,
                 dn_max: int) -> None:
        """B = ``n`` episodes starting at ``exposure_s`` [s] and ``gain``; ``dn_max`` the ADC's
        full scale [DN]."""
        require(n > 0, "episodes", f"must be positive, got {n}")
        self.config = config
        self.floor = 0.5 / dn_max
        self.exposure_s = np.full(n, float(exposure_s))
        self.gain = np.full(n, float(gain))

    def update(self, mean: np.ndarray, dt_s: float, rows: np.ndarray | None = None) -> None:
        """Move exposure and gain after frames of mean linear signal ``mean`` (one per row of
        ``rows``, default all B), ``dt_s`` [s] before the next frame; nothing when the loop is
        disabled."""
        cfg = self.config
        if not cfg.enabled:
            return
        require(dt_s > 0, "dt_s", f"must be positive, got {dt_s}")
        alpha = 1.0 - np.exp(-dt_s / cfg.time_constant_s)
        idx = slice(None) if rows is None else np.asarray(rows, dtype=int)
        m = np.maximum(np.asarray(mean, dtype=float), self.floor)
        log_b = (np.log(self.exposure_s[idx] * self.gain[idx])
                 + alpha * (np.log(cfg.target_mean) - np.log(m)))
        b = np.exp(log_b)
        t = np.clip(b / cfg.gain_min, cfg.exposure_min_s, cfg.exposure_max_s)
        self.exposure_s[idx] = t
        self.gain[idx] = np.clip(b / t, cfg.gain_min, cfg.gain_max)
