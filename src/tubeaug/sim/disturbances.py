"""Disturbances of the flight domains: wind-like force steps and Gaussian sensing noise.

Domains (paper Sec. V-A):

- ``"noise"``: sensing noise and model mismatch only (the source domain of demonstrations and
  the first deployment domain). No wind.
- ``"noise+wind"``: also a wind-like world force, a step re-drawn every ``period`` seconds with
  magnitude uniform in [min_ratio, max_ratio] m g and direction uniform on the sphere.
- ``"dr"``: domain randomisation for collection: the same process with the magnitude uniform in
  [dr_low_fraction, dr_high_fraction] times the deployment maximum (max_ratio m g).

Every draw comes from a generator owned by one episode (see :mod:`tubeaug.sim.flight`), so an
episode's disturbances depend only on its seed. The wind stream always draws the same numbers
whatever the domain (only their scaling differs), so the same seed gives the same gust
directions and timing in "noise+wind" and "dr".
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from tubeaug.dynamics.state import NX
from tubeaug.errors import ConfigError, require


class Domain(enum.StrEnum):
    """The flight domains; members compare equal to (and serialise as) their names."""

    NOISE = "noise"
    NOISE_WIND = "noise+wind"
    DR = "dr"


#: Where policies are evaluated (paper Sec. V-A: K_target); demonstrations come from NOISE.
DEPLOYMENT_DOMAINS: tuple[Domain, ...] = (Domain.NOISE, Domain.NOISE_WIND)


def check_domain(domain: str, field: str = "flight.domain") -> Domain:
    """``domain`` as a :class:`Domain`; ConfigError naming ``field`` and the valid names."""
    try:
        return Domain(domain)
    except ValueError:
        raise ConfigError(field, f"unknown domain {domain!r}; valid names: "
                          + ", ".join(repr(d.value) for d in Domain)) from None


@dataclass(frozen=True)
class WindConfig:
    """Wind-like force steps (world frame).

    Attributes:
        min_ratio: smallest gust magnitude in "noise+wind", as a fraction of the weight m g.
        max_ratio: largest gust magnitude in "noise+wind" (the deployment maximum), of m g.
        period: time between re-draws of the gust [s]; a multiple of the control period.
        dr_low_fraction: smallest "dr" magnitude as a fraction of max_ratio m g.
        dr_high_fraction: largest "dr" magnitude as a fraction of max_ratio m g.
    """

    min_ratio: float = 0.15
    max_ratio: float = 0.20
    period: float = 4.0
    dr_low_fraction: float = 0.1
    dr_high_fraction: float = 1.1

    def __post_init__(self) -> None:
        require(0 <= self.min_ratio <= self.max_ratio, "wind.min_ratio",
                f"need 0 <= min_ratio <= max_ratio, got {self.min_ratio} > {self.max_ratio}")
        require(self.max_ratio < 1.0, "wind.max_ratio",
                f"a gust of {self.max_ratio} m g or more cannot be rejected by any controller")
        require(self.period > 0, "wind.period", f"must be positive, got {self.period}")
        require(0 <= self.dr_low_fraction <= self.dr_high_fraction, "wind.dr_low_fraction",
                "need 0 <= dr_low_fraction <= dr_high_fraction")

    def magnitude_range(self, domain: str, weight: float) -> tuple[float, float]:
        """(low, high) gust magnitude [N] in ``domain`` for a vehicle of weight m g [N]."""
        domain = check_domain(domain)
        if domain == Domain.NOISE:
            return 0.0, 0.0
        if domain == Domain.NOISE_WIND:
            return self.min_ratio * weight, self.max_ratio * weight
        top = self.max_ratio * weight
        return self.dr_low_fraction * top, self.dr_high_fraction * top


def draw_wind_steps(rng: np.random.Generator, n_segments: int,
                    magnitude_range: tuple[float, float]) -> np.ndarray:
    """Gust forces (n_segments, 3) [N], world frame, one per wind period.

    Magnitudes are uniform in ``magnitude_range``, directions uniform on the unit sphere
    (normalised standard normal vectors). The generator is advanced identically whatever the
    range.
    """
    require(n_segments > 0, "n_segments", f"must be positive, got {n_segments}")
    lo, hi = magnitude_range
    frac = rng.random(n_segments)
    direction = rng.standard_normal((n_segments, 3))
    norm = np.linalg.norm(direction, axis=1, keepdims=True)
    direction = direction / np.where(norm > 0, norm, 1.0)
    return (lo + (hi - lo) * frac)[:, None] * direction


@dataclass(frozen=True)
class NoiseConfig:
    """Zero-mean Gaussian sensing noise on the linear state x = [p, v, roll, pitch].

    The expert measures o = x + n; the policy's o_other is o[3:8] (velocity, tilt), with the
    same noise. The expert's sensing uncertainty set V is the box of ``three_sigma``.

    Attributes:
        three_sigma: three standard deviations per component: position (m), velocity (m/s)
            and roll, pitch (rad).
    """

    three_sigma: tuple[float, ...] = (0.2, 0.2, 0.4, 0.2, 0.2, 0.2, 0.05, 0.05)

    def __post_init__(self) -> None:
        require(len(self.three_sigma) == NX, "noise.three_sigma",
                f"needs {NX} values (p, v, roll, pitch), got {len(self.three_sigma)}")
        require(all(s >= 0 for s in self.three_sigma), "noise.three_sigma",
                f"must be >= 0, got {self.three_sigma}")

    @property
    def std(self) -> np.ndarray:
        """Standard deviations (8,)."""
        return np.asarray(self.three_sigma, dtype=float) / 3.0

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n noise vectors (n, 8)."""
        return rng.standard_normal((n, NX)) * self.std
