"""Placing a mesh file's coordinates in the world frame: an up-axis convention, then a similarity.

A file's point p_file becomes p_world = M · U · p_file (homogeneous 4 × 4 matrices), where

* U turns the file's up axis into the world's z: ``"z"`` (identity: COLMAP, Kimera, Meshroom's
  OBJ) or ``"y"`` (glTF by specification, most OBJ exports of Blender, Unity, phone scanners):
  a rotation of +90° about x, (x, y, z) ↦ (x, −z, y). This is the conversion Blender's glTF
  importer makes: the file's +y becomes +z and its +z (glTF's "forward") becomes −y; handedness
  is kept, nothing is mirrored.
* M is a similarity: a uniform positive scale times a rotation, plus a translation. It is given
  either as scale s, ZYX Euler angles (R = Rz(yaw) Ry(pitch) Rx(roll)) and translation t,
  M = [s R | t], or directly as a 4 × 4 matrix (row-major, last row 0 0 0 1).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tubeaug.dynamics.state import rotmat_from_euler
from tubeaug.errors import ConfigError

#: Up-axis conventions a mesh file may follow.
UP_AXES = ("z", "y")
#: Relative tolerance on a matrix's singular values and last row (printed matrices round).
SIMILARITY_RTOL = 1e-4

Matrix4 = tuple[
    tuple[float, float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float, float],
]


def up_to_z(up: str) -> np.ndarray:
    """The rotation U (3, 3) that turns a file's ``up`` axis ("z" or "y") into the world's z."""
    if up == "z":
        return np.eye(3)
    if up == "y":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    raise ConfigError("world.up", f"must be one of {UP_AXES}, got {up!r}")


def as_matrix4(value: object, field: str) -> Matrix4:
    """A 4 × 4 matrix given as 4 rows of 4 numbers or as 16 numbers (row-major), as nested tuples.

    Raises:
        ConfigError: for ``field`` when the value has another shape or is not finite.
    """
    try:
        m = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a 4 x 4 matrix of numbers, got {value!r}") from None
    if m.shape == (16,):
        m = m.reshape(4, 4)
    if m.shape != (4, 4):
        raise ConfigError(field, "must be a 4 x 4 matrix (4 rows of 4 numbers, or 16 numbers "
                                 f"row by row), got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ConfigError(field, "must be finite")
    return tuple(tuple(float(x) for x in row) for row in m)  # type: ignore[return-value]


def similarity_parts(matrix: np.ndarray | Sequence, field: str = "world.matrix"
                     ) -> tuple[float, np.ndarray, np.ndarray]:
    """Split a similarity transform into (scale, rotation (3, 3), translation (3,)).

    The matrix must be [s R | t; 0 0 0 1] with s > 0 and R a rotation (orthonormal, det +1),
    up to a relative rounding of ``SIMILARITY_RTOL``.

    Raises:
        ConfigError: for ``field``, saying which property fails: the last row, a reflection
            (det < 0), a singular block, or unequal singular values (non-uniform scale or shear).
    """
    m = np.asarray(as_matrix4(matrix, field), dtype=float)
    a = m[:3, :3]
    norm = max(float(np.abs(a).max()), 1e-300)
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=SIMILARITY_RTOL):
        raise ConfigError(field, f"last row must be 0 0 0 1 (no projective part), got "
                                 f"{' '.join(f'{x:g}' for x in m[3])}")
    det = float(np.linalg.det(a))
    sv = np.linalg.svd(a, compute_uv=False)
    if sv[-1] <= SIMILARITY_RTOL * norm:
        raise ConfigError(field, "is singular: its 3 x 3 block flattens the mesh (singular "
                                 f"values {', '.join(f'{s:.4g}' for s in sv)})")
    if det < 0:
        raise ConfigError(field, f"is a reflection (determinant {det:.4g} < 0): it would mirror "
                                 "the mesh; a similarity is a positive uniform scale times a "
                                 "rotation")
    if sv[0] / sv[-1] - 1.0 > SIMILARITY_RTOL:
        raise ConfigError(field, "is not a similarity: its 3 x 3 block must be a uniform scale "
                                 "times a rotation, but its singular values (the scales along "
                                 f"its principal axes) are {', '.join(f'{s:.6g}' for s in sv)}"
                                 " (non-uniform scale or shear)")
    scale = float(np.cbrt(det))
    return scale, a / scale, m[:3, 3].copy()


def similarity_matrix(scale: float, rotation_deg: Sequence[float],
                      translation: Sequence[float]) -> np.ndarray:
    """M (4, 4) = [scale R | translation], R = Rz(yaw) Ry(pitch) Rx(roll) of ``rotation_deg``."""
    m = np.eye(4)
    roll, pitch, yaw = np.radians(np.asarray(rotation_deg, dtype=float))
    m[:3, :3] = float(scale) * rotmat_from_euler(roll, pitch, yaw)
    m[:3, 3] = np.asarray(translation, dtype=float)
    return m


def file_to_world(up: str, matrix: np.ndarray) -> np.ndarray:
    """The placement M · U (4, 4) of a file with up axis ``up`` and similarity ``matrix``."""
    u = np.eye(4)
    u[:3, :3] = up_to_z(up)
    return np.asarray(matrix, dtype=float) @ u


def apply(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (N, 3) transformed by the 4 × 4 affine ``matrix`` (float64)."""
    m = np.asarray(matrix, dtype=float)
    return np.asarray(points, dtype=float) @ m[:3, :3].T + m[:3, 3]
