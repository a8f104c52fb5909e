"""A horizontal circle at constant speed with a smooth start ramp from hover."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from tubeaug.errors import require
from tubeaug.trajectories.timing import quintic_ramp

DIRECTIONS = ("ccw", "cw")


@dataclass(frozen=True)
class Circle:
    """p(s) = [cx + r cos(phi(s)), cy + r sin(phi(s)), h], phi(s) = phi0 +- (speed / r) s.

    The parameter s(t) is ramped from hover over ``ramp`` seconds (the quintic time scaling of
    the figure-eight), so the reference starts at rest at angle ``start_angle`` and flies at
    ``speed`` from ``ramp`` on. Velocity and tilt follow from differential flatness of the
    linear hover model: pitch = a_x / g, roll = -a_y / g; at constant speed the acceleration is
    the centripetal speed^2 / r, so the tilt magnitude is speed^2 / (r g).

    Attributes:
        radius: r [m].
        speed: speed along the circle after the ramp [m/s].
        height: flight height z [m] (world frame, z up).
        centre: (cx, cy), the circle's centre in the world frame [m].
        direction: "ccw" (counter-clockwise seen from above, z up) or "cw".
        start_angle: phi0, angle of the start point about the centre from the +x axis [rad].
        duration: episode length [s].
        ramp: duration of the start ramp [s].
        gravity: g [m/s^2] for the tilt of the reference.
    """

    radius: float = 1.5
    speed: float = 2.0
    height: float = 1.5
    centre: tuple[float, float] = (0.0, 0.0)
    direction: str = "ccw"
    start_angle: float = 0.0
    duration: float = 30.0
    ramp: float = 3.0
    gravity: float = 9.81

    def __post_init__(self) -> None:
        require(_finite(self.radius) and self.radius > 0, "circle.radius",
                f"must be a positive length [m], got {self.radius}")
        require(_finite(self.speed) and self.speed > 0, "circle.speed",
                f"must be a positive speed [m/s], got {self.speed}")
        require(_finite(self.height), "circle.height", f"must be finite, got {self.height}")
        require(len(self.centre) == 2 and all(_finite(c) for c in self.centre), "circle.centre",
                f"must be two finite numbers (x, y) [m], got {self.centre}")
        require(self.direction in DIRECTIONS, "circle.direction",
                f"must be one of {', '.join(DIRECTIONS)}, got {self.direction!r}")
        require(_finite(self.start_angle), "circle.start_angle",
                f"must be finite [rad], got {self.start_angle}")
        require(_finite(self.duration) and self.duration > 0, "circle.duration",
                f"must be positive [s], got {self.duration}")
        require(_finite(self.ramp) and self.ramp >= 0, "circle.ramp",
                f"must be >= 0 [s], got {self.ramp}")
        require(_finite(self.gravity) and self.gravity > 0, "circle.gravity",
                f"must be positive [m/s^2], got {self.gravity}")

    @property
    def omega(self) -> float:
        """Signed angular rate about +z after the ramp [rad/s] (positive counter-clockwise)."""
        sign = 1.0 if self.direction == "ccw" else -1.0
        return sign * self.speed / self.radius

    def states(self, t: np.ndarray) -> np.ndarray:
        """Desired states (..., 8) [x, y, z, vx, vy, vz, roll, pitch] at times t (...) [s]."""
        t = np.asarray(t, dtype=float)
        s, sd, sdd = quintic_ramp(t, self.ramp)
        r, w = self.radius, self.omega
        phi = self.start_angle + w * s
        c, sn = np.cos(phi), np.sin(phi)
        p = np.stack([self.centre[0] + r * c, self.centre[1] + r * sn,
                      np.full_like(s, self.height)], -1)
        dp = np.stack([-r * w * sn, r * w * c, np.zeros_like(s)], -1)  # dp/ds
        ddp = np.stack([-r * w**2 * c, -r * w**2 * sn, np.zeros_like(s)], -1)  # d2p/ds2
        v = dp * sd[..., None]
        acc = ddp * (sd**2)[..., None] + dp * sdd[..., None]
        roll = -acc[..., 1] / self.gravity
        pitch = acc[..., 0] / self.gravity
        return np.concatenate([p, v, roll[..., None], pitch[..., None]], axis=-1)


def _finite(value: float) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
