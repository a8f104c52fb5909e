"""Capture-to-command latency: whole control steps in a FIFO, the rest in the render time.

A latency L [s] at control period T [s] is d = floor(L / T) whole steps (:func:`delay_steps`)
plus a remainder r = L - d T < T (:func:`latency_remainder`). At step k the policy acts on the
frame pushed d steps before (:class:`FrameDelay`), and that frame is rendered r seconds before
its step's state (the runner's sub-frame times, ``formation.CameraEpisodes.time_offsets``): the
policy sees the world as it was L seconds ago, exactly, at any control period. Before d frames
exist (an episode's first steps) its first frame stands in for the older ones, as a camera that
was already streaming the same view.
"""

from __future__ import annotations

import numpy as np

from tubeaug.errors import require

#: slack of the floor, so that 0.3 s / 0.1 s is 3 steps despite binary fractions
_EPS = 1e-9


def delay_steps(latency_s: float, period_s: float) -> int:
    """d = floor(latency / period) whole control steps of ``latency_s`` [s] at ``period_s``."""
    require(period_s > 0, "period_s", f"must be positive, got {period_s}")
    require(latency_s >= 0, "sensor.latency_s", f"must be >= 0, got {latency_s}")
    return int(np.floor(latency_s / period_s + _EPS))


def latency_remainder(latency_s: float, period_s: float) -> float:
    """The latency's part below a whole step [s], in [0, period) (0 within rounding)."""
    r = latency_s - delay_steps(latency_s, period_s) * period_s
    return 0.0 if r < _EPS * period_s else float(r)


class FrameDelay:
    """Per-episode FIFOs that return the frames pushed ``steps`` pushes ago.

    Episodes are rows 0 .. n-1; each :meth:`push` carries the frames of the rows still flying,
    so an episode that ended is simply not pushed any more.
    """

    def __init__(self, steps: int, n: int = 1) -> None:
        require(steps >= 0, "steps", f"must be >= 0, got {steps}")
        require(n >= 1, "episodes", f"must be >= 1, got {n}")
        self.steps, self.n = steps, n
        self._ring: np.ndarray | None = None  # (n, steps, H, W)
        self._head = np.zeros(n, dtype=int)
        self._started = np.zeros(n, dtype=bool)

    def push(self, frames: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Push this step's frames (n_rows, H, W) of ``rows`` (default all); return those
        pushed ``steps`` steps ago by the same rows."""
        if self.steps == 0:
            return frames
        rows = np.arange(self.n) if rows is None else np.asarray(rows, dtype=int)
        require(len(rows) == len(frames), "frames", f"one frame per row: {len(frames)} frames "
                                                    f"for {len(rows)} rows")
        if self._ring is None:
            self._ring = np.empty((self.n, self.steps, *frames.shape[1:]), frames.dtype)
        ring = self._ring
        fresh = ~self._started[rows]
        if fresh.any():  # a new stream: its first frame stands in for the older ones
            ring[rows[fresh]] = frames[fresh][:, None]
            self._started[rows[fresh]] = True
        head = self._head[rows]
        out = ring[rows, head].copy()
        ring[rows, head] = frames
        self._head[rows] = (head + 1) % self.steps
        return out
