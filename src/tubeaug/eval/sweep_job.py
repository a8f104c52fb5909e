"""The job function of the sweeps: one (method, seed), run in a worker process or a Ray task.

Each worker process builds, once, what all its jobs share: the set-up, the expert's episodes on
the evaluation seeds (:class:`tubeaug.eval.evaluate.ExpertBaseline`) and, for visuomotor methods,
its own renderer (an EGL context belongs to the process that made it, so it is created here and
never passed between processes).

After the rounds, the job re-flies the first noise+wind evaluation episode with its final policy
(the same seed, so the same episode as in the evaluation) and keeps its states, reference and
wind, with the expert's episode on that seed, for the report's Figure 6.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.eval.sweep import (
    JOB_FILE,
    TRAJECTORY_FILE,
    JobTask,
    SweepConfig,
    atomic_write_text,
    to_json,
)

_CACHE: dict[str, Any] = {}


def _key(*objs: Any) -> str:
    return json.dumps([to_json(o) if dataclasses.is_dataclass(o) else o for o in objs],
                      sort_keys=True)


def _setup(cfg: SweepConfig):  # -> Setup
    from tubeaug.eval.setup import default_setup

    key = "setup" + _key(cfg.flight)
    if key not in _CACHE:
        _CACHE[key] = default_setup(cfg.flight)
    return _CACHE[key]


def _baseline(cfg: SweepConfig):  # -> ExpertBaseline
    """The expert on the shared evaluation seeds, flown once per process and configuration."""
    from tubeaug.eval.evaluate import ExpertBaseline

    key = "baseline" + _key(cfg.flight, cfg.run.eval_episodes)
    if key not in _CACHE:
        _CACHE[key] = ExpertBaseline(_setup(cfg), cfg.run.eval_episodes)
    return _CACHE[key]


def _renderer(cfg: SweepConfig):  # -> Renderer
    """This process's renderer (created on first use, closed when the process exits)."""
    import atexit

    from tubeaug.vision.renderer import Renderer

    key = "renderer" + _key(cfg.world, cfg.camera)
    if key not in _CACHE:
        r = Renderer(cfg.world, cfg.camera)
        atexit.register(r.close)
        _CACHE[key] = r
    return _CACHE[key]


def job_run_config(cfg: SweepConfig, method: str):  # -> RunConfig
    """The job's RunConfig: the template with its family's rounds and K, training on the
    sweep's device, quiet."""
    proto = cfg.protocol(method)
    train = dataclasses.replace(cfg.run.train, device=cfg.device, progress=False, threads=1)
    return dataclasses.replace(cfg.run, rounds=proto.rounds, demos_per_round=proto.demos_per_round,
                               train=train)


def _finished_rounds(job_dir: Path) -> list[dict[str, Any]]:
    from tubeaug.learning.pipeline import ROUND_FILE

    out = []
    for path in sorted(job_dir.glob(f"round_*/{ROUND_FILE}")):
        try:
            out.append(json.loads(path.read_text()))
        except (OSError, ValueError):
            break
    return out


def _base_record(task: JobTask) -> dict[str, Any]:
    proto = task.config.protocol(task.method)
    return {"format": "tubeaug-sweep-job", "version": 1, "method": task.method,
            "seed": task.seed, "protocol": dataclasses.asdict(proto),
            "host": socket.gethostname(), "pid": os.getpid()}


def failed_record(task: JobTask, err: BaseException, wall_time_s: float = float("nan"),
                  note: str = "") -> dict[str, Any]:
    """The ``job.json`` of a job that raised (rounds finished before the error included)."""
    return {**_base_record(task), "status": "failed",
            "rounds": _finished_rounds(task.config.job_dir(task.method, task.seed)),
            "error": {"type": type(err).__name__,
                      "message": f"{err} ({note})" if note else str(err),
                      "traceback": "".join(traceback.format_exception(err))},
            "wall_time_s": wall_time_s}


