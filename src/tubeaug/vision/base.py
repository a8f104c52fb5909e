"""The rendering contract: camera poses in, grayscale images out."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from tubeaug.vision.camera import CameraConfig


@runtime_checkable
class ViewRenderer(Protocol):
    """Renders the views of a pinhole camera from many poses at once.

    Implementations: :class:`tubeaug.vision.renderer.Renderer` (one EGL context in this process)
    and :class:`tubeaug.vision.pool.RendererPool` (one per worker process). Both are context
    managers; ``close`` releases the GL context or the workers.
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
