"""State layouts and frame conventions shared by every part of the project.

Frames: world frame I is gravity-aligned with z up (x forward along the room's long side).
Body frame B: x forward, y left, z up along the collective thrust. Attitude is the rotation
R_IB (body to world), stored as a unit quaternion [w, x, y, z]. Roll phi, pitch theta and yaw psi
are ZYX (intrinsic yaw-pitch-roll) Euler angles: R_IB = Rz(psi) Ry(theta) Rx(phi). Yaw is held at 0.
With psi = 0 the body z axis is R_IB e3 = [cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)],
so positive pitch accelerates towards +x and positive roll towards -y.

Full nonlinear state (13): p (3, world, m), v (3, world, m/s), q (4, [w, x, y, z]),
omega (3, body rates, rad/s).

Linear (expert) state x (8): [p (3), v (3), roll, pitch] -- the paper's x.
Commands u (3): [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2)], where thrust_cmd is the
collective thrust acceleration minus gravity, a = T/m - g, along the body z axis after the
attitude loop's tilt compensation (see ``tubeaug.dynamics.quadrotor``). Hover is u = 0.
"""

from __future__ import annotations

import numpy as np

# Full nonlinear state (13).
POS = slice(0, 3)
VEL = slice(3, 6)
QUAT = slice(6, 10)
OMEGA = slice(10, 13)
NX_FULL = 13

# Linear model state (8) and command (3).
NX = 8
NU = 3
LIN_POS = slice(0, 3)
LIN_VEL = slice(3, 6)
LIN_TILT = slice(6, 8)
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch")
INPUT_NAMES = ("roll_cmd", "pitch_cmd", "thrust_cmd")
# o_other = S C x: velocity and tilt (what the policy measures besides the image).
OTHER_INDEX = np.array([3, 4, 5, 6, 7])


def quat_from_euler(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray | float = 0.0
                    ) -> np.ndarray:
    """Unit quaternions [w, x, y, z] (..., 4) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    roll = np.asarray(roll, dtype=float)
    pitch = np.asarray(pitch, dtype=float)
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), roll.shape)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def quat_to_rotmat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) R_IB of unit quaternions q (..., 4) [w, x, y, z]."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def euler_from_rotmat(r: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (..., 3) [roll, pitch, yaw] of rotation matrices (..., 3, 3)."""
    r = np.asarray(r, dtype=float)
    roll = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    pitch = np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def rotmat_from_euler(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray | float = 0.0
                      ) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), shape (..., 3, 3)."""
    return quat_to_rotmat(quat_from_euler(roll, pitch, yaw))


def full_to_linear(s: np.ndarray) -> np.ndarray:
    """Linear-model state x (..., 8) [p, v, roll, pitch] of full states s (..., 13)."""
    s = np.asarray(s, dtype=float)
    eul = euler_from_rotmat(quat_to_rotmat(s[..., QUAT]))
    return np.concatenate([s[..., POS], s[..., VEL], eul[..., :2]], axis=-1)


def linear_to_full(x: np.ndarray) -> np.ndarray:
    """Full state (..., 13) with zero yaw and zero body rates from linear states x (..., 8)."""
    x = np.asarray(x, dtype=float)
    s = np.zeros(x.shape[:-1] + (NX_FULL,))
    s[..., POS] = x[..., LIN_POS]
    s[..., VEL] = x[..., LIN_VEL]
    s[..., QUAT] = quat_from_euler(x[..., 6], x[..., 7], 0.0)
    return s


def pose_from_linear(x: np.ndarray) -> np.ndarray:
    """Homogeneous body poses T_IB (..., 4, 4) of linear states x (..., 8), yaw 0."""
    x = np.asarray(x, dtype=float)
    t = np.zeros(x.shape[:-1] + (4, 4))
    t[..., :3, :3] = rotmat_from_euler(x[..., 6], x[..., 7], 0.0)
    t[..., :3, 3] = x[..., LIN_POS]
    t[..., 3, 3] = 1.0
    return t
