"""Capture-to-command latency: a FIFO of frames between the camera and the policy.

The latency L [s] is applied by the runner at its control period T [s] as a delay of
d = round(L / T) control steps (:func:`delay_steps`): at step k the policy acts on the frame
captured at step k - d. A runner pushes each step's captured frames and feeds the policy what
:meth:`FrameDelay.push` returns. Before d frames exist (the episode's first steps) the first
frame stands in for the older ones, as a camera that was already streaming the same view.
Latency finer than T (e.g. 30 ms at 10 Hz) is rounded to whole steps; a runner that needs it
exactly renders the frame at t - L instead (the sub-frame poses of formation.py).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from tubeaug.errors import require


def delay_steps(latency_s: float, period_s: float) -> int:
    """d = round(latency / period) control steps (half rounds to even) for ``latency_s`` [s]
    at control period ``period_s`` [s]."""
    require(period_s > 0, "period_s", f"must be positive, got {period_s}")
    require(latency_s >= 0, "sensor.latency_s", f"must be >= 0, got {latency_s}")
    return int(round(latency_s / period_s))


class FrameDelay:
    """A FIFO that returns the frames pushed ``steps`` pushes ago (per episode batch)."""

    def __init__(self, steps: int) -> None:
        require(steps >= 0, "steps", f"must be >= 0, got {steps}")
        self.steps = steps
        self._queue: deque[np.ndarray] = deque()

    def reset(self) -> None:
        """Forget the frames (a new episode)."""
        self._queue.clear()

    def push(self, frames: np.ndarray) -> np.ndarray:
        """Push this step's frames (B, H, W); return those of ``steps`` steps ago."""
        if self.steps == 0:
            return frames
        if not self._queue:
            self._queue.extend([frames] * self.steps)
        self._queue.append(frames)
        return self._queue.popleft()
