"""Offline design of the expert: model, LQR, observer, tube, tightened sets — done once.

:func:`design_expert` is deterministic in its two frozen inputs (the tuning and the plant) and
costly (a Riccati equation and, by default, 1000 Monte Carlo error trajectories), so its result
is cached per configuration: every expert, labelling agent, state policy and tube augmentation
of a run shares one :class:`ExpertDesign`. A design with the empirical tube also needs flights
of the task; :func:`tubeaug.control.empirical.task_design` builds it from this one with
:func:`with_tubes`.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from tubeaug.control.config import ExpertConfig
from tubeaug.control.lqr import dlqr
from tubeaug.control.observer import Observer, ObserverForm, discrete_poles, observer_gain
from tubeaug.control.plant import Plant
from tubeaug.control.sets import Box, UncertaintySets, paper_uncertainty, tighten
from tubeaug.control.tube import (
    EMPIRICAL,
    ErrorSystem,
    Tube,
    error_system,
    tube_monte_carlo,
    tube_support,
)
from tubeaug.dynamics.linear import LinearModel, discrete_hover_model
from tubeaug.dynamics.state import INPUT_NAMES, NX, STATE_NAMES
from tubeaug.errors import ConfigError


@dataclass(frozen=True, eq=False)
class ExpertDesign:
    """Everything the expert computes once. Shapes: n = 8 states, m = 3 inputs.

    Attributes:
        model: the linear prediction model (A, B, Bw).
        Q, R, P: (n, n), (m, m), (n, n) stage, input and terminal (DARE) weights.
        K: (m, n) ancillary LQR gain, u = K x.
        C: (n, n) output matrix (identity).
        L: (n, n) observer gain (L of the predictor form, M of the filter form).
        observer_form: the observer's update order.
        sets: uncertainty sets W and V.
        errors: the joint error system (A_xi, G, eps_max).
        tube: the tube that tightens X and U (Z and [0 K] S boxes), by
            ``config.tube_method``.
        X, U: constraint boxes.
        X_bar, U_bar: tightened boxes X ⊖ Z and U ⊖ [0 K] S.
        X_N: terminal box (= X_bar, see docs/expert.md).
        initial_box: the box of x_hat - x_bar_0 in the QP's initial constraint: ``tube.z``,
            except for the empirical tube, which keeps the Monte Carlo box here (see
            :mod:`tubeaug.control.empirical`).
        sampling_tube: the tube the augmentation samples from (``config.sampling_tube``;
            ``tube`` when that is None).
    """

    model: LinearModel
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    K: np.ndarray
    C: np.ndarray
    L: np.ndarray
    observer_form: ObserverForm
    sets: UncertaintySets
    errors: ErrorSystem
    tube: Tube
    X: Box
    U: Box
    X_bar: Box
    U_bar: Box
    X_N: Box
    initial_box: Box
    sampling_tube: Tube

    def observer(self) -> Observer:
        """A new estimator with this design's model and gain."""
        return Observer(self.model.A, self.model.B, self.C, self.L, self.observer_form)


def compute_tube(cfg: ExpertConfig, errors: ErrorSystem, k: np.ndarray,
                 method: str | None = None) -> Tube:
    """The tube by ``method`` (default ``cfg.tube_method``) of the linear error system.

    Raises:
        ConfigError: for the empirical tube, which needs flights of a task
            (:func:`tubeaug.control.empirical.task_design`).
    """
    method = cfg.tube_method if method is None else method
    if method == EMPIRICAL:
        raise ConfigError("expert.tube_method", "the empirical tube is calibrated on flights "
                          "of the task's reference: build the design with "
                          "tubeaug.control.empirical.task_design (build_task does)")
    if method == "support":
        return tube_support(errors, k, cfg.support_tol)
    return tube_monte_carlo(errors, k, cfg.mc_trajectories, cfg.mc_steps, cfg.mc_seed,
                            cfg.mc_vertex_fraction, cfg.mc_max_hold)


@functools.lru_cache(maxsize=8)
def design_expert(cfg: ExpertConfig, plant: Plant) -> ExpertDesign:
    """The expert's offline quantities for ``plant`` (cached per configuration).

    Raises:
        ConfigError: invalid weights, or a tube that empties a constraint (naming the axis and
            by how much the tube exceeds it).
    """
    model = discrete_hover_model(plant.vehicle, plant.tau, plant.dt)
    q, r = np.diag(cfg.q_diag), np.diag(cfg.r_diag)
    k, p = dlqr(model.A, model.B, q, r, field="expert")
    c = np.eye(NX)
    form: ObserverForm = "filter" if cfg.observer_form == "filter" else "predictor"
    poles = discrete_poles(cfg.observer_pole_rate, plant.dt, NX)
    gain = observer_gain(model.A, c, poles, form)
    sets = paper_uncertainty(model.Bw, plant.vehicle.weight, cfg.w_fraction, plant.v_bound)
    errors = error_system(model.A, model.B, c, k, gain, sets, form)
    tube = compute_tube(cfg, errors, k)
    sampling = cfg.sampling_tube
    sampling_tube = tube if sampling in (None, cfg.tube_method) else \
        compute_tube(cfg, errors, k, sampling)
    x_box = Box(np.array(plant.state_lower), np.array(plant.state_upper))
    u_box = Box(np.array(plant.input_lower), np.array(plant.input_upper))
    x_bar = tighten(x_box, tube.z, STATE_NAMES, "flight.constraints")
    u_bar = tighten(u_box, tube.ks, INPUT_NAMES, "flight.inputs")
    return ExpertDesign(model=model, Q=q, R=r, P=p, K=k, C=c, L=gain, observer_form=form,
                        sets=sets, errors=errors, tube=tube, X=x_box, U=u_box, X_bar=x_bar,
                        U_bar=u_bar, X_N=x_bar, initial_box=tube.z, sampling_tube=sampling_tube)


def with_tubes(base: ExpertDesign, tube: Tube, sampling_tube: Tube) -> ExpertDesign:
    """``base`` tightened by ``tube`` and sampling ``sampling_tube``; the QP's initial box stays
    ``base.initial_box``.

    Raises:
        ConfigError: a tube that empties a constraint (naming the axis and the excess).
    """
    x_bar = tighten(base.X, tube.z, STATE_NAMES, "flight.constraints")
    u_bar = tighten(base.U, tube.ks, INPUT_NAMES, "flight.inputs")
    return dataclasses.replace(base, tube=tube, X_bar=x_bar, U_bar=u_bar, X_N=x_bar,
                               sampling_tube=sampling_tube)
