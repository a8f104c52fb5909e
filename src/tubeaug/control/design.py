"""Offline design of the expert: model, LQR, observer, tube, tightened sets — done once.

:func:`design_expert` is deterministic in its two frozen inputs (the tuning and the plant) and
costly (a Riccati equation and, by default, 1000 Monte Carlo error trajectories), so its result
is cached per configuration: every expert, labelling agent, state policy and tube augmentation
of a run shares one :class:`ExpertDesign`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tubeaug.control.config import ExpertConfig
from tubeaug.control.lqr import dlqr
from tubeaug.control.observer import Observer, ObserverForm, discrete_poles, observer_gain
from tubeaug.control.plant import Plant
from tubeaug.control.sets import Box, UncertaintySets, paper_uncertainty, tighten
from tubeaug.control.tube import (
    ErrorSystem,
    Tube,
    error_system,
    tube_monte_carlo,
    tube_support,
)
from tubeaug.dynamics.linear import LinearModel, discrete_hover_model
from tubeaug.dynamics.state import INPUT_NAMES, NX, STATE_NAMES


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
        tube: the tube used (Z and [0 K] S boxes), by ``config.tube_method``.
        X, U: constraint boxes.
        X_bar, U_bar: tightened boxes X ⊖ Z and U ⊖ [0 K] S.
        X_N: terminal box (= X_bar, see docs/expert.md).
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


    def observer(self) -> Observer:
        """A new estimator with this design's model and gain."""
        return Observer(self.model.A, self.model.B, self.C, self.L, self.observer_form)


def compute_tube(cfg: ExpertConfig, errors: ErrorSystem, k: np.ndarray,
                 method: str | None = None) -> Tube:
    """The tube by ``method`` (default ``cfg.tube_method``)."""
    method = cfg.tube_method if method is None else method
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
    x_box = Box(np.array(plant.state_lower), np.array(plant.state_upper))
    u_box = Box(np.array(plant.input_lower), np.array(plant.input_upper))
    x_bar = tighten(x_box, tube.z, STATE_NAMES, "flight.constraints")
    u_bar = tighten(u_box, tube.ks, INPUT_NAMES, "flight.inputs")
    return ExpertDesign(model=model, Q=q, R=r, P=p, K=k, C=c, L=gain, observer_form=form,
                        sets=sets, errors=errors, tube=tube, X=x_box, U=u_box, X_bar=x_bar,
                        U_bar=u_bar, X_N=x_bar)
