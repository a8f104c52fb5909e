"""The paper's figure-eight (lemniscate) with a smooth start ramp from hover."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tubeaug.errors import require
from tubeaug.trajectories.timing import quintic_ramp


@dataclass(frozen=True)
class Lemniscate:
    """p(s) = [a sin(w s), b sin(2 w s), h], s(t) ramped from hover over ``ramp`` seconds.

    The angular rate w is chosen so that the peak speed (reached at the crossing) is
    ``peak_speed``: |p'(0)| = w sqrt(a^2 + 4 b^2). Velocity and tilt follow from differential
    flatness of the linear model: pitch = a_x / g, roll = -a_y / g.

    Attributes:
        a: half-length along x [m].
        b: half-width along y [m].
        height: flight height [m].
        peak_speed: speed at the crossing [m/s].
        duration: episode length [s].
        ramp: duration of the start ramp [s].
        gravity: g [m/s^2] for the tilt of the reference.
    """

    a: float = 4.0
    b: float = 2.0
    height: float = 1.5
    peak_speed: float = 3.5
    duration: float = 30.0
    ramp: float = 3.0
    gravity: float = 9.81

    def __post_init__(self) -> None:
        require(self.a > 0, "trajectory.a", f"must be positive, got {self.a}")
        require(self.b > 0, "trajectory.b", f"must be positive, got {self.b}")
        require(self.peak_speed > 0, "trajectory.peak_speed", "must be positive")
        require(self.duration > 0, "trajectory.duration", "must be positive")
        require(self.ramp >= 0, "trajectory.ramp", "must be >= 0")

    @property
    def omega(self) -> float:
        """Angular rate of the figure-eight parameter [rad/s]."""
        return self.peak_speed / float(np.hypot(self.a, 2 * self.b))

    def states(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        s, sd, sdd = quintic_ramp(t, self.ramp)
        w, a, b = self.omega, self.a, self.b
        p = np.stack([a * np.sin(w * s), b * np.sin(2 * w * s), np.full_like(s, self.height)], -1)
        dp = np.stack([a * w * np.cos(w * s), 2 * b * w * np.cos(2 * w * s), np.zeros_like(s)], -1)
        ddp = np.stack(
            [-a * w**2 * np.sin(w * s), -4 * b * w**2 * np.sin(2 * w * s), np.zeros_like(s)], -1
        )
        v = dp * sd[..., None]
        acc = ddp * (sd**2)[..., None] + dp * sdd[..., None]
        roll = -acc[..., 1] / self.gravity
        pitch = acc[..., 0] / self.gravity
        return np.concatenate([p, v, roll[..., None], pitch[..., None]], axis=-1)
