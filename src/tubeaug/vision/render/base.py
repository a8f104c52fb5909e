"""The rendering contract: camera poses in, grayscale images out."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses


@runtime_checkable
class ViewRenderer(Protocol):
    """Renders the views of a pinhole camera from many poses at once.

    Implementations: :class:`tubeaug.vision.render.renderer.Renderer` (one EGL context in this
    process) and :class:`tubeaug.vision.render.pool.RendererPool` (one per worker process). Both
    are context managers; ``close`` releases the GL context or the workers.
    """

    camera: CameraConfig

    def render(self, poses: np.ndarray) -> np.ndarray:
        """Images (B, H, W) uint8 of camera poses T_IC (B, 4, 4) (OpenCV camera frame to world).

        Deterministic: equal poses give equal bytes. White (255) where no surface is seen.
        """
        ...

    def render_states(self, x: np.ndarray) -> np.ndarray:
        """Images (B, H, W) uint8 seen from linear states x (B, 8) through T_IB(x) T_BC."""
        ...

    def close(self) -> None:
        """Release the GL context(s)."""
        ...


def check_poses(poses: np.ndarray) -> np.ndarray:
    """``poses`` as a float array (B, 4, 4) of finite camera poses, or a ConfigError."""
    poses = np.asarray(poses, dtype=float)
    require(poses.ndim == 3 and poses.shape[1:] == (4, 4), "poses",
            f"must have shape (B, 4, 4), got {poses.shape}")
    require(bool(np.all(np.isfinite(poses))), "poses", "must be finite")
    return poses


class StateRendering:
    """``render_states`` for any renderer with ``camera`` and ``render(poses)``."""

    camera: CameraConfig

    def render(self, poses: np.ndarray) -> np.ndarray:  # pragma: no cover - implemented below
        raise NotImplementedError

    def render_states(self, x: np.ndarray) -> np.ndarray:
        """Images (B, H, W) uint8 seen from linear states x (B, 8) [p, v, roll, pitch]."""
        x = np.asarray(x, dtype=float)
        require(x.ndim == 2 and x.shape[1] == 8, "states", f"must have shape (B, 8), got {x.shape}")
        return self.render(camera_poses(x, self.camera))
