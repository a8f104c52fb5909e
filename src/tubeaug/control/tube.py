"""The joint error system of the output-feedback tube MPC and its tube (paper eqs. "error", "tube").

xi = [x - x_hat; x_hat - x_bar] (2n) evolves as xi+ = A_xi xi + G eps with eps = [f; v] in the
box of half-widths ``UncertaintySets.eps_max``. For the paper's predictor observer

    A_xi = [[A - L C, 0], [L C, A + B K]],   G = [[I, -L], [0, L]] blkdiag(Bw, I),

and for the filter observer A_xi = [[(I - M C) A, 0], [M C A, A + B K]],
G = [[I - M C, -M], [M C, M]] blkdiag(Bw, I). S is the minimal RPI set of (A_xi, G box);
the tube is Z = [I I] S and the input tube is [0 K] S, both represented by axis-aligned boxes:

* ``support``: the exact bounding box of S from support functions,
  h_S(c) = sum_{i>=0} h_D((A_xi^i)' c), h_D(d) = |G' d| . eps_max, summed until a rigorous bound
  on the geometric tail is below ``tol``; the tail bound is added, so the box contains S.
* ``monte_carlo`` (the paper's): the bounding box of simulated error trajectories from xi = 0
  under sampled uncertainties, symmetrised (S is symmetric because W and V are). Every sampled
  point lies in S, so this box lies inside the support box; it is smaller and not guaranteed.

A third tube, ``empirical``, is not a set of the linear error system: it is calibrated on flights
of the nonlinear simulator by :mod:`tubeaug.control.empirical`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from tubeaug.control.observer import ObserverForm
from tubeaug.control.sets import Box, UncertaintySets
from tubeaug.errors import require

TubeMethod = Literal["monte_carlo", "support", "empirical"]
TUBE_METHODS: tuple[str, ...] = ("monte_carlo", "support", "empirical")
EMPIRICAL = "empirical"


@dataclass(frozen=True, eq=False)
class ErrorSystem:
    """xi+ = a_xi xi + g eps, |eps| <= eps_max (elementwise).

    Attributes:
        a_xi: (2n, 2n) error dynamics; first n rows the estimation error x - x_hat, last n the
            control error x_hat - x_bar.
        g: (2n, n_f + n_o) map of the stacked uncertainty eps = [f (N); v].
        eps_max: (n_f + n_o,) half-widths of the uncertainty box.
    """

    a_xi: np.ndarray
    g: np.ndarray
    eps_max: np.ndarray

    @property
    def n(self) -> int:
        """State dimension n (half of xi's)."""
        return self.a_xi.shape[0] // 2


def error_system(a: np.ndarray, b: np.ndarray, c: np.ndarray, k: np.ndarray, gain: np.ndarray,
                 sets: UncertaintySets, form: ObserverForm = "predictor") -> ErrorSystem:
    """Build the joint error system for the observer ``form`` (gain L or M) and LQR gain K."""
    n = a.shape[0]
    eye = np.eye(n)
    if form == "predictor":
        e11, e21 = a - gain @ c, gain @ c
        d = np.block([[eye, -gain], [np.zeros((n, n)), gain]])
    else:
        mc = gain @ c
        e11, e21 = (eye - mc) @ a, mc @ a
        d = np.block([[eye - mc, -gain], [mc, gain]])
    a_xi = np.block([[e11, np.zeros((n, n))], [e21, a + b @ k]])
    n_f, n_o = sets.w_map.shape[1], sets.v_max.shape[0]
    lift = np.zeros((n + n_o, n_f + n_o))
    lift[:n, :n_f] = sets.w_map
    lift[n:, n_f:] = np.eye(n_o)
    return ErrorSystem(a_xi=a_xi, g=d @ lift, eps_max=sets.eps_max.copy())


@dataclass(frozen=True, eq=False)
class Tube:
    """Tube cross-section and input tube, as boxes.

    Attributes:
        z: (n,) box of Z = [I I] S, the deviation x - x_bar of the true state from the plan.
        ks: (m,) box of [0 K] S, the ancillary correction K (x_hat - x_bar).
        method: "support", "monte_carlo" or "empirical".
    """

    z: Box
    ks: Box
    method: str


def _tube_directions(n: int, k: np.ndarray) -> np.ndarray:
    """Directions (2n, n + m) in xi space: [e_j; e_j] for Z, [0; K' e_j] for [0 K] S."""
    m = k.shape[0]
    c = np.zeros((2 * n, n + m))
    c[:n, :n] = np.eye(n)
    c[n:, :n] = np.eye(n)
    c[n:, n:] = k.T
    return c


def support_function(sys: ErrorSystem, directions: np.ndarray, tol: float = 1e-9,
                     max_terms: int = 200_000) -> np.ndarray:
    """Upper bounds (m,) on h_S(c) for directions c (2n, m), exact to within ``tol``.

    After the terms 0..i, the tail sum_{j>i} h_D((A^j)' c) is at most
    beta * gamma * ||(A^{i+1})' c||_2 with beta >= max_{d in D} ||d||_2 and
    gamma >= sum_{j>=0} ||A^j||_2 (from a power ||A^p||_2 <= 1/2); that bound is added.
    """
    a, g, r = sys.a_xi, sys.g, sys.eps_max
    rho = float(np.abs(np.linalg.eigvals(a)).max())
    require(rho < 1.0, "expert.tube", f"error system not Schur stable (spectral radius {rho:.4f})")
    beta = float(np.linalg.norm(g * r[None, :], 2) * np.sqrt(r.size))
    # gamma: sum_j ||A^j|| <= (sum_{j<p} ||A^j||) / (1 - ||A^p||), first p with ||A^p|| <= 1/2
    power, partial, p = np.eye(a.shape[0]), 0.0, 0
    while True:
        nrm = float(np.linalg.norm(power, 2))
        if nrm <= 0.5 and p > 0:
            break
        partial += nrm
        power = power @ a
        p += 1
        require(p < max_terms, "expert.tube", "error system decays too slowly for the tail bound")
    gamma = partial / (1.0 - nrm)
    at = a.T
    m_i = np.array(directions, dtype=float)
    total = np.zeros(m_i.shape[1])
    for _ in range(max_terms):
        total += r @ np.abs(g.T @ m_i)
        m_i = at @ m_i
        tail = beta * gamma * np.linalg.norm(m_i, axis=0)
        if tail.max() <= tol:
            return total + tail
    raise AssertionError("support_function: tail bound did not reach tol")  # pragma: no cover


def tube_support(sys: ErrorSystem, k: np.ndarray, tol: float = 1e-9) -> Tube:
    """Tightest boxes (within tol) containing Z = [I I] S and [0 K] S."""
    n = sys.n
    h = support_function(sys, _tube_directions(n, k), tol)
    return Tube(z=Box.symmetric(h[:n]), ks=Box.symmetric(h[n:]), method="support")


def sample_uncertainty(eps_max: np.ndarray, rng: np.random.Generator, n_traj: int,
                       n_steps: int, vertex_fraction: float = 0.5,
                       max_hold: int = 1) -> np.ndarray:
    """Uncertainty sequences eps (n_traj, n_steps, n_eps) inside the box |eps| <= eps_max.

    Each drawn value is a random vertex of the box with probability ``vertex_fraction``, else
    uniform in its interior. With ``max_hold`` = 1 a value is drawn every step (i.i.d.);
    otherwise each trajectory gets a hold length log-uniform in 1..max_hold steps and a draw is
    held that long, adding persistent, wind- or bias-like realisations.
    """
    n_eps = eps_max.shape[0]
    hold = np.floor(np.exp(rng.uniform(0, np.log(max_hold + 1), n_traj))).astype(int)
    hold = np.clip(hold, 1, max_hold)
    draws = np.where(
        rng.random((n_traj, n_steps, 1)) < vertex_fraction,
        rng.choice([-1.0, 1.0], size=(n_traj, n_steps, n_eps)),
        rng.uniform(-1.0, 1.0, size=(n_traj, n_steps, n_eps)),
    ) * eps_max
    idx = (np.arange(n_steps)[None, :] // hold[:, None]) * hold[:, None]
    return np.take_along_axis(draws, idx[:, :, None], axis=1)


def simulate_errors(sys: ErrorSystem, eps: np.ndarray) -> np.ndarray:
    """Error trajectories xi (n_traj, n_steps + 1, 2n) from xi_0 = 0 under eps (n_traj, n_steps,
    n_eps)."""
    n_traj, n_steps, _ = eps.shape
    xi = np.zeros((n_traj, n_steps + 1, sys.a_xi.shape[0]))
    at, gt = sys.a_xi.T, sys.g.T
    for t in range(n_steps):
        xi[:, t + 1] = xi[:, t] @ at + eps[:, t] @ gt
    return xi


def tube_monte_carlo(sys: ErrorSystem, k: np.ndarray, n_traj: int = 1000, n_steps: int = 150,
                     seed: int = 0, vertex_fraction: float = 0.5, max_hold: int = 1) -> Tube:
    """The paper's tube: symmetrised bounding boxes of simulated [I I] xi and [0 K] xi."""
    rng = np.random.default_rng(seed)
    n = sys.n
    dirs = _tube_directions(n, k)
    lo = np.zeros(dirs.shape[1])
    hi = np.zeros(dirs.shape[1])
    chunk = 250
    for start in range(0, n_traj, chunk):
        eps = sample_uncertainty(sys.eps_max, rng, min(chunk, n_traj - start), n_steps,
                                 vertex_fraction, max_hold)
        proj = simulate_errors(sys, eps) @ dirs
        lo = np.minimum(lo, proj.min(axis=(0, 1)))
        hi = np.maximum(hi, proj.max(axis=(0, 1)))
    h = np.maximum(-lo, hi)
    return Tube(z=Box.symmetric(h[:n]), ks=Box.symmetric(h[n:]), method="monte_carlo")
