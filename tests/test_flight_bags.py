"""Flight logs: frames against analytic cases, exact bag round trips, one refusal per bad log."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tubeaug.cli import main
from tubeaug.errors import ConfigError
from tubeaug.flight.bag import read_log, write_log
from tubeaug.flight.config import ImportConfig, SyncConfig
from tubeaug.flight.frames import linear_to_odometry, odometry_to_linear
from tubeaug.flight.log import FlightLog, Stream, same_log
from tubeaug.flight.sync import synchronise
from tubeaug.vision.camera.lens import Lens

LENS = Lens(64, 48, ((50.0, 0.0, 31.5), (0.0, 50.0, 23.5), (0.0, 0.0, 1.0)), "plumb_bob",
            (-0.1, 0.01, 0.0, 0.0, 0.0))
T0 = 1_767_225_600 * 1_000_000_000


def _log(seconds: float = 2.0, lens: Lens | None = LENS, world: str = "odom",
         extras: bool = True, gap_at: float | None = None) -> FlightLog:
    rng = np.random.default_rng(0)
    t_odo = np.arange(0, int(seconds * 100) + 1) / 100
    if gap_at is not None:
        t_odo = t_odo[(t_odo < gap_at) | (t_odo > gap_at + 0.3)]
    t_img = np.arange(0, int(seconds * 30) + 1) / 30
    x = np.zeros((len(t_odo), 8))
    x[:, 0] = 0.5 * t_odo
    x[:, 3] = 0.5
    x[:, 6:8] = 0.02 * rng.standard_normal((len(t_odo), 2))
    pos, quat, v = linear_to_odometry(x)
    odo = np.concatenate([pos, quat, v, rng.standard_normal((len(t_odo), 3))], axis=1)
    ctrl = T0 + np.arange(int(seconds * 10)) * 100_000_000
    stream = (lambda d: Stream(ctrl, rng.standard_normal((len(ctrl), d)))) if extras else None
    return FlightLog(frames=rng.integers(0, 256, (len(t_img), 48, 64), dtype=np.uint8),
                     frame_stamps_ns=T0 + np.rint(t_img * 1e9).astype(np.int64), lens=lens,
                     odometry=odo, odometry_stamps_ns=T0 + np.rint(t_odo * 1e9).astype(np.int64),
                     world_frame=world, plan=stream(11) if stream else None,
                     command=stream(3) if stream else None, wind=stream(3) if stream else None)


# --- frames -------------------------------------------------------------------------------------

def test_ros_quaternion_order_and_body_twist_against_analytic_cases() -> None:
    phi, theta = 0.3, -0.2
    # roll phi about x: ROS [x, y, z, w] = [sin(phi/2), 0, 0, cos(phi/2)]
    q = np.array([[np.sin(phi / 2), 0, 0, np.cos(phi / 2)],
                  [0, np.sin(theta / 2), 0, np.cos(theta / 2)]])
    v_body = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # left, forward (FLU)
    x, yaw = odometry_to_linear(np.zeros((2, 3)), q, v_body)
    np.testing.assert_allclose(x[0, 6:8], [phi, 0.0], atol=1e-12)
    np.testing.assert_allclose(x[1, 6:8], [0.0, theta], atol=1e-12)
    np.testing.assert_allclose(yaw, 0.0, atol=1e-12)
    # body y (left) rolled by phi about x: world [0, cos phi, sin phi]
    np.testing.assert_allclose(x[0, 3:6], [0, np.cos(phi), np.sin(phi)], atol=1e-12)
    # body x (forward) pitched by theta about y: world [cos theta, 0, -sin theta]
    np.testing.assert_allclose(x[1, 3:6], [np.cos(theta), 0, -np.sin(theta)], atol=1e-12)


def test_odometry_conversion_inverts_exactly_enough() -> None:
    x = np.random.default_rng(1).uniform(-1, 1, (50, 8)) * [3, 3, 2, 4, 4, 1, 0.5, 0.5]
    back, yaw = odometry_to_linear(*linear_to_odometry(x))
    np.testing.assert_allclose(back, x, atol=1e-12)
    np.testing.assert_allclose(yaw, 0.0, atol=1e-12)


# --- round trips ----------------------------------------------------------------------------

@pytest.mark.parametrize("encoding", ["mono8", "bgr8", "rgb8"])
def test_bag_round_trip_is_exact(tmp_path: Path, encoding: str) -> None:
    log = _log()
    write_log(log, tmp_path / "bag", encoding=encoding)
    back = read_log(tmp_path / "bag")
    assert same_log(log, back) and back.encoding == encoding
    mcap = next((tmp_path / "bag").glob("*.mcap"))  # the storage file alone reads the same
    assert same_log(log, read_log(mcap))


def test_synchronisation_reports_offsets_and_picks_nearest() -> None:
    log = _log()
    s = synchronise(log, 0.1, 300, latency_s=0.03)
    assert len(s) == 21  # 0, 0.1, ..., 2.0 s
    np.testing.assert_allclose(s.odometry_offset_s, 0.0, atol=1e-9)
    # capture times 0.07, 0.17, ...: the nearest 30 Hz frames are 1/30 s ticks within 3.4 ms
    assert np.abs(s.frame_offset_s).max() <= 1 / 60 + 1e-9
    assert s.frame_times_s[1] == pytest.approx(2 / 30)


# --- bad input: one ConfigError each, naming the topic, field or file -------------------------

def _raw_bag(path: Path, topics: dict[str, tuple[str, list]]) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        for topic, (msgtype, msgs) in topics.items():
            c = w.add_connection(topic, msgtype, typestore=store)
            for i, m in enumerate(msgs):
                w.write(c, T0 + i, store.serialize_cdr(m, msgtype))


def _image(encoding: str) -> object:
    from rosbags.typesys import Stores, get_typestore

    t = get_typestore(Stores.ROS2_HUMBLE).types
    hdr = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                   frame_id="cam")
    return t["sensor_msgs/msg/Image"](header=hdr, height=2, width=2, encoding=encoding,
                                      is_bigendian=0, step=4, data=np.zeros(8, np.uint8))


def _refused(path: Path, field: str, reason: str, cfg: ImportConfig | None = None) -> None:
    with pytest.raises(ConfigError) as err:
        read_log(path, cfg)
    assert field in err.value.field and reason in err.value.reason, str(err.value)


def test_a_bag_without_the_image_topic_is_refused(tmp_path: Path) -> None:
    log = _log()
    write_log(log, tmp_path / "b")
    _refused(tmp_path / "b", "/cam", "no camera topic",
             ImportConfig(topics=dataclasses.replace(ImportConfig().topics, image="/cam")))


def test_a_bag_without_odometry_is_refused(tmp_path: Path) -> None:
    _raw_bag(tmp_path / "b", {"/camera/image_raw": ("sensor_msgs/msg/Image", [_image("mono8")])})
    _refused(tmp_path / "b", "/odom", "no such topic")


def test_an_unsupported_encoding_is_refused(tmp_path: Path) -> None:
    log = _log()
    write_log(log, tmp_path / "ok")
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)

    with Reader(tmp_path / "ok") as r:
        odom = [store.deserialize_cdr(raw, c.msgtype) for c, _t, raw in r.messages()
                if c.topic == "/odom"][:2]
    _raw_bag(tmp_path / "c", {"/camera/image_raw": ("sensor_msgs/msg/Image", [_image("mono16")]),
                              "/odom": ("nav_msgs/msg/Odometry", odom)})
    _refused(tmp_path / "c", "/camera/image_raw.encoding", "'mono16' is not supported")


def test_odometry_in_a_ned_or_unknown_frame_is_refused(tmp_path: Path) -> None:
    write_log(_log(world="odom_ned"), tmp_path / "ned")
    _refused(tmp_path / "ned", "/odom.header.frame_id", "NED/FRD")
    write_log(_log(world="vicon"), tmp_path / "unknown")
    _refused(tmp_path / "unknown", "/odom.header.frame_id", "unknown frame 'vicon'")


def test_a_truncated_bag_is_refused(tmp_path: Path) -> None:
    write_log(_log(), tmp_path / "b")
    mcap = next((tmp_path / "b").glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    _refused(tmp_path / "b", str(tmp_path / "b"), "truncated or corrupt")


def test_time_gaps_and_offsets_beyond_tolerance_are_refused() -> None:
    with pytest.raises(ConfigError) as err:
        synchronise(_log(gap_at=1.0), 0.1, 300, 0.03)
    assert err.value.field == "/odom" and "no message within" in err.value.reason
    with pytest.raises(ConfigError) as err:
        synchronise(_log(gap_at=1.0), 0.1, 300, 0.03,
                    ImportConfig(sync=SyncConfig(odometry_tolerance_s=0.5)))
    assert err.value.field == "/odom" and "gap of" in err.value.reason
    with pytest.raises(ConfigError) as err:  # 30 Hz frames, 5 ms tolerance
        synchronise(_log(), 0.1, 300, 0.03, ImportConfig(sync=SyncConfig(
            image_tolerance_s=0.002)))
    assert err.value.field == "/camera/image_raw" and "control step 1" in err.value.reason


def test_flight_import_refuses_a_bad_log_in_one_line(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    write_log(_log(lens=None), tmp_path / "b")
    assert main(["flight", "import", str(tmp_path / "b"), "--out", str(tmp_path / "o")]) == 2
    msg = capsys.readouterr().err.strip()
    assert msg.count("\n") == 0 and "/camera/camera_info" in msg and "no calibration" in msg
    assert not (tmp_path / "o").exists()
    assert main(["flight", "import", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    assert "no such bag" in capsys.readouterr().err
