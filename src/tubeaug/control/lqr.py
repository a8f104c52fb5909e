"""Infinite-horizon discrete LQR: the ancillary gain K and the terminal weight P.

Convention: u = K x (K already carries the minus sign), so the closed loop is x+ = (A + B K) x and
the optimal cost of sum_k x_k' Q x_k + u_k' R u_k from x_0 is x_0' P x_0.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from tubeaug.errors import require


def check_weights(q: np.ndarray, r: np.ndarray, field: str = "expert") -> None:
    """Raise ConfigError unless Q is symmetric positive semidefinite and R symmetric definite.

    Args:
        q: (n, n) state weight.
        r: (m, m) input weight.
        field: prefix of the field names in the error messages ("<field>.q_diag" / ".r_diag").
    """
    require(np.allclose(q, q.T), f"{field}.q_diag", "Q must be symmetric")
    require(np.allclose(r, r.T), f"{field}.r_diag", "R must be symmetric")
    q_min = float(np.linalg.eigvalsh(q).min())
    r_min = float(np.linalg.eigvalsh(r).min())
    require(q_min >= 0.0, f"{field}.q_diag",
            f"Q must be positive semidefinite, smallest eigenvalue {q_min:.3g}")
    require(r_min > 0.0, f"{field}.r_diag",
            f"R must be positive definite, smallest eigenvalue {r_min:.3g}")


def dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
         field: str = "expert") -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQR gain and Riccati solution.

    Args:
        a: (n, n) state matrix.
        b: (n, m) input matrix.
        q: (n, n) state weight, symmetric PSD.
        r: (m, m) input weight, symmetric PD.
        field: config prefix used in error messages.

    Returns:
        K (m, n) with u = K x, and P (n, n), the stabilising solution of the DARE
        P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q.

    Raises:
        ConfigError: invalid weights, or (A, B, Q) without a stabilising solution.
    """
    check_weights(q, r, field)
    try:
        p = solve_discrete_are(a, b, q, r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        require(False, f"{field}.q_diag",
                f"the Riccati equation has no stabilising solution ({exc})")
    p = 0.5 * (p + p.T)
    k = -np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    rho = float(np.abs(np.linalg.eigvals(a + b @ k)).max())
    require(rho < 1.0, f"{field}.q_diag",
            f"the LQR closed loop is not Schur stable (spectral radius {rho:.4f})")
    return k, p
