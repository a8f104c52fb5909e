"""``tubeaug flight import``: a flight log as the project's own demonstration record.

Reads the log (:func:`tubeaug.flight.bag.read_log`: every topic checked first), puts it on the
task's control steps (:func:`tubeaug.flight.sync.synchronise`), makes the vehicle's camera from
its calibration (:func:`tubeaug.flight.camera.flight_camera`), labels the estimates with the
expert replayed offline (:func:`tubeaug.flight.labels.expert_labels`) and writes, into one
folder (atomically):

* ``demonstration.h5``: the :class:`~tubeaug.learning.data.records.Demonstration` (the policy's
  view of each step's frame, the estimates, the expert's labels), what ``tubeaug learn``'s
  augmentation and training consume in place of a simulated flight;
* ``frames.npz``: the raw frames of the control steps with the estimate at each frame's stamp
  (the reconstruction's images and poses) and their times;
* ``camera.yaml``: the vehicle's camera file;
* ``import.json``: :class:`ImportReport` (rates, sizes, frames, achieved offsets).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.flight.bag import read_log
from tubeaug.flight.camera import flight_camera
from tubeaug.flight.config import ImportConfig
from tubeaug.flight.labels import expert_labels
from tubeaug.flight.log import FlightLog
from tubeaug.flight.sync import SyncedFlight, synchronise
from tubeaug.io import atomic_dir, read_json, write_json
from tubeaug.learning.data.records import Demonstration
from tubeaug.learning.data.store import DatasetWriter, read_demonstrations
from tubeaug.vision.camera.model import CameraModel, load_camera, save_camera
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.camera.rectify import PolicyView

REPORT_FILE = "import.json"
DEMO_FILE = "demonstration.h5"
FRAMES_FILE = "frames.npz"
CAMERA_FILE = "camera.yaml"


@dataclass(frozen=True)
class ImportReport:
    """What an import read and how well the streams met the control steps.

    Attributes:
        log: the bag's path.
        steps: control steps of the demonstration; dt_s: their period [s].
        frames, frame_rate_hz: camera messages and their mean rate [Hz].
        odometry, odometry_rate_hz: odometry messages and their mean rate [Hz].
        encoding: the image topic's encoding (or compressed format).
        image_width, image_height: the frames' size [px].
        camera: where the lens came from ("camera_info TOPIC" or "calibration FILE").
        distortion_model: the lens's model.
        world_frame, body_frame: the odometry's frames (ENU world, FLU body).
        odometry_offset_max_s, odometry_offset_median_s: |estimate stamp - step time| [s].
        frame_offset_max_s, frame_offset_median_s: |frame stamp - capture time| [s].
        max_yaw_rad: the largest |yaw| of the estimates used [rad].
        plan, command, wind: whether the log held these topics.
        plan_max_abs_diff: with a logged plan, the largest |logged - replayed| of x_bar and
            u_bar over the steps (None: no plan).
        labels: who labelled the steps.
    """

    log: str
    steps: int
    dt_s: float
    frames: int
    frame_rate_hz: float
    odometry: int
    odometry_rate_hz: float
    encoding: str
    image_width: int
    image_height: int
    camera: str
    distortion_model: str
    world_frame: str
    body_frame: str
    odometry_offset_max_s: float
    odometry_offset_median_s: float
    frame_offset_max_s: float
    frame_offset_median_s: float
    max_yaw_rad: float
    plan: bool
    command: bool
    wind: bool
    plan_max_abs_diff: float | None = None
    labels: str = "the expert replayed offline on the logged estimates"

    def summary(self) -> str:
        """One paragraph for the terminal."""
        return (f"{self.log}: {self.steps} control steps of {self.dt_s} s from {self.frames} "
                f"{self.encoding} frames ({self.frame_rate_hz:.1f} Hz, {self.image_width} x "
                f"{self.image_height}, lens from {self.camera}, {self.distortion_model}) and "
                f"{self.odometry} estimates ({self.odometry_rate_hz:.1f} Hz, "
                f"{self.world_frame}/{self.body_frame}); offsets: estimates "
                f"{1e3 * self.odometry_offset_max_s:.1f} ms max "
                f"({1e3 * self.odometry_offset_median_s:.1f} median), frames "
                f"{1e3 * self.frame_offset_max_s:.1f} ms max "
                f"({1e3 * self.frame_offset_median_s:.1f} median); max |yaw| "
                f"{self.max_yaw_rad:.3f} rad; labels: {self.labels}")


@dataclass(frozen=True, eq=False)
class ImportedFlight:
    """An imported flight (see the module docstring).

    Attributes:
        report: the import's report.
        demonstration: the labelled demonstration (policy-view images).
        camera: the vehicle's camera.
        frames: (T, H, W) uint8 raw frames of the control steps.
        x_frame: (T, 8) the estimate at each frame's stamp (project frames).
        frame_times_s: (T,) the frames' times since step 0 [s].
    """

    report: ImportReport
    demonstration: Demonstration
    camera: CameraModel
    frames: np.ndarray
    x_frame: np.ndarray
    frame_times_s: np.ndarray


def _rate(stamps_ns: np.ndarray) -> float:
    span = float(stamps_ns[-1] - stamps_ns[0]) * 1e-9
    return (len(stamps_ns) - 1) / span if span > 0 else 0.0


def import_log(log: FlightLog, cfg: ImportConfig, task: Task, base_camera: CameraModel,
               policy: CameraConfig, name: str) -> ImportedFlight:
    """The imported flight of an already read ``log`` (``name``: its path, for messages)."""
    camera, source = flight_camera(log.lens, cfg.calibration, base_camera,
                                   f"{name}: {cfg.topics.camera_info}")
    require(camera.lens.height == log.frames.shape[1] and camera.lens.width
            == log.frames.shape[2], f"{name}: {cfg.topics.image}",
            f"frames of {log.frames.shape[2]} x {log.frames.shape[1]} for a "
            f"{camera.lens.width} x {camera.lens.height} camera")
    view = PolicyView(camera.lens, policy)
    synced: SyncedFlight = synchronise(log, task.flight.dt, task.episode_steps,
                                       camera.sensor.latency_s, cfg)
    images = view(synced.frames)[:, None]
    demo = expert_labels(task, synced.o, images, field=name)
    diff = None
    if log.plan is not None:
        t_plan = (log.plan.stamps_ns - synced.t0_ns).astype(float) * 1e-9
        steps = np.rint(t_plan / task.flight.dt).astype(int)
        ok = (steps >= 0) & (steps < len(demo))
        logged = log.plan.values[ok]
        replayed = np.concatenate([demo.x_bar, demo.u_bar], axis=1)[steps[ok]]
        diff = float(np.max(np.abs(logged - replayed))) if ok.any() else None
    off_o, off_f = np.abs(synced.odometry_offset_s), np.abs(synced.frame_offset_s)
    report = ImportReport(
        log=name, steps=len(demo), dt_s=task.flight.dt, frames=len(log.frames),
        frame_rate_hz=_rate(log.frame_stamps_ns), odometry=len(log.odometry),
        odometry_rate_hz=_rate(log.odometry_stamps_ns), encoding=log.encoding,
        image_width=int(log.frames.shape[2]), image_height=int(log.frames.shape[1]),
        camera=source, distortion_model=camera.lens.distortion_model,
        world_frame=log.world_frame, body_frame=log.body_frame,
        odometry_offset_max_s=float(off_o.max()),
        odometry_offset_median_s=float(np.median(off_o)),
        frame_offset_max_s=float(off_f.max()), frame_offset_median_s=float(np.median(off_f)),
        max_yaw_rad=synced.max_yaw_rad, plan=log.plan is not None,
        command=log.command is not None, wind=log.wind is not None, plan_max_abs_diff=diff)
    return ImportedFlight(report, demo, camera, synced.frames, synced.x_frame,
                          synced.frame_times_s)


def import_flight(cfg: ImportConfig, task: Task, base_camera: CameraModel,
                  policy: CameraConfig, out: Path | None = None) -> ImportedFlight:
    """Read, check, synchronise and label the log ``cfg.log``; written into ``out`` if given
    (see the module docstring).

    Raises:
        ConfigError: any bad input (naming the file and the topic or field), before any work.
    """
    require(cfg.log is not None, "flight.log", "no flight log given")
    assert cfg.log is not None
    imported = import_log(read_log(cfg.log, cfg), cfg, task, base_camera, policy, cfg.log)
    if out is not None:
        write_imported(imported, Path(out))
    return imported


def write_imported(flight: ImportedFlight, out: Path) -> None:
    """The folder of an imported flight (replaced whole, atomically)."""
    with atomic_dir(out) as tmp:
        save_camera(flight.camera, tmp / CAMERA_FILE)
        with DatasetWriter(tmp / DEMO_FILE, config={"flight": flight.report.log},
                           seeds=[flight.demonstration.seed]) as w:
            w.add_demonstration(flight.demonstration)
        np.savez(tmp / FRAMES_FILE, frames=flight.frames, x_frame=flight.x_frame,
                 frame_times_s=flight.frame_times_s)
        write_json(tmp / REPORT_FILE, flight.report)


def read_imported(folder: Path) -> ImportedFlight:
    """The imported flight of a folder :func:`write_imported` wrote."""
    folder = Path(folder)
    require((folder / REPORT_FILE).is_file(), str(folder), "holds no imported flight")
    with np.load(folder / FRAMES_FILE) as z:
        frames, x_frame, times = z["frames"], z["x_frame"], z["frame_times_s"]
    return ImportedFlight(read_json(folder / REPORT_FILE, ImportReport),
                          read_demonstrations(folder / DEMO_FILE)[0],
                          load_camera(folder / CAMERA_FILE), frames, x_frame, times)
