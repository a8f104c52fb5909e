"""Flight logs as ROS 2 bags, read and written with ``rosbags`` (no ROS installation).

Reading (:func:`read_log`) takes a rosbag2 folder (sqlite3 or MCAP storage) or one ``.mcap``
file, checks every topic it needs before decoding any frame (missing topics, wrong message
types, an unsupported encoding, odometry in a frame that is not ENU/FLU) and reads everything
once: a truncated or corrupt bag is refused with the reader's reason. Every refusal is one
:class:`~tubeaug.errors.ConfigError` naming the file and the topic or field.

Writing (:func:`write_log`) makes a rosbag2 folder with MCAP storage (what Foxglove and
``ros2 bag`` open) holding the same topics; :func:`read_log` reads it back exactly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.flight.config import ImportConfig, Topics
from tubeaug.flight.frames import is_ned
from tubeaug.flight.log import FlightLog, Stream
from tubeaug.vision.camera.lens import Lens

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
ARRAY = "std_msgs/msg/Float64MultiArray"
VECTOR = "geometry_msgs/msg/Vector3Stamped"
ENCODINGS = ("mono8", "rgb8", "bgr8")
#: the distortion models a log's camera_info may name (tubeaug.vision.camera.lens)
CAMERA_MODELS = ("plumb_bob", "equidistant", "rational_polynomial")
PLAN_SIZE = 11  # x_bar (8) + u_bar (3)


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def read_log(path: str | Path, cfg: ImportConfig | None = None) -> FlightLog:
    """The flight log of the bag at ``path`` (see the module docstring).

    Raises:
        ConfigError: a missing file, a truncated bag, a missing topic, a wrong message type,
            an unsupported image encoding or distortion model, odometry in another frame.
    """
    from rosbags.rosbag2 import Reader

    cfg = cfg if cfg is not None else ImportConfig()
    path = Path(path)
    require(path.exists(), str(path), "no such bag (a rosbag2 folder or a .mcap file)")
    try:
        with Reader(path) as reader:
            return _read(reader, path, cfg.topics, cfg)
    except ConfigError:
        raise
    except Exception as err:  # rosbags' ReaderError and the storage's own errors
        raise ConfigError(str(path), f"cannot be read as a rosbag2 bag (truncated or "
                          f"corrupt?): {type(err).__name__}: {err}") from err


def _read(reader: Any, path: Path, topics: Topics, cfg: ImportConfig) -> FlightLog:
    store = _typestore()
    by_topic = {c.topic: c for c in reader.connections}
    have = ", ".join(sorted(by_topic)) or "none"

    def connection(topic: str, msgtype: str, needed: bool) -> Any:
        if topic not in by_topic:
            require(not needed, f"{path}: {topic}", f"no such topic (the bag has: {have})")
            return None
        c = by_topic[topic]
        require(c.msgtype == msgtype, f"{path}: {topic}",
                f"must be {msgtype}, got {c.msgtype}")
        return c

    image = connection(topics.image, IMAGE, False)
    compressed = None if image is not None else connection(topics.compressed_image,
                                                           COMPRESSED, False)
    require(image is not None or compressed is not None, f"{path}: {topics.image}",
            f"no camera topic ({topics.image} or {topics.compressed_image}; the bag has: "
            f"{have})")
    odom = connection(topics.odometry, ODOMETRY, True)
    info = connection(topics.camera_info, CAMERA_INFO, False)
    plan = connection(topics.plan, ARRAY, False)
    command = connection(topics.command, VECTOR, False)
    wind = connection(topics.wind, VECTOR, False)
    wanted = [c for c in (image, compressed, odom, info, plan, command, wind) if c is not None]
    frames: list[np.ndarray] = []
    frame_ns: list[int] = []
    odo: list[list[float]] = []
    odo_ns: list[int] = []
    infos: list[Any] = []
    vectors: dict[str, tuple[list[int], list[np.ndarray]]] = {
        topics.plan: ([], []), topics.command: ([], []), topics.wind: ([], [])}
    frames_seen: set[tuple[str, str]] = set()
    encoding = "mono8"
    for conn, _t, raw in reader.messages(connections=wanted):
        msg = store.deserialize_cdr(raw, conn.msgtype)
        if conn is image:
            encoding = msg.encoding
            frames.append(_image(msg, f"{path}: {topics.image}"))
            frame_ns.append(_stamp_ns(msg.header))
        elif conn is compressed:
            encoding = msg.format
            frames.append(_compressed(msg, f"{path}: {topics.compressed_image}"))
            frame_ns.append(_stamp_ns(msg.header))
        elif conn is odom:
            frames_seen.add((msg.header.frame_id, msg.child_frame_id))
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            v, w = msg.twist.twist.linear, msg.twist.twist.angular
            odo.append([p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z])
            odo_ns.append(_stamp_ns(msg.header))
        elif conn is info:
            infos.append(msg)
        elif conn is plan:
            data = np.asarray(msg.data, dtype=float)
            require(data.shape == (PLAN_SIZE + 2,), f"{path}: {topics.plan}",
                    f"must hold {PLAN_SIZE + 2} numbers (stamp sec, nanosec, x_bar 8, u_bar 3), "
                    f"got {data.size}")
            vectors[topics.plan][0].append(int(data[0]) * 1_000_000_000 + int(data[1]))
            vectors[topics.plan][1].append(data[2:])
        else:
            vec = vectors[conn.topic]
            vec[0].append(_stamp_ns(msg.header))
            vec[1].append(np.array([msg.vector.x, msg.vector.y, msg.vector.z]))
    image_topic = topics.image if image is not None else topics.compressed_image
    require(len(frames) > 0, f"{path}: {image_topic}", "holds no messages")
    require(len(odo) > 0, f"{path}: {topics.odometry}", "holds no messages")
    world, body = _frames(frames_seen, f"{path}: {topics.odometry}", cfg)
    shapes = {f.shape for f in frames}
    require(len(shapes) == 1, f"{path}: {image_topic}", f"frames of several sizes: {shapes}")
    lens = _lens(infos, frames[0].shape, f"{path}: {topics.camera_info}") if infos else None
    order = np.argsort(np.asarray(frame_ns), kind="stable")
    o_order = np.argsort(np.asarray(odo_ns), kind="stable")
    _unique(np.asarray(frame_ns)[order], f"{path}: {image_topic}")
    _unique(np.asarray(odo_ns)[o_order], f"{path}: {topics.odometry}")

    def stream(topic: str) -> Stream | None:
        ns, vals = vectors[topic]
        if not ns:
            return None
        k = np.argsort(np.asarray(ns), kind="stable")
        _unique(np.asarray(ns)[k], f"{path}: {topic}")
        return Stream(np.asarray(ns, np.int64)[k], np.stack(vals)[k])

    return FlightLog(frames=np.stack(frames)[order],
                     frame_stamps_ns=np.asarray(frame_ns, np.int64)[order], lens=lens,
                     odometry=np.asarray(odo, float)[o_order],
                     odometry_stamps_ns=np.asarray(odo_ns, np.int64)[o_order],
                     world_frame=world, body_frame=body, plan=stream(topics.plan),
                     command=stream(topics.command), wind=stream(topics.wind),
                     encoding=encoding)


def _unique(stamps: np.ndarray, name: str) -> None:
    dup = np.flatnonzero(np.diff(stamps) <= 0)
    require(dup.size == 0, name, f"two messages share the header stamp "
            f"{stamps[dup[0]] if dup.size else 0} ns")


def _frames(seen: set[tuple[str, str]], name: str, cfg: ImportConfig) -> tuple[str, str]:
    require(len(seen) == 1, name, f"the odometry changes frames during the flight: {seen}")
    world, body = next(iter(seen))
    for frame, field, accepted in ((world, "header.frame_id", cfg.sync.world_frames),
                                   (body, "child_frame_id", cfg.sync.body_frames)):
        require(not is_ned(frame), f"{name}.{field}",
                f"{frame!r} is a NED/FRD frame; give the estimate in ENU/FLU (REP 103)")
        require(frame.strip("/") in accepted, f"{name}.{field}",
                f"unknown frame {frame!r}: expected one of {', '.join(accepted)} (ENU world, "
                "FLU body; other names: --sync.world-frames / --sync.body-frames)")
    return world, body


def _image(msg: Any, name: str) -> np.ndarray:
    import cv2

    enc = msg.encoding
    require(enc in ENCODINGS, f"{name}.encoding",
            f"{enc!r} is not supported (supported: {', '.join(ENCODINGS)})")
    ch = 1 if enc == "mono8" else 3
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    require(step >= w * ch and data.size == h * step, f"{name}.data",
            f"holds {data.size} bytes for {h} rows of step {step} ({w} x {ch} {enc})")
    rows = data.reshape(h, step)[:, :w * ch]
    if ch == 1:
        return rows.reshape(h, w).copy()
    code = cv2.COLOR_RGB2GRAY if enc == "rgb8" else cv2.COLOR_BGR2GRAY
    return np.asarray(cv2.cvtColor(np.ascontiguousarray(rows.reshape(h, w, 3)), code))


def _compressed(msg: Any, name: str) -> np.ndarray:
    import cv2

    fmt = str(msg.format).lower()
    require("jpeg" in fmt or "jpg" in fmt or "png" in fmt, f"{name}.format",
            f"{msg.format!r} is not supported (jpeg or png)")
    img = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_GRAYSCALE)
    require(img is not None, f"{name}.data", "cannot be decoded")
    return np.asarray(img)


def _lens(infos: list[Any], shape: tuple[int, ...], name: str) -> Lens:
    first = infos[0]
    for other in infos[1:]:
        require(np.array_equal(other.k, first.k) and np.array_equal(other.d, first.d)
                and other.distortion_model == first.distortion_model, name,
                "the calibration changes during the flight")
    model = first.distortion_model
    require(model in CAMERA_MODELS, f"{name}.distortion_model",
            f"{model!r} is not supported (supported: {', '.join(CAMERA_MODELS)})")
    require((int(first.height), int(first.width)) == tuple(shape), f"{name}.width",
            f"camera_info is {first.width} x {first.height}, the frames "
            f"{shape[1]} x {shape[0]}")
    r = np.asarray(first.r, float).reshape(3, 3)
    require(bool(np.allclose(r, np.eye(3))) or not np.any(r), f"{name}.r",
            "must be the identity (a monocular camera)")
    k = np.asarray(first.k, float).reshape(3, 3)
    kk = tuple(tuple(float(x) for x in row) for row in k)
    try:
        return Lens(int(first.width), int(first.height), kk,  # type: ignore[arg-type]
                    model, tuple(float(x) for x in first.d))
    except ConfigError as err:
        raise ConfigError(f"{name}.{err.field}", err.reason) from err


def write_log(log: FlightLog, path: str | Path, topics: Topics | None = None,
              encoding: str = "mono8") -> Path:
    """Write ``log`` as a rosbag2 folder ``path`` with MCAP storage; returns ``path``.

    ``encoding``: the image topic's encoding, ``mono8`` or ``bgr8``/``rgb8`` (the grey frame
    in every channel, which :func:`read_log` converts back to the same grey exactly).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    topics = topics if topics is not None else Topics()
    require(encoding in ENCODINGS, "encoding", f"must be one of {ENCODINGS}, got {encoding!r}")
    path = Path(path)
    require(not path.exists(), str(path), "exists already (a bag is written once)")
    store = _typestore()
    t = store.types
    header = t["std_msgs/msg/Header"]
    time_ = t["builtin_interfaces/msg/Time"]

    def hdr(ns: int, frame: str) -> Any:
        return header(stamp=time_(sec=int(ns // 1_000_000_000),
                                  nanosec=int(ns % 1_000_000_000)), frame_id=frame)

    messages: list[tuple[int, str, str, Any]] = []
    h, w = log.frames.shape[1:]
    ch = 1 if encoding == "mono8" else 3
    for ns, frame in zip(log.frame_stamps_ns, log.frames, strict=True):
        data = frame if ch == 1 else np.repeat(frame[:, :, None], 3, axis=2)
        messages.append((int(ns), topics.image, IMAGE, t[IMAGE](
            header=hdr(ns, "camera_optical_frame"), height=h, width=w, encoding=encoding,
            is_bigendian=0, step=w * ch, data=np.ascontiguousarray(data).reshape(-1))))
    if log.lens is not None:
        messages.append((int(log.frame_stamps_ns[0]) - 1, topics.camera_info, CAMERA_INFO,
                         _camera_info(t, log.lens, hdr(log.frame_stamps_ns[0],
                                                       "camera_optical_frame"))))
    for ns, row in zip(log.odometry_stamps_ns, log.odometry, strict=True):
        messages.append((int(ns), topics.odometry, ODOMETRY,
                         _odometry(t, row, hdr(ns, log.world_frame), log.body_frame)))
    for topic, s in ((topics.command, log.command), (topics.wind, log.wind)):
        if s is not None:
            frame = "base_link" if topic == topics.command else log.world_frame
            for ns, v in zip(s.stamps_ns, s.values, strict=True):
                messages.append((int(ns), topic, VECTOR, t[VECTOR](
                    header=hdr(ns, frame), vector=t["geometry_msgs/msg/Vector3"](
                        x=float(v[0]), y=float(v[1]), z=float(v[2])))))
    if log.plan is not None:
        layout = t["std_msgs/msg/MultiArrayLayout"](dim=[t["std_msgs/msg/MultiArrayDimension"](
            label="stamp_sec,stamp_nanosec,x_bar[8],u_bar[3]", size=PLAN_SIZE + 2,
            stride=PLAN_SIZE + 2)], data_offset=0)
        for ns, v in zip(log.plan.stamps_ns, log.plan.values, strict=True):
            data = np.concatenate([[ns // 1_000_000_000, ns % 1_000_000_000], v])
            messages.append((int(ns), topics.plan, ARRAY, t[ARRAY](layout=layout, data=data)))
    messages.sort(key=lambda m: m[0])
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conns: dict[str, Any] = {}
        for _ns, topic, msgtype, _msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for ns, topic, msgtype, msg in messages:
            writer.write(conns[topic], ns, store.serialize_cdr(msg, msgtype))
    return path


def _camera_info(t: Any, lens: Lens, header: Any) -> Any:
    k = np.asarray(lens.K, float)
    p = np.hstack([k, np.zeros((3, 1))])
    roi = t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                do_rectify=False)
    return t[CAMERA_INFO](header=header, height=lens.height, width=lens.width,
                          distortion_model=lens.distortion_model,
                          d=np.asarray(lens.distortion_coefficients, float),
                          k=k.reshape(-1), r=np.eye(3).reshape(-1), p=p.reshape(-1),
                          binning_x=0, binning_y=0, roi=roi)


def _odometry(t: Any, row: np.ndarray, header: Any, child: str) -> Any:
    g = "geometry_msgs/msg/"
    cov = np.zeros(36)
    pose = t[g + "Pose"](position=t[g + "Point"](x=row[0], y=row[1], z=row[2]),
                         orientation=t[g + "Quaternion"](x=row[3], y=row[4], z=row[5], w=row[6]))
    twist = t[g + "Twist"](linear=t[g + "Vector3"](x=row[7], y=row[8], z=row[9]),
                           angular=t[g + "Vector3"](x=row[10], y=row[11], z=row[12]))
    return t["nav_msgs/msg/Odometry"](
        header=header, child_frame_id=child,
        pose=t[g + "PoseWithCovariance"](pose=pose, covariance=cov),
        twist=t[g + "TwistWithCovariance"](twist=twist, covariance=cov))
