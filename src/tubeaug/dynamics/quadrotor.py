"""Batched nonlinear multirotor: rigid body, drag, and a geometric attitude loop.

One code path for every batch size: a single vehicle is a batch of one. States follow
:mod:`tubeaug.dynamics.state` (full state s (13) = p, v (world, z up), q [w, x, y, z] body to
world, omega (body rates)); commands u (3) = [roll_cmd, pitch_cmd, thrust_cmd].

Model (all SI units):

    p'     = v
    m v'   = T R e3 - m g e3 - (c1 |v| + c2 |v|^2) v/|v| + f_ext        (air at rest; wind is f_ext)
    q'     = 1/2 q (x) [0, omega]
    J w'   = M - omega x J omega

Attitude loop (Lee, Leok and McClamroch, "Geometric tracking control of a quadrotor UAV on
SE(3)", CDC 2010), run every ``control_dt`` (100 Hz) with its outputs held in between:

    R_d  = Rz(0) Ry(pitch_cmd) Rx(roll_cmd),   omega_d = 0
    e_R  = 1/2 vee(R_d^T R - R^T R_d),         e_w = omega
    M    = J (-k_R e_R - k_w e_w) + omega x J omega
    T    = m (g + thrust_cmd) / (cos(roll) cos(pitch)),  clipped to [thrust_min_ratio,
           thrust_max_ratio] m g, with the true roll and pitch (cos(roll) cos(pitch) = R_33).

The gains are normalised by the inertia, so every axis behaves, for small errors, as
``e'' + k_w e' + k_R e = 0``: ``k_R = omega_n^2`` and ``k_w = 2 zeta omega_n``. The physics is
integrated with a fixed-step RK4 at ``physics_dt`` (200 Hz); the quaternion is renormalised after
every physics step.

Implementation: every right-hand side above (the rigid body with the thrust direction R e3, the
quaternion rate, the rotation matrix, the attitude error and moments) is a polynomial of degree
<= 3 in a "register" array z (component-major, (41, B): state, thrust, moments, forces, speed,
R_d, R). Each polynomial is written once below as a table of terms (coefficient, factors) and
evaluated with three ``take`` gathers, three multiplications and a fixed sequence of additions:
about twenty numpy calls per RK4 stage whatever the batch size, and element-wise arithmetic only,
so each vehicle's result is bit-identical whether it is simulated alone or in a batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.state import NU, NX_FULL
from tubeaug.errors import require


@dataclass(frozen=True)
class AttitudeConfig:
    """Gains of the geometric attitude controller, per body axis (roll, pitch, yaw).

    The defaults (omega_n = 15 rad/s, zeta = 1: critically damped, no overshoot) give a tilt
    step response whose first-order fit has tau = 0.132 s by least squares (0.136 s by the
    63 % rise time; see :func:`tubeaug.dynamics.identification.identify_tilt_time_constant`):
    a well-damped loop, fast against the 10 Hz position-level controller but slow enough that
    its lag matters, as on the authors' vehicle. Yaw (held at 0) uses 10 rad/s.

    Attributes:
        natural_frequency: closed-loop natural frequency omega_n per axis [rad/s].
        damping: closed-loop damping ratio zeta per axis [-].
    """

    natural_frequency: tuple[float, float, float] = (15.0, 15.0, 10.0)
    damping: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        require(len(self.natural_frequency) == 3, "attitude.natural_frequency",
                "needs three values (roll, pitch, yaw)")
        require(len(self.damping) == 3, "attitude.damping", "needs three values (roll, pitch, yaw)")
        require(all(w > 0 for w in self.natural_frequency), "attitude.natural_frequency",
                f"must be positive, got {self.natural_frequency}")
        require(all(z > 0 for z in self.damping), "attitude.damping",
                f"must be positive, got {self.damping}")

    @property
    def k_r(self) -> np.ndarray:
        """Inertia-normalised attitude gains k_R = omega_n^2 (3,) [1/s^2]."""
        return np.asarray(self.natural_frequency, dtype=float) ** 2

    @property
    def k_omega(self) -> np.ndarray:
        """Inertia-normalised rate gains k_w = 2 zeta omega_n (3,) [1/s]."""
        return 2.0 * np.asarray(self.damping) * np.asarray(self.natural_frequency, dtype=float)


def _steps_ratio(long: float, short: float, field: str) -> int:
    n = int(round(long / short))
    require(n >= 1 and abs(n * short - long) <= 1e-9 * long, field,
            f"{long} s must be an integer multiple of {short} s")
    return n


# Rows of the register array z (n_rows, B).
_STATE = ("px", "py", "pz", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wp", "wq", "wr")
_ROWS = (*_STATE, "one", "zero",
         "a",  # collective thrust acceleration T/m [m/s^2]
         "alx", "aly", "alz",  # body angular acceleration commands M/J [rad/s^2]
         "fx", "fy", "fz",  # f_ext/m - g e3 [m/s^2]
         "speed",  # |v| [m/s]
         *(f"d{i}{j}" for i in range(3) for j in range(3)),  # R_d, row-major
         *(f"r{i}{j}" for i in range(3) for j in range(3)))  # R, row-major
_ROW = {name: i for i, name in enumerate(_ROWS)}
_N_ROWS = len(_ROWS)
_A, _ALPHA, _FORCE, _SPEED = _ROW["a"], slice(_ROW["alx"], _ROW["alz"] + 1), \
    slice(_ROW["fx"], _ROW["fz"] + 1), _ROW["speed"]
_RD, _R = slice(_ROW["d00"], _ROW["d22"] + 1), slice(_ROW["r00"], _ROW["r22"] + 1)

Term = tuple  # (coefficient, factor, [factor, [factor]]): coefficient * product of rows


class _Polynomials:
    """Evaluate several polynomials of the register rows, each a list of terms, in one pass."""

    def __init__(self, outputs: Sequence[Sequence[Term]]) -> None:
        m = max(2, *(len(terms) for terms in outputs))
        idx = np.full((3, m, len(outputs)), _ROW["one"])
        coef = np.zeros((m, len(outputs), 1))
        for i, terms in enumerate(outputs):
            for j in range(m):
                if j >= len(terms):
                    idx[0, j, i] = _ROW["zero"]
                    continue
                c, *factors = terms[j]
                coef[j, i, 0] = c
                for k, name in enumerate(factors):
                    idx[k, j, i] = _ROW[name]
        self._idx = idx
        self._coef = coef
        self._m = m

    def __call__(self, z: np.ndarray, out: np.ndarray) -> None:
        """Write the polynomials (n_outputs, B) of registers z (n_rows, B) into out."""
        p = z.take(self._idx[0], axis=0)
        p *= z.take(self._idx[1], axis=0)
        p *= z.take(self._idx[2], axis=0)
        p *= self._coef
        np.add(p[0], p[1], out=out)
        for j in range(2, self._m):
            out += p[j]


# R(q) for a unit quaternion [w, x, y, z].
_ROTATION = _Polynomials([
    [(1, "one"), (-2, "qy", "qy"), (-2, "qz", "qz")],
    [(2, "qx", "qy"), (-2, "qw", "qz")],
    [(2, "qx", "qz"), (2, "qw", "qy")],
    [(2, "qx", "qy"), (2, "qw", "qz")],
    [(1, "one"), (-2, "qx", "qx"), (-2, "qz", "qz")],
    [(2, "qy", "qz"), (-2, "qw", "qx")],
    [(2, "qx", "qz"), (-2, "qw", "qy")],
    [(2, "qy", "qz"), (2, "qw", "qx")],
    [(1, "one"), (-2, "qx", "qx"), (-2, "qy", "qy")],
])


def _dynamics_terms(p: VehicleParams, gyro: np.ndarray) -> list[list[Term]]:
    """ds/dt: p' = v; v' = a R e3 - (c1 + c2 |v|) v / m + f; q' = q (x) [0, w] / 2;
    w' = M/J - gyro * [q r, r p, p q]."""
    c1, c2 = p.drag_linear / p.mass, p.drag_quadratic / p.mass
    drag = [[(-c1, v), (-c2, "speed", v)] for v in ("vx", "vy", "vz")]
    return [
        [(1, "vx")], [(1, "vy")], [(1, "vz")],
        [(2, "a", "qx", "qz"), (2, "a", "qw", "qy"), *drag[0], (1, "fx")],
        [(2, "a", "qy", "qz"), (-2, "a", "qw", "qx"), *drag[1], (1, "fy")],
        [(1, "a"), (-2, "a", "qx", "qx"), (-2, "a", "qy", "qy"), *drag[2], (1, "fz")],
        [(-0.5, "qx", "wp"), (-0.5, "qy", "wq"), (-0.5, "qz", "wr")],
        [(0.5, "qw", "wp"), (0.5, "qy", "wr"), (-0.5, "qz", "wq")],
        [(0.5, "qw", "wq"), (0.5, "qz", "wp"), (-0.5, "qx", "wr")],
        [(0.5, "qw", "wr"), (0.5, "qx", "wq"), (-0.5, "qy", "wp")],
        [(1, "alx"), (-gyro[0], "wq", "wr")],
        [(1, "aly"), (-gyro[1], "wr", "wp")],
        [(1, "alz"), (-gyro[2], "wp", "wq")],
    ]


