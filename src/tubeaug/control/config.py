"""Tuning of the output-feedback RTMPC expert (one frozen, validated dataclass).

Facts about the plant (vehicle, period, tilt time constant, sensing set V, constraint boxes)
are not tuning: they come from the environment through :func:`tubeaug.control.plant.plant_of`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tubeaug.control.observer import OBSERVER_FORMS
from tubeaug.control.tube import TUBE_METHODS
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import require


@dataclass(frozen=True)
class ExpertConfig:
    """Every tuning value of the expert. State order [x, y, z, vx, vy, vz, roll, pitch] (world
    frame, m, m/s, rad); input order [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2)].
    The calibration of Q and R is in docs/calibration.md.

    Attributes:
        q_diag: diagonal of the state weight Q (8,), also the LQR's.
        r_diag: diagonal of the input weight R (3,), also the LQR's.
        horizon: prediction horizon N [steps].
        observer_pole_rate: the observer's error poles, at -rate [rad/s] (discrete exp(-rate dt)).
        observer_form: "filter" (predict with the last u, then correct with the current
            measurement; default) or "predictor" (the paper's literal recursion
            x_hat+ = A x_hat + B u + L (o - C x_hat), where u_t does not yet use o_t).
            Each has its own exact error system.
        w_fraction: process set W = Bw {f : ||f||_inf <= w_fraction m g} [fraction of weight].
        tube_method: the tube that tightens X and U: "monte_carlo" (the paper's), "support"
            (exact bounding box of the mRPI) or "empirical" (per-axis quantiles of the
            deviations along flights of the nonlinear simulator, calibrated when the task is
            built; see :mod:`tubeaug.control.empirical`).
        sampling_tube: the tube the augmentation samples from: None for the one of
            ``tube_method``, else one of the same three methods.
        mc_trajectories: Monte Carlo error trajectories.
        mc_steps: length of each Monte Carlo trajectory [steps].
        mc_seed: seed of the Monte Carlo sampler.
        mc_vertex_fraction: probability that a sampled uncertainty is a vertex of its box.
        mc_max_hold: 1 draws the uncertainty i.i.d. each step; > 1 holds each draw for a random
            (log-uniform) number of steps up to this, adding persistent realisations.
        empirical_level: quantile level of the empirical tube, per component and domain.
        empirical_episodes: calibration flights of the empirical tube per deployment domain.
        empirical_seed: seed of the first calibration flight (flight i uses seed + i); keep
            the range apart from every evaluation and held-out seed.
        support_tol: tolerance of the support-function tail [units of the state].
        qp_primal_tol: DAQP primal feasibility tolerance.
    """

    q_diag: tuple[float, ...] = (1.0, 1.0, 4.0, 0.5, 0.5, 3.5, 0.5, 0.5)
    r_diag: tuple[float, ...] = (8.0, 8.0, 0.2)
    horizon: int = 30
    observer_pole_rate: float = 30.0
    observer_form: str = "filter"
    w_fraction: float = 0.25
    tube_method: str = "monte_carlo"
    sampling_tube: str | None = None
    mc_trajectories: int = 1000
    mc_steps: int = 150
    mc_seed: int = 0
    mc_vertex_fraction: float = 0.5
    mc_max_hold: int = 1
    empirical_level: float = 0.995
    empirical_episodes: int = 100
    empirical_seed: int = 5_000_000
    support_tol: float = 1e-9
    qp_primal_tol: float = 1e-9

    def __post_init__(self) -> None:
        for name, size in (("q_diag", NX), ("r_diag", NU)):
            val = tuple(float(v) for v in np.asarray(getattr(self, name), dtype=float).ravel())
            object.__setattr__(self, name, val)
            require(len(val) == size, f"expert.{name}", f"needs {size} values, got {len(val)}")
            require(all(np.isfinite(val)), f"expert.{name}", f"values must be finite, got {val}")
        require(all(v >= 0 for v in self.q_diag), "expert.q_diag",
                f"Q must be positive semidefinite (entries >= 0), got {self.q_diag}")
        require(all(v > 0 for v in self.r_diag), "expert.r_diag",
                f"R must be positive definite (entries > 0), got {self.r_diag}")
        require(isinstance(self.horizon, int) and self.horizon >= 1, "expert.horizon",
                f"must be a positive number of steps, got {self.horizon}")
        require(np.isfinite(self.observer_pole_rate) and self.observer_pole_rate > 0,
                "expert.observer_pole_rate",
                f"continuous observer poles must be positive rates [rad/s] so that the discrete "
                f"poles exp(-rate dt) lie inside the unit circle, got {self.observer_pole_rate}")
        require(self.observer_form in OBSERVER_FORMS, "expert.observer_form",
                f"must be one of {OBSERVER_FORMS}, got {self.observer_form!r}")
        require(self.w_fraction >= 0, "expert.w_fraction", f"must be >= 0, got {self.w_fraction}")
        require(self.tube_method in TUBE_METHODS, "expert.tube_method",
                f"must be one of {TUBE_METHODS}, got {self.tube_method!r}")
        require(self.sampling_tube is None or self.sampling_tube in TUBE_METHODS,
                "expert.sampling_tube",
                f"must be None (the tube of tube_method) or one of {TUBE_METHODS}, "
                f"got {self.sampling_tube!r}")
        require(0.0 < self.empirical_level < 1.0, "expert.empirical_level",
                f"is a quantile level strictly between 0 and 1, got {self.empirical_level}")
        require(isinstance(self.empirical_episodes, int) and self.empirical_episodes >= 1,
                "expert.empirical_episodes",
                f"must be a positive number of flights, got {self.empirical_episodes}")
        require(isinstance(self.empirical_seed, int) and self.empirical_seed >= 0,
                "expert.empirical_seed",
                f"must be a non-negative integer, got {self.empirical_seed}")
        require(self.mc_trajectories >= 1, "expert.mc_trajectories", "must be >= 1")
        require(self.mc_steps >= 1, "expert.mc_steps", "must be >= 1")
        require(0.0 <= self.mc_vertex_fraction <= 1.0, "expert.mc_vertex_fraction",
                f"is a probability, got {self.mc_vertex_fraction}")
        require(self.mc_max_hold >= 1, "expert.mc_max_hold", "must be >= 1 step")
        require(self.support_tol > 0, "expert.support_tol", "must be positive")
        require(self.qp_primal_tol > 0, "expert.qp_primal_tol", "must be positive")
