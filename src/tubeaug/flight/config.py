"""Which topics a flight log holds and how it is synchronised (``tubeaug flight import``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tubeaug.errors import require


@dataclass(frozen=True)
class Topics:
    """The topics of a flight log (``docs/flight-logs.md``).

    Attributes:
        image: ``sensor_msgs/msg/Image`` (mono8, rgb8 or bgr8), the vehicle's camera.
        compressed_image: ``sensor_msgs/msg/CompressedImage`` (JPEG or PNG), read when
            ``image`` is absent.
        camera_info: ``sensor_msgs/msg/CameraInfo`` (plumb_bob or equidistant); optional when a
            calibration file is given.
        odometry: ``nav_msgs/msg/Odometry``: the state estimate, pose in an ENU world frame,
            twist in the FLU body frame (REP 105).
        plan: optional ``std_msgs/msg/Float64MultiArray``: the expert's x_bar (8) and u_bar (3)
            per control step.
        command: optional ``geometry_msgs/msg/Vector3Stamped``: the command sent
            [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2)] as (x, y, z).
        wind: optional ``geometry_msgs/msg/Vector3Stamped``: the simulator's wind force [N],
            world frame (a diagnostic of simulated flights).
    """

    image: str = "/camera/image_raw"
    compressed_image: str = "/camera/image_raw/compressed"
    camera_info: str = "/camera/camera_info"
    odometry: str = "/odom"
    plan: str = "/tubeaug/plan"
    command: str = "/tubeaug/command"
    wind: str = "/tubeaug/wind"

    def __post_init__(self) -> None:
        for name in ("image", "compressed_image", "camera_info", "odometry", "plan", "command",
                     "wind"):
            value = getattr(self, name)
            require(isinstance(value, str) and value.startswith("/"), f"topics.{name}",
                    f"must be a topic name starting with '/', got {value!r}")


@dataclass(frozen=True)
class SyncConfig:
    """How images and estimates are put on the control steps.

    Attributes:
        image_tolerance_s: the frame nearest to a control step's capture time (the step's
            time less the camera's latency) must lie within this [s].
        odometry_tolerance_s: the estimate nearest to a control step's time must lie within
            this [s].
        max_gap_s: the largest gap between successive images or estimates [s].
        yaw_tolerance_rad: the largest |yaw| of the estimates [rad] (the expert holds yaw 0).
        world_frames: accepted ``header.frame_id`` of the odometry (ENU world frames).
        body_frames: accepted ``child_frame_id`` of the odometry (FLU body frames).
        start_s: time of the log's first estimate on the reference [s] (the flight starts
            the reference this long after that estimate: 0 when both start together).
    """

    image_tolerance_s: float = 0.02
    odometry_tolerance_s: float = 0.006
    max_gap_s: float = 0.15
    yaw_tolerance_rad: float = 0.1
    world_frames: tuple[str, ...] = ("odom", "map", "world")
    body_frames: tuple[str, ...] = ("base_link",)
    start_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("image_tolerance_s", "odometry_tolerance_s", "max_gap_s",
                     "yaw_tolerance_rad"):
            value = getattr(self, name)
            require(value > 0, f"sync.{name}", f"must be positive, got {value}")
        require(self.start_s >= 0, "sync.start_s", f"must be >= 0, got {self.start_s}")
        require(len(self.world_frames) > 0 and len(self.body_frames) > 0, "sync.world_frames",
                "need at least one world and one body frame name")


@dataclass(frozen=True)
class ImportConfig:
    """A flight log's import.

    Attributes:
        log: the bag (a rosbag2 folder or a ``.mcap`` file); None: no flight log (``tubeaug
            learn`` flies the expert's demonstration in the simulator).
        calibration: a camera file (the ``camera_info`` layout with ``sensor:`` and
            ``mounting:``) to use instead of the log's ``camera_info``; None: the log's.
        topics: the topic names.
        sync: synchronisation tolerances and accepted frames.
    """

    log: str | None = None
    calibration: str | None = None
    topics: Topics = field(default_factory=Topics)
    sync: SyncConfig = field(default_factory=SyncConfig)

    def __post_init__(self) -> None:
        require(self.log is None or Path(self.log).exists(), "flight.log",
                f"no such bag: {self.log}")
        require(self.calibration is None or Path(self.calibration).is_file(),
                "flight.calibration", f"no such file: {self.calibration}")
