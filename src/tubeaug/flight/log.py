"""A flight log as read from (or written to) a bag: the raw streams, each with its time stamps.

Every stream keeps the bag's own units and frames (nanosecond header stamps; ENU world, FLU
body); :mod:`tubeaug.flight.sync` turns them into the project's control steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.lens import Lens


def _stamps(name: str, value: np.ndarray, n: int) -> np.ndarray:
    s = np.asarray(value)
    require(s.dtype.kind in "iu" and s.shape == (n,), name,
            f"must be {n} integer nanosecond stamps, got {s.dtype} {s.shape}")
    s = s.astype(np.int64)
    require(bool(np.all(np.diff(s) > 0)), name, "time stamps must increase strictly")
    return s


@dataclass(frozen=True, eq=False)
class Stream:
    """One stamped vector stream.

    Attributes:
        stamps_ns: (T,) header stamps [ns], strictly increasing.
        values: (T, D) float64 values (the topic's layout, docs/flight-logs.md).
    """

    stamps_ns: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=float)
        require(v.ndim == 2 and len(v) > 0, "stream.values", f"must be (T, D), got {v.shape}")
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "stamps_ns", _stamps("stream.stamps_ns", self.stamps_ns, len(v)))

    def __len__(self) -> int:
        return len(self.values)

    @property
    def times_s(self) -> np.ndarray:
        """(T,) stamps [s] (float, for synchronisation)."""
        return self.stamps_ns.astype(float) * 1e-9


@dataclass(frozen=True, eq=False)
class FlightLog:
    """The streams of one flight.

    Attributes:
        frames: (F, H, W) uint8 grey camera frames (mono8, or rgb8/bgr8 converted to grey).
        frame_stamps_ns: (F,) their capture stamps [ns].
        lens: the camera's calibration from ``camera_info`` (None: the log has none).
        odometry: (M, 13) [position (3, ENU world, m), orientation (4, ROS [x, y, z, w], R_IB),
            linear twist (3, FLU body, m/s), angular twist (3, FLU body, rad/s)].
        odometry_stamps_ns: (M,) [ns].
        world_frame: the odometry's ``header.frame_id``.
        body_frame: its ``child_frame_id``.
        plan: the expert's x_bar (8) and u_bar (3) per control step, or None.
        command: the commands sent (3) [roll_cmd, pitch_cmd, thrust_cmd], or None.
        wind: the simulator's wind force (3) [N, world], or None.
        encoding: the image topic's encoding ("mono8", "rgb8", "bgr8" or "jpeg"/"png").
    """

    frames: np.ndarray
    frame_stamps_ns: np.ndarray
    lens: Lens | None
    odometry: np.ndarray
    odometry_stamps_ns: np.ndarray
    world_frame: str = "odom"
    body_frame: str = "base_link"
    plan: Stream | None = None
    command: Stream | None = None
    wind: Stream | None = None
    encoding: str = "mono8"

    def __post_init__(self) -> None:
        f = np.asarray(self.frames)
        require(f.dtype == np.uint8 and f.ndim == 3 and len(f) > 0, "flight.frames",
                f"must be (F, H, W) uint8 grey frames, got {f.dtype} {f.shape}")
        object.__setattr__(self, "frame_stamps_ns",
                           _stamps("flight.frame_stamps_ns", self.frame_stamps_ns, len(f)))
        o = np.asarray(self.odometry, dtype=float)
        require(o.ndim == 2 and o.shape[1] == 13 and len(o) > 0, "flight.odometry",
                f"must be (M, 13), got {o.shape}")
        require(bool(np.all(np.isfinite(o))), "flight.odometry", "holds NaN or infinite values")
        object.__setattr__(self, "odometry", o)
        object.__setattr__(self, "odometry_stamps_ns",
                           _stamps("flight.odometry_stamps_ns", self.odometry_stamps_ns, len(o)))

    @property
    def frame_times_s(self) -> np.ndarray:
        return self.frame_stamps_ns.astype(float) * 1e-9

    @property
    def odometry_times_s(self) -> np.ndarray:
        return self.odometry_stamps_ns.astype(float) * 1e-9


def same_log(a: FlightLog, b: FlightLog) -> bool:
    """Whether two logs hold exactly the same streams (bit for bit; a round trip's check)."""
    def eq(x: object, y: object) -> bool:
        if x is None or y is None:
            return x is None and y is None
        if isinstance(x, Stream) and isinstance(y, Stream):
            return eq(x.stamps_ns, y.stamps_ns) and eq(x.values, y.values)
        return bool(np.array_equal(np.asarray(x), np.asarray(y)))

    return (eq(a.frames, b.frames) and eq(a.frame_stamps_ns, b.frame_stamps_ns)
            and a.lens == b.lens and eq(a.odometry, b.odometry)
            and eq(a.odometry_stamps_ns, b.odometry_stamps_ns)
            and a.world_frame == b.world_frame and a.body_frame == b.body_frame
            and all(eq(getattr(a, n), getattr(b, n)) for n in ("plan", "command", "wind")))
