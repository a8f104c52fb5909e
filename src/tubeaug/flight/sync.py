"""A flight log's streams on the control steps: nearest estimate and nearest frame per step.

Control step t (period dt) is at time t0 + t dt, t0 = the first estimate's stamp plus
``sync.start_s``. Its estimate is the odometry sample nearest to that time, its frame the one
nearest to the step's capture time t0 + t dt - latency (the camera's capture-to-command
latency: the frame a controller acting at the step had), no earlier than the first frame (a
camera's first frame stands for the steps before it). Both must lie within their tolerance,
and neither stream may have a gap longer than ``sync.max_gap_s`` over the steps used;
otherwise the import is refused naming the topic, the step and the offset. The camera rate may
differ from the control rate (30 Hz frames, 100 Hz odometry, 10 Hz control).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tubeaug.errors import require
from tubeaug.flight.config import ImportConfig
from tubeaug.flight.frames import odometry_to_linear
from tubeaug.flight.log import FlightLog

#: a demonstration shorter than this many control steps is refused
MIN_STEPS = 10


@dataclass(frozen=True, eq=False)
class SyncedFlight:
    """A log on its control steps.

    Attributes:
        o: (T, 8) the estimate at each step, project frames [p, v (world), roll, pitch].
        frames: (T, H, W) uint8 the frame of each step.
        x_frame: (T, 8) the estimate nearest to each frame's own stamp (its camera pose).
        frame_times_s: (T,) those frames' times since t0 [s].
        odometry_offset_s: (T,) estimate stamp minus step time [s].
        frame_offset_s: (T,) frame stamp minus capture time [s].
        max_yaw_rad: the largest |yaw| of the estimates used [rad].
        dt: the control period [s].
        t0_ns: the stamp of step 0 [ns].
    """

    o: np.ndarray
    frames: np.ndarray
    x_frame: np.ndarray
    frame_times_s: np.ndarray
    odometry_offset_s: np.ndarray
    frame_offset_s: np.ndarray
    max_yaw_rad: float
    dt: float
    t0_ns: int

    def __len__(self) -> int:
        return len(self.o)


def _nearest(times: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index of the entry of sorted ``times`` nearest to each target."""
    i = np.clip(np.searchsorted(times, targets), 1, len(times) - 1)
    left = targets - times[i - 1] <= times[i] - targets
    return np.where(left, i - 1, i) if len(times) > 1 else np.zeros(len(targets), int)


def synchronise(log: FlightLog, dt: float, max_steps: int, latency_s: float,
                cfg: ImportConfig | None = None) -> SyncedFlight:
    """The control steps of ``log`` (see the module docstring); at most ``max_steps``.

    Raises:
        ConfigError: too short a log, an offset beyond a tolerance, a gap, a yaw beyond the
            tolerance (each naming its topic and the step).
    """
    cfg = cfg if cfg is not None else ImportConfig()
    sync, topics = cfg.sync, cfg.topics
    t_odo = (log.odometry_stamps_ns - log.odometry_stamps_ns[0]).astype(float) * 1e-9
    t_img = (log.frame_stamps_ns - log.odometry_stamps_ns[0]).astype(float) * 1e-9
    span = t_odo[-1] - sync.start_s
    n = min(max_steps, int(np.floor(span / dt + 1e-9)) + 1) if span >= 0 else 0
    require(n >= MIN_STEPS, topics.odometry,
            f"covers {n} control steps of {dt} s after start_s {sync.start_s} s; need at least "
            f"{MIN_STEPS}")
    steps = sync.start_s + dt * np.arange(n)
    io = _nearest(t_odo, steps)
    off_o = t_odo[io] - steps
    _within(off_o, sync.odometry_tolerance_s, topics.odometry, dt)
    capture = np.maximum(steps - latency_s, t_img[0])
    ii = _nearest(t_img, capture)
    off_i = t_img[ii] - capture
    _within(off_i, sync.image_tolerance_s, topics.image, dt)
    for name, t, lo, hi in ((topics.odometry, t_odo, io[0], io[-1]),
                            (topics.image, t_img, ii[0], ii[-1])):
        gaps = np.diff(t[lo:hi + 1])
        if gaps.size:
            k = int(np.argmax(gaps))
            require(gaps[k] <= sync.max_gap_s, name,
                    f"a gap of {gaps[k]:.3f} s at {t[lo + k]:.3f} s exceeds max_gap_s "
                    f"{sync.max_gap_s} s")
    x, yaw = odometry_to_linear(log.odometry[:, 0:3], log.odometry[:, 3:7],
                                log.odometry[:, 7:10])
    used = np.abs(yaw[io[0]:io[-1] + 1])
    k = int(np.argmax(used))
    require(used[k] <= sync.yaw_tolerance_rad, f"{topics.odometry}.pose.orientation",
            f"yaw {used[k]:.3f} rad at {t_odo[io[0] + k]:.2f} s exceeds the tolerance "
            f"{sync.yaw_tolerance_rad} rad (the expert's model holds yaw at 0: fly or rotate "
            "the world frame so the vehicle faces +x)")
    x_frame = x[_nearest(t_odo, t_img[ii])]
    off_f = t_odo[_nearest(t_odo, t_img[ii])] - t_img[ii]
    _within(off_f, sync.odometry_tolerance_s, f"{topics.odometry} (at the frames' stamps)", dt)
    return SyncedFlight(o=x[io], frames=log.frames[ii], x_frame=x_frame,
                        frame_times_s=t_img[ii] - sync.start_s, odometry_offset_s=off_o,
                        frame_offset_s=off_i, max_yaw_rad=float(used[k]), dt=dt,
                        t0_ns=int(log.odometry_stamps_ns[0] + round(sync.start_s * 1e9)))


def _within(offset: np.ndarray, tol: float, topic: str, dt: float) -> None:
    bad = np.flatnonzero(np.abs(offset) > tol)
    k = int(bad[0]) if bad.size else 0
    require(bad.size == 0, topic,
            f"no message within {tol} s of control step {k} (t = {k * dt:.2f} s): the nearest "
            f"is {offset[k]:+.4f} s away")
