"""``tubeaug flight replay``: a policy on a logged flight's frames and estimates, offline.

Each control step of the log (:func:`tubeaug.flight.sync.synchronise`) gives the policy what
it would have had in flight: the raw frame captured the camera's latency before, turned into
its view by the log's own lens (its ``camera_info``, else the lens of the camera the policy was
trained with) and the policy's view of that camera (:class:`~tubeaug.learning.deployment.
frames.FramePolicy`), the estimate's world velocity and tilt, and the task's reference window.
Its commands are written beside the logged ones (``/tubeaug/command``, nearest in time) and the
expert's replayed on the same estimates (:func:`tubeaug.flight.labels.expert_labels`; absent
where the flight leaves the tube's domain): the check before a real flight that the policy's
commands agree with what flew.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tubeaug.envs.task import Task
from tubeaug.errors import ConfigError, require
from tubeaug.flight.bag import read_log
from tubeaug.flight.config import ImportConfig
from tubeaug.flight.labels import expert_labels
from tubeaug.flight.sync import synchronise
from tubeaug.io import atomic_write_text, write_json
from tubeaug.learning.deployment.frames import FramePolicy, policy_camera
from tubeaug.learning.deployment.inference import OnnxPolicy
from tubeaug.tables import csv_text
from tubeaug.vision.camera.model import CameraModel

COMMANDS_FILE = "commands.csv"
REPORT_FILE = "replay.json"


@dataclass(frozen=True)
class ReplayReport:
    """What a replay compared (``replay.json``).

    Attributes:
        log, policy: the bag and the policy file.
        steps: control steps replayed.
        logged_mae: mean |policy - logged command| per input [rad, rad, m/s^2] (None: the
            log has no commands).
        expert_mae: mean |policy - expert| per input (None: the flight leaves the tube's
            domain, ``expert_note`` says where).
        expert_note: why the expert's commands are absent ('' when present).
    """

    log: str
    policy: str
    steps: int
    logged_mae: tuple[float, ...] | None
    expert_mae: tuple[float, ...] | None
    expert_note: str = ""


def replay_policy(cfg: ImportConfig, task: Task, policy: Path, out: Path) -> ReplayReport:
    """Run ``policy`` (an ONNX file with its camera) on the log ``cfg.log``; write the commands
    (``commands.csv``) and the report into ``out``."""
    require(cfg.log is not None, "flight.log", "no flight log given")
    assert cfg.log is not None
    camera = policy_camera(policy)
    require(camera is not None, str(policy), "records no camera (trained on ideal pinhole "
            "images): it cannot take a logged camera's frames")
    assert camera is not None
    log = read_log(cfg.log, cfg)
    model = CameraModel.from_mapping(camera["model"])
    if log.lens is not None:
        model = CameraModel(log.lens, model.sensor, model.T_BC, model.near, model.far,
                            model.render_oversample, model.name)
        camera = {**camera, "model": model.to_mapping()}
    synced = synchronise(log, task.flight.dt, task.episode_steps, model.sensor.latency_s, cfg)
    runner = FramePolicy(OnnxPolicy(policy), camera, str(policy))
    n = len(synced)
    u = np.stack([runner.predict({"frame": synced.frames[t], "other": synced.o[t, 3:8],
                                  "reference": task.windows[t]}) for t in range(n)])
    steps_ns = synced.t0_ns + np.rint(np.arange(n) * task.flight.dt * 1e9).astype(np.int64)
    logged = None
    if log.command is not None:
        i = np.abs(log.command.stamps_ns[None, :] - steps_ns[:, None]).argmin(axis=1)
        logged = log.command.values[i]
    expert, note = None, ""
    try:
        expert = expert_labels(task, synced.o, None, field=cfg.log).u
    except ConfigError as err:
        note = err.reason
    header = ["t_s", "policy_roll_cmd", "policy_pitch_cmd", "policy_thrust_cmd"]
    cols = [np.arange(n) * task.flight.dt, u]
    for name, values in (("logged", logged), ("expert", expert)):
        if values is not None:
            header += [f"{name}_roll_cmd", f"{name}_pitch_cmd", f"{name}_thrust_cmd"]
            cols.append(values)
    table = np.column_stack(cols)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / COMMANDS_FILE, csv_text(header, [[f"{v:.6g}" for v in row]
                                                            for row in table]))

    def mae(other: np.ndarray | None) -> tuple[float, ...] | None:
        return None if other is None else tuple(float(v) for v in np.abs(u - other).mean(0))

    report = ReplayReport(cfg.log, str(policy), n, mae(logged), mae(expert), note)
    write_json(out / REPORT_FILE, report)
    return report
