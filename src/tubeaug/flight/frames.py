"""ROS frames (REP 103/105) to the project's frames and back.

The project's world frame I is gravity-aligned, z up, right-handed; its body frame B is x
forward, y left, z up (:mod:`tubeaug.dynamics.state`); its camera frame is OpenCV's (x right,
y down, z forward). REP 103/105 use the same axes: an ENU world frame (``odom``, ``map``:
x east, y north, z up), an FLU body frame (``base_link``: x forward, y left, z up) and the
camera optical frame (x right, y down, z forward). So a log's odometry frame IS the world
frame I (positions unchanged) and ``base_link`` IS the body frame B. What changes:

* the orientation: ROS quaternions are [x, y, z, w], the project's [w, x, y, z]; the linear
  state keeps ZYX roll and pitch and holds yaw at 0, so a log whose yaw leaves a tolerance
  is refused (the expert's model has no yaw);
* the velocity: ``nav_msgs/Odometry``'s twist is in the child (body) frame (REP 105), the
  project's v is in the world frame: v_I = R_IB v_B.

NED/FRD frames (PX4's own convention) are not these frames and are refused by name.
"""

from __future__ import annotations

import numpy as np

from tubeaug.dynamics.state import (
    euler_from_rotmat,
    quat_from_euler,
    quat_to_rotmat,
    rotmat_from_euler,
)


def ros_quat_to_wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    """[w, x, y, z] (..., 4) of ROS quaternions [x, y, z, w] (..., 4), normalised."""
    q = np.asarray(q_xyzw, dtype=float)
    out = np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def wxyz_to_ros_quat(q_wxyz: np.ndarray) -> np.ndarray:
    """ROS quaternions [x, y, z, w] (..., 4) of [w, x, y, z] ones."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def odometry_to_linear(position: np.ndarray, q_xyzw: np.ndarray, v_body: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Linear states x (T, 8) [p (world, m), v (world, m/s), roll, pitch (rad)] and yaw (T,)
    [rad] of odometry samples: position (T, 3) in the ENU world frame, orientation R_IB as
    ROS quaternions (T, 4) [x, y, z, w], linear twist (T, 3) in the FLU body frame."""
    r = quat_to_rotmat(ros_quat_to_wxyz(q_xyzw))
    eul = euler_from_rotmat(r)
    v_world = np.einsum("tij,tj->ti", r, np.asarray(v_body, dtype=float))
    x = np.concatenate([np.asarray(position, dtype=float), v_world, eul[:, :2]], axis=1)
    return x, eul[:, 2]


def linear_to_odometry(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position (T, 3) world, ROS quaternions (T, 4) [x, y, z, w], linear twist (T, 3) in
    the body frame) of linear states x (T, 8), yaw 0: the inverse of
    :func:`odometry_to_linear`."""
    x = np.asarray(x, dtype=float)
    r = rotmat_from_euler(x[:, 6], x[:, 7], 0.0)
    v_body = np.einsum("tji,tj->ti", r, x[:, 3:6])
    return x[:, 0:3].copy(), wxyz_to_ros_quat(quat_from_euler(x[:, 6], x[:, 7])), v_body


#: frame names that are NED/FRD (PX4, aerospace), not REP 103's ENU/FLU
NED_MARKERS = ("ned", "frd")


def is_ned(frame_id: str) -> bool:
    """Whether a frame name says it is NED or FRD (``odom_ned``, ``base_link_frd``, ...)."""
    name = frame_id.lower().strip("/")
    return any(name == m or name.endswith("_" + m) or name.startswith(m + "_")
               for m in NED_MARKERS)