def _trajectory(task: JobTask, setup, baseline, render) -> dict[str, np.ndarray]:
    """Fig. 6 data: the final policy on the first wind evaluation seed, and the expert."""
    from tubeaug.eval.evaluate import ExpertBaseline, evaluate_policy
    from tubeaug.learning.methods import MethodSpec
    from tubeaug.learning.pipeline import make_agent_factory
    from tubeaug.learning.policy import load_policy

    spec = MethodSpec.parse(task.method)
    job_dir = task.config.job_dir(task.method, task.seed)
    last = job_dir / f"round_{task.config.protocol(task.method).rounds - 1:02d}"
    policy = load_policy(last / "train" / "policy.pt")
    onnx = last / "policy.onnx"
    factory = make_agent_factory(spec, policy, setup, onnx if onnx.exists() else None)
    expert = baseline.episodes("noise+wind")[:1]  # eval_seeds(1) is eval_seeds(n)[:1]
    one = ExpertBaseline(setup, 1, {"noise+wind": expert})
    _, flown = evaluate_policy(setup, factory, one, render, domains=("noise+wind",))
    ep, ex = flown["noise+wind"][0], expert[0]
    lo, hi = setup.flight.constraints.as_box()
    return {"seed": np.array(ep.seed), "dt": np.array(setup.flight.dt),
            "outcome": np.array(ep.outcome.name), "x": ep.x, "x_des": ep.x_des, "u": ep.u,
            "wind": ep.wind, "expert_outcome": np.array(ex.outcome.name), "expert_x": ex.x,
            "expert_x_des": ex.x_des, "expert_wind": ex.wind, "lower": np.asarray(lo),
            "upper": np.asarray(hi)}


def run_job(task: JobTask) -> dict[str, Any]:
    """Run (or resume) one job; write and return its record and Fig. 6 data.

    Never raises for an error of the job itself: the record then has status "failed".

    Returns:
        {"job": the job.json record, "trajectory": arrays for Fig. 6 or None}.
    """
    import torch

    from tubeaug.learning.methods import MethodSpec
    from tubeaug.learning.pipeline import run_method

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    cfg = task.config
    job_dir = cfg.job_dir(task.method, task.seed)
    job_dir.mkdir(parents=True, exist_ok=True)

    def log(msg: str) -> None:
        print(msg, flush=True)

    try:
        spec = MethodSpec.parse(task.method)
        setup, baseline = _setup(cfg), _baseline(cfg)
        render = _renderer(cfg).render_states if spec.uses_images else None
        records = run_method(spec, task.seed, setup, job_run_config(cfg, task.method), job_dir,
                             baseline, render, log=log)
        trajectory = _trajectory(task, setup, baseline, render)
        job = {**_base_record(task), "status": "finished", "rounds": records, "error": None,
               "trajectory": TRAJECTORY_FILE, "wall_time_s": time.perf_counter() - t0}
    except Exception as err:  # noqa: BLE001 - recorded, the sweep goes on
        job, trajectory = failed_record(task, err, time.perf_counter() - t0), None
    write_job_files(job_dir, job, trajectory)
    return {"job": job, "trajectory": trajectory}


def write_job_files(job_dir: Path, job: dict[str, Any],
                    trajectory: dict[str, np.ndarray] | None) -> None:
    """Write the Fig. 6 arrays, then ``job.json`` (last: it marks the job finished), each
    atomically. The driver calls it too with what the task returned, so results also land
    where the driver runs when workers have no shared filesystem with it."""
    job_dir = Path(job_dir)
    job_dir.mkdir(parents=True, exist_ok=True)
    if trajectory is not None:
        buf = io.BytesIO()
        np.savez(buf, **trajectory)
        tmp = job_dir / f".{TRAJECTORY_FILE}.tmp-{os.getpid()}"
        tmp.write_bytes(buf.getvalue())
        tmp.replace(job_dir / TRAJECTORY_FILE)
    atomic_write_text(job_dir / JOB_FILE, json.dumps(job, indent=2, sort_keys=True,
                                                     default=float))
