"""``tubeaug learn``: the main job. From ONE expert demonstration (per method), augment, train,
and evaluate the policy against the expert in both deployment domains; write the policy, its
ONNX file, plots, ``results.json`` and ``report.md`` into the output folder.

Rerunning the same command in the same folder resumes: finished rounds are read back, an
interrupted training continues from its last epoch (see :mod:`tubeaug.learning.pipeline`).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.eval.evaluate import ExpertBaseline, evaluate_policy
from tubeaug.eval.plots import plot_trajectory
from tubeaug.eval.setup import default_setup
from tubeaug.learning.methods import MethodSpec
from tubeaug.learning.pipeline import RunConfig, make_agent_factory, run_method
from tubeaug.vision.camera import CameraConfig
from tubeaug.vision.world import WorldConfig

TABLE_KEYS = (
    ("success %", "success_rate", 100.0),
    ("expert gap %", "expert_gap", 1.0),
    ("pos MSE m^2", "pos_mse", 1.0),
    ("vel MSE m^2/s^2", "vel_mse", 1.0),
    ("policy ms/action", "policy_ms_per_action", 1.0),
    ("expert ms/action", "expert_ms_per_action", 1.0),
)


@dataclass(frozen=True)
class LearnConfig:
    """The main job.

    Attributes:
        preset: name of the preset these values came from (recorded in the results).
        methods: methods to train, each from its own demonstration(s) (see
            :mod:`tubeaug.learning.methods`); the first one's policy is the job's policy.
        seed: method seed (collection, initialisation, sample order).
        out: output folder.
        run: rounds, demonstrations, evaluation episodes, training and architecture.
        world: the world the camera sees (default: the procedural room).
        camera: the onboard camera.
        render_workers: renderer processes (1: render in this process).
    """

    preset: str = "quick"
    methods: tuple[str, ...] = ("vsa-100+bc", "bc")
    seed: int = 0
    out: Path = Path("runs/learn")
    run: RunConfig = field(default_factory=RunConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    render_workers: int = 1

    def __post_init__(self) -> None:
        require(len(self.methods) > 0, "methods", "need at least one method")
        for name in self.methods:
            MethodSpec.parse(name)
        require(self.seed >= 0, "seed", "must be a non-negative integer")
        require(self.render_workers >= 1, "render_workers", "must be >= 1")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if not np.isfinite(v) else f"{v:.3g}"
    return str(v)


def results_table(rows: dict[str, dict[str, Any]], expert: dict[str, Any]) -> str:
    """Markdown table of the job's results: one row per method plus the expert."""
    head = ["method", "demos"] + [f"{k} ({d})" for k, _, _ in TABLE_KEYS[:4]
                                  for d in ("noise", "wind")] + ["policy ms/action"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, rec in rows.items():
        cells = [name, _fmt(rec.get("demonstrations"))]
        for _, key, scale in TABLE_KEYS[:4]:
            for d in ("noise", "wind"):
                v = rec.get(f"{key}_{d}", float("nan"))
                cells.append(_fmt(v * scale if isinstance(v, float) else v))
        cells.append(_fmt(rec.get("policy_ms_per_action_noise")))
        lines.append("| " + " | ".join(cells) + " |")
    cells = ["expert (RTMPC)", "-"]
    for _, key, scale in TABLE_KEYS[:4]:
        for d in ("noise", "wind"):
            v = 0.0 if key == "expert_gap" else expert.get(f"expert_{key}_{d}", float("nan"))
            cells.append(_fmt(v * scale))
    cells.append(_fmt(expert.get("expert_ms_per_action_noise")))
    lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_learn(cfg: LearnConfig, progress: bool = True) -> dict[str, Any]:
    """Run (or resume) the main job; returns the flat results (see ``--json``)."""
    log = print if progress else (lambda _msg: None)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = out / "config.json"
    cfg_json = json.loads(json.dumps(dataclasses.asdict(cfg), default=str))
    if stamp.exists() and json.loads(stamp.read_text()) != cfg_json:
        raise ConfigError(str(out), "holds results of another configuration; pass a new --out "
                                    "folder or delete this one to start over")
    stamp.write_text(json.dumps(cfg_json, indent=2))
    t_start = time.perf_counter()
    setup = default_setup()
    run_cfg = dataclasses.replace(cfg.run, train=dataclasses.replace(cfg.run.train,
                                                                     progress=progress))
    baseline = ExpertBaseline(setup, cfg.run.eval_episodes)
    renderer = _renderer(cfg)
    try:
        rows: dict[str, dict[str, Any]] = {}
        for name in cfg.methods:
            spec = MethodSpec.parse(name)
            recs = run_method(spec, cfg.seed, setup, run_cfg, out / spec.name, baseline,
                              renderer.render_states, log=log)
            rows[spec.name] = recs[-1]
        first = MethodSpec.parse(cfg.methods[0])
        final_dir = out / first.name / f"round_{cfg.run.rounds - 1:02d}"
        shutil.copyfile(final_dir / "train" / "policy.pt", out / "policy.pt")
        shutil.copyfile(final_dir / "policy.onnx", out / "policy.onnx")
        _trajectory_plot(setup, first, out, baseline, renderer.render_states)
    finally:
        renderer.close()
    main = rows[first.name]
    result = {
        "preset": cfg.preset, "method": first.name, **{k: v for k, v in main.items()
                                                       if isinstance(v, int | float)},
        "methods": {k: {kk: vv for kk, vv in v.items() if isinstance(vv, int | float)}
                    for k, v in rows.items()},
        "wall_time_s": time.perf_counter() - t_start,
    }
    table = results_table(rows, main)
    _atomic_write(out / "results.json", json.dumps(result, indent=2, default=float))
    _atomic_write(out / "report.md", _report(cfg, table, result))
    log("\n" + table)
    return result


def _renderer(cfg: LearnConfig):  # -> ViewRenderer
    if cfg.render_workers > 1:
        from tubeaug.vision.pool import RendererPool

        return RendererPool(cfg.world, cfg.camera, workers=cfg.render_workers)
    from tubeaug.vision.renderer import Renderer

    return Renderer(cfg.world, cfg.camera)


def _trajectory_plot(setup, spec: MethodSpec, out: Path, baseline: ExpertBaseline,
                     render) -> None:
    """Fig. 6: the job's policy flying one wind episode, beside the expert on the same seed."""
    from tubeaug.learning.policy import load_policy

    policy = load_policy(out / "policy.pt")
    factory = make_agent_factory(spec, policy, setup, out / "policy.onnx")
    baseline_one = ExpertBaseline(setup, 1)
    _, flown = evaluate_policy(setup, factory, baseline_one, render if spec.uses_images else None,
                               domains=("noise+wind",))
    lo, hi = setup.flight.constraints.as_box()
    ep = flown["noise+wind"][0]
    plot_trajectory(ep.x, ep.x_des, setup.flight.dt, lo, hi, wind=ep.wind,
                    title=f"{spec.name} policy, noise+wind, seed {ep.seed}: {ep.outcome.name}",
                    path=out / "trajectory_wind", formats=("png", "svg"))
    ex = baseline_one.episodes("noise+wind")[0]
    plot_trajectory(ex.x, ex.x_des, setup.flight.dt, lo, hi, wind=ex.wind,
                    title=f"expert, noise+wind, seed {ex.seed}: {ex.outcome.name}",
                    path=out / "trajectory_wind_expert", formats=("png", "svg"))


def _report(cfg: LearnConfig, table: str, result: dict[str, Any]) -> str:
    return "\n".join([
        f"# tubeaug learn — preset `{cfg.preset}`", "",
        f"Methods {', '.join(cfg.methods)}; {cfg.run.demos_per_round} demonstration(s) per round, "
        f"{cfg.run.rounds} round(s); {cfg.run.train.epochs} epochs; "
        f"{cfg.run.eval_episodes} evaluation episodes per domain on seeds shared with the expert.",
        "", table, "",
        "Success: no state-constraint violation at any physics step. Expert gap: relative "
        "stage-cost difference to the expert on the same episodes, both successful. MSE over "
        "successful episodes.", "",
        "![policy under wind](trajectory_wind.png)", "",
        f"Wall time {result['wall_time_s']:.0f} s.", ""])


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