def _attitude_terms(kr: np.ndarray, kw: np.ndarray, gyro: np.ndarray) -> list[list[Term]]:
    """M/J = -k_R e_R - k_w omega + gyro * [q r, r p, p q], e_R = vee(E - E^T) / 2, E = R_d^T R
    (E_ij = sum_k d_ki r_kj), so e_R = [E_21 - E_12, E_02 - E_20, E_10 - E_01] / 2."""
    rates = ("wp", "wq", "wr")
    pairs = (((2, 1), (1, 2)), ((0, 2), (2, 0)), ((1, 0), (0, 1)))
    cross = (("wq", "wr"), ("wr", "wp"), ("wp", "wq"))
    out = []
    for axis, ((i, j), (i2, j2)) in enumerate(pairs):
        half = 0.5 * kr[axis]
        terms: list[Term] = [(-half, f"d{k}{i}", f"r{k}{j}") for k in range(3)]
        terms += [(half, f"d{k}{i2}", f"r{k}{j2}") for k in range(3)]
        terms += [(-kw[axis], rates[axis]), (gyro[axis], *cross[axis])]
        out.append(terms)
    return out


class Quadrotor:
    """Batched nonlinear multirotor with its geometric attitude loop.

    Args:
        params: vehicle parameters.
        attitude: attitude controller gains.
        physics_dt: RK4 step [s] (200 Hz by default).
        control_dt: attitude controller period [s] (100 Hz by default), an integer multiple of
            ``physics_dt``.
    """

    def __init__(self, params: VehicleParams | None = None, attitude: AttitudeConfig | None = None,
                 physics_dt: float = 0.005, control_dt: float = 0.01) -> None:
        self.params = params if params is not None else VehicleParams()
        self.attitude = attitude if attitude is not None else AttitudeConfig()
        require(physics_dt > 0, "physics_dt", f"must be positive, got {physics_dt}")
        require(control_dt > 0, "attitude_dt", f"must be positive, got {control_dt}")
        self.physics_dt = float(physics_dt)
        self.control_dt = float(control_dt)
        self.substeps_per_control = _steps_ratio(control_dt, physics_dt, "attitude_dt")
        p = self.params
        ix, iy, iz = (float(i) for i in p.inertia)
        self._inertia = np.array([ix, iy, iz])
        # J^-1 (omega x J omega) = gyro * [q r, r p, p q].
        gyro = np.array([(iz - iy) / ix, (ix - iz) / iy, (iy - ix) / iz])
        self._dynamics = _Polynomials(_dynamics_terms(p, gyro))
        self._moments = _Polynomials(_attitude_terms(self.attitude.k_r, self.attitude.k_omega,
                                                     gyro))
        self._g = float(p.gravity)
        self._inv_mass = 1.0 / p.mass
        self._a_min = p.thrust_min_ratio * p.gravity
        self._a_max = p.thrust_max_ratio * p.gravity

    # ------------------------------------------------------------------ public API

    @property
    def thrust_cmd_range(self) -> tuple[float, float]:
        """Range of thrust_cmd [m/s^2] that the thrust limits allow at zero tilt."""
        return self._a_min - self._g, self._a_max - self._g

    def attitude_wrench(self, s: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One evaluation of the attitude loop.

        Args:
            s: full states (B, 13).
            u: commands (B, 3) [roll_cmd rad, pitch_cmd rad, thrust_cmd m/s^2].

        Returns:
            Collective thrust T (B,) [N] along body z and body moments M (B, 3) [N m].
        """
        z = self._registers(s, None)
        u = np.asarray(u, dtype=float).reshape(z.shape[1], NU)
        self._set_command(z, u)
        self._control(z, u[:, 2])
        return z[_A] * self.params.mass, (z[_ALPHA] * self._inertia[:, None]).T.copy()

    def derivative(self, s: np.ndarray, thrust: np.ndarray, moment: np.ndarray,
                   f_ext: np.ndarray | None = None) -> np.ndarray:
        """Time derivative ds/dt (B, 13) of full states s (B, 13).

        Args:
            s: full states (B, 13).
            thrust: collective thrust (B,) [N] along body z (not clipped here).
            moment: body moments (B, 3) [N m].
            f_ext: external world force (B, 3) [N] (wind), zero if None.
        """
        z = self._registers(s, f_ext)
        b = z.shape[1]
        z[_A] = np.asarray(thrust, dtype=float).reshape(b) * self._inv_mass
        z[_ALPHA] = np.asarray(moment, dtype=float).reshape(b, 3).T / self._inertia[:, None]
        out = np.empty((NX_FULL, b))
        self._f(z, out)
        return out.T.copy()

    def integrate(self, s: np.ndarray, u: np.ndarray, f_ext: np.ndarray | None = None,
                  n_physics_steps: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Fly commands u, held, through the closed attitude loop for n physics steps.

        The attitude controller runs at the first physics step and every
        ``substeps_per_control`` steps after it; its thrust and moments are held in between.

        Args:
            s: initial full states (B, 13).
            u: commands (B, 3), held over the whole interval (not clipped here: the caller
                owns the actuator range, see :class:`tubeaug.sim.flight.FlightEnv`).
            f_ext: external world force (B, 3) [N], held; zero if None.
            n_physics_steps: number of RK4 steps (default: one controller period); a multiple
                of ``substeps_per_control``.

        Returns:
            (s_final (B, 13), s_substeps (B, n, 13)): the state after each physics step, the
            last one equal to s_final.
        """
        n_ctrl = self.substeps_per_control
        n = n_ctrl if n_physics_steps is None else int(n_physics_steps)
        require(n > 0 and n % n_ctrl == 0, "n_physics_steps",
                f"must be a positive multiple of {n_ctrl}, got {n_physics_steps}")
        z = self._registers(s, f_ext)
        b = z.shape[1]
        u = np.asarray(u, dtype=float).reshape(b, NU)
        self._set_command(z, u)
        a_cmd = u[:, 2].copy()
        st = z[:NX_FULL].copy()
        subs = np.empty((n, NX_FULL, b))
        work = _Workspace(b)
        for k in range(n):
            z[:NX_FULL] = st
            if k % n_ctrl == 0:
                self._control(z, a_cmd)
            self._rk4(z, st, work)
            subs[k] = st
        return st.T.copy(), np.ascontiguousarray(subs.transpose(2, 0, 1))

    def integrate_wrench(self, s: np.ndarray, thrust: np.ndarray, moment: np.ndarray,
                         f_ext: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Open loop: apply a given thrust/moment per physics step (no attitude controller).

        Args:
            s: initial full states (B, 13).
            thrust: collective thrust (B, n) [N] for each physics step (not clipped).
            moment: body moments (B, n, 3) [N m] for each physics step.
            f_ext: external world force (B, 3) [N], held; zero if None.

        Returns:
            (s_final (B, 13), s_substeps (B, n, 13)).
        """
        z = self._registers(s, f_ext)
        b = z.shape[1]
        a_t = np.asarray(thrust, dtype=float).reshape(b, -1).T * self._inv_mass
        n = a_t.shape[0]
        alpha = np.asarray(moment, dtype=float).reshape(b, n, 3).transpose(1, 2, 0)
        alpha = alpha / self._inertia[None, :, None]
        st = z[:NX_FULL].copy()
        subs = np.empty((n, NX_FULL, b))
        work = _Workspace(b)
        for k in range(n):
            z[:NX_FULL] = st
            z[_A] = a_t[k]
            z[_ALPHA] = alpha[k]
            self._rk4(z, st, work)
            subs[k] = st
        return st.T.copy(), np.ascontiguousarray(subs.transpose(2, 0, 1))

    # ------------------------------------------------------------------ internals

    def _registers(self, s: np.ndarray, f_ext: np.ndarray | None) -> np.ndarray:
        """Register array z (n_rows, B) holding the states s (B, 13) and the force f_ext."""
        s = np.asarray(s, dtype=float)
        require(s.ndim == 2 and s.shape[1] == NX_FULL, "s",
                f"expected full states of shape (B, {NX_FULL}), got {s.shape}")
        b = s.shape[0]
        z = np.zeros((_N_ROWS, b))
        z[:NX_FULL] = s.T
        z[_ROW["one"]] = 1.0
        if f_ext is not None:
            z[_FORCE] = np.asarray(f_ext, dtype=float).reshape(b, 3).T * self._inv_mass
        z[_ROW["fz"]] -= self._g
        return z

    @staticmethod
    def _set_command(z: np.ndarray, u: np.ndarray) -> None:
        """R_d = Ry(pitch_cmd) Rx(roll_cmd) into the registers."""
        cr, sr = np.cos(u[:, 0]), np.sin(u[:, 0])
        cp, sp = np.cos(u[:, 1]), np.sin(u[:, 1])
        d = z[_RD]
        d[0], d[1], d[2] = cp, sp * sr, sp * cr
        d[3], d[4], d[5] = 0.0, cr, -sr
        d[6], d[7], d[8] = -sp, cp * sr, cp * cr

    def _control(self, z: np.ndarray, a_cmd: np.ndarray) -> None:
        """Attitude loop on the state in z: writes T/m and M/J into the registers."""
        _ROTATION(z, z[_R])
        self._moments(z, z[_ALPHA])
        tilt = np.maximum(z[_ROW["r22"]], 1e-6)
        np.minimum(np.maximum((self._g + a_cmd) / tilt, self._a_min), self._a_max, out=z[_A])

    def _f(self, z: np.ndarray, out: np.ndarray) -> None:
        """ds/dt (13, B) of the state in z[:13] into out."""
        v = z[3:6]
        sq = v * v
        np.sqrt(sq[0] + sq[1] + sq[2], out=z[_SPEED])
        self._dynamics(z, out)

    def _rk4(self, z: np.ndarray, st: np.ndarray, wk: _Workspace) -> None:
        """One RK4 step of length physics_dt in place on st (13, B), whose value z[:13] holds;
        renormalises q. Leaves z[:13] at the last stage state."""
        h = self.physics_dt
        zs = z[:NX_FULL]
        self._f(z, wk.k1)
        np.multiply(wk.k1, 0.5 * h, out=zs)
        zs += st
        self._f(z, wk.k2)
        np.multiply(wk.k2, 0.5 * h, out=zs)
        zs += st
        self._f(z, wk.k3)
        np.multiply(wk.k3, h, out=zs)
        zs += st
        self._f(z, wk.k4)
        wk.k2 += wk.k3
        wk.k2 *= 2.0
        wk.k2 += wk.k1
        wk.k2 += wk.k4
        wk.k2 *= h / 6.0
        st += wk.k2
        q = st[6:10]
        qq = q * q
        q /= np.sqrt(qq[0] + qq[1] + qq[2] + qq[3])


class _Workspace:
    """Preallocated RK4 stage buffers for a batch of B vehicles."""

    def __init__(self, b: int) -> None:
        self.k1 = np.empty((NX_FULL, b))
        self.k2 = np.empty((NX_FULL, b))
        self.k3 = np.empty((NX_FULL, b))
        self.k4 = np.empty((NX_FULL, b))
