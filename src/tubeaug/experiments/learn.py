"""``tubeaug learn``: the main job. From ONE expert demonstration (per method), augment, train,
and evaluate the policy against the expert in both deployment domains; write the policy, its
ONNX file, plots, ``results.json`` and ``report.md`` into the output folder.

Every method is evaluated on the validation seed block (``run.eval_episodes`` per domain); with
``run.test_episodes`` > 0 the job's policy (the first method's; the others are baselines) also
flies the test seed block, which no design choice sees, the expert on the same seeds
(:data:`tubeaug.eval.evaluate.SEED_BLOCKS`).

Rerunning the same command in the same folder resumes: finished rounds and a finished test
evaluation are read back, an interrupted training continues from its last epoch (see
:mod:`tubeaug.experiments.rounds`).
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.configs import load_preset
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError, require
from tubeaug.eval.evaluate import ExpertBaseline, records_block_text, seed_block_text
from tubeaug.eval.pair import EpisodePair
from tubeaug.eval.records import DomainMetrics, EpisodeStats, PolicyEvaluation
from tubeaug.experiments.demo_flight import DemoConfig, reconstruct_demonstration
from tubeaug.experiments.replay import replay
from tubeaug.experiments.rounds import (
    PAIR_FILE,
    RoundRecord,
    RunConfig,
    collection_seeds,
    evaluate_run,
    round_dir,
    run_method,
)
from tubeaug.experiments.tube_images import (
    TubeImages,
    augmentation_camera,
    from_old_keys,
    image_source,
)
from tubeaug.flight.config import ImportConfig
from tubeaug.flight.imported import CAMERA_FILE, ImportedFlight, import_flight, write_imported
from tubeaug.io import atomic_write_text, copy_records, dumps, read_json, write_json
from tubeaug.learning.deployment.card import write_policy_card
from tubeaug.learning.imitation.methods import Method
from tubeaug.learning.networks.policy import load_policy
from tubeaug.machine import MachineInfo
from tubeaug.reconstruction.config import ReconstructionSetup
from tubeaug.reconstruction.frames.folder import load_frame_renderer
from tubeaug.reconstruction.pipeline import read_path
from tubeaug.reconstruction.report import ReconstructionReport
from tubeaug.reconstruction.summaries import PathSummary
from tubeaug.runner.manifest import claim_folder
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS, Domain
from tubeaug.tables import markdown_table
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.onboard.camera import CameraSession
from tubeaug.vision.onboard.config import CameraModelConfig
from tubeaug.vision.render.base import ViewRenderer
from tubeaug.vision.worlds.coverage import FlightArea, require_flight_area_coverage
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import WorldConfig


@dataclass(frozen=True)
class LearnConfig:
    """The main job.

    Attributes:
        preset: name of the preset these values came from (recorded in the results).
        methods: methods to train, each from its own demonstration(s) (see
            :mod:`tubeaug.learning.imitation.methods`); the first one's policy is the job's policy.
        seed: method seed (collection, initialisation, sample order).
        out: output folder.
        run: rounds, demonstrations, evaluation episodes, training and architecture.
        task: the task (reference, environment, expert).
        world: the world the camera sees (default: the procedural room).
        camera: the policy's camera: the pinhole view its images are (of the vehicle's
            camera's frames, with ``camera_model``).
        camera_model: the camera the vehicle carries (:mod:`tubeaug.vision.onboard.config`):
            none (the policy's ideal pinhole, earlier results) or a real camera's file, whose
            frames the demonstrations record, the reconstruction runs on and every evaluation
            flies through; the policy sees their undistorted crop.
        render_workers: renderer processes (1: render in this process).
        video: write ``replay_wind.mp4``, the job's policy on the first noise+wind evaluation
            episode (camera, top view, the expert's shadow plan and tube).
        tube_images: where the tube samples' images come from
            (:class:`~tubeaug.experiments.tube_images.TubeImages`): the deployment world, a mesh
            (e.g. ``tubeaug reconstruct``'s), the mesh reconstructed from the job's own
            demonstration first (the paper's chain; the mesh and its report land in
            ``out/reconstruction``) with baked or frame views, or the true room degraded; the
            demonstrations and every evaluation still fly in ``world``, the deployment world.
        reconstruct: how that reconstruction is made (used with ``tube_images.kind =
            reconstruction`` only).
        compare_true_room: with an augmentation world, also train the first method augmented
            from the deployment world, and put it beside in the table.
        flight: a recorded flight log (``flight.log``, ``--flight LOG``; docs/flight-logs.md)
            to learn from instead of the simulated demonstration: its frames, estimates and
            calibration become the first round's demonstration (labelled by the expert
            replayed offline) and the reconstruction's input; its camera (the log's lens on
            ``camera_model``'s sensor and mounting) is the vehicle's camera of the job, with
            which every evaluation flies in the simulated ``world``.
    """

    preset: str = "quick"
    methods: tuple[str, ...] = ("vsa-100+bc", "bc")
    seed: int = 0
    out: Path = Path("runs/learn")
    run: RunConfig = field(default_factory=RunConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    camera_model: CameraModelConfig = field(default_factory=CameraModelConfig)
    render_workers: int = 1
    video: bool = True
    tube_images: TubeImages = field(default_factory=TubeImages)
    reconstruct: ReconstructionSetup = field(default_factory=ReconstructionSetup)
    compare_true_room: bool = False
    flight: ImportConfig = field(default_factory=ImportConfig)

    def __post_init__(self) -> None:
        require(len(self.methods) > 0, "methods", "need at least one method")
        for name in self.methods:
            Method.parse(name)
        require(self.seed >= 0, "seed", "must be a non-negative integer")
        require(self.render_workers >= 1, "render_workers", "must be >= 1")
        self.camera_model.check(self.camera)
        require(self.flight.log is None or not self.camera_model.ideal, "flight.log",
                "a flight log needs camera_model.file: the camera file whose sensor and "
                "mounting the log's camera_info lens goes with")

    @staticmethod
    def upgrade_fields(data: Mapping[str, Any]) -> dict[str, Any]:
        """The layout before :class:`TubeImages` (a ``config.json`` of an older run folder, a
        YAML file of today's users) in the new one: ``augment_world: W`` is ``tube_images:
        {kind: mesh, world: W}``, ``reconstruct: SETUP`` without ``tube_images`` is ``{kind:
        reconstruction}`` with that setup, ``reconstruct: null`` is ``{kind: "true"}``,
        ``augment_views: frames`` is ``views: frames``. A mapping without those keys is
        returned as it is."""
        out = dict(data)
        old = ("augment_world" in out or "augment_views" in out
               or ("reconstruct" in out and out["reconstruct"] is None)
               or ("reconstruct" in out and "tube_images" not in out))
        if not old:
            return out
        images = out.pop("tube_images", None)
        keys: dict[str, Any] = {k: out.pop(k) for k in ("augment_world", "augment_views")
                                if k in out}
        if "reconstruct" in out:
            keys["reconstruct"] = out["reconstruct"]
            if out["reconstruct"] is None:
                del out["reconstruct"]
        elif isinstance(images, Mapping) and images.get("kind") == "reconstruction":
            keys["reconstruct"] = {}
        out["tube_images"] = from_old_keys(keys, "augment_world", "config")
        return out


@dataclass(frozen=True)
class LearnResult:
    """What the main job measured (``results.json``, ``--json``).

    Attributes:
        preset: the preset's name.
        method: the job's policy (the first method).
        rounds: the final round record of each method (their evaluations: the validation
            seed block).
        wall_time_s: wall time of this run of the job [s].
        machine: where it ran.
        augment_world: the mesh the tube samples were rendered from (None: the deployment
            world).
        reconstruction: the reconstruction's report, when the job made one.
        test: the job's policy against the expert on the test seed block (None: not flown, as
            in a ``results.json`` written before the blocks were named).
        reconstruction_path: the path the reconstruction took (mapping, or a fallback to the
            estimated poses, with why; None: no reconstruction, or written before paths were
            recorded).
    """

    preset: str
    method: str
    rounds: dict[str, RoundRecord]
    wall_time_s: float
    machine: MachineInfo
    augment_world: str | None = None
    reconstruction: ReconstructionReport | None = None
    test: PolicyEvaluation | None = None
    reconstruction_path: PathSummary | None = None


COLUMNS = (("success %", "success_rate", 100.0), ("expert gap %", "expert_gap", 1.0),
           ("pos MSE m^2", "pos_mse", 1.0), ("vel MSE m^2/s^2", "vel_mse", 1.0))


def learn_preset(name: str) -> LearnConfig:
    """The configuration of the learn preset ``name`` (``configs/learn_<name>.yaml``)."""
    return load_preset(LearnConfig, "learn", name)


def main_job_config() -> LearnConfig:
    """The main job's configuration (``learn_quick.yaml``, what ``make run`` runs)."""
    return learn_preset("quick")


def _fmt(v: float | int | None) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "nan" if not np.isfinite(v) else f"{v:.3g}"
    return str(v)


def _cell(m: DomainMetrics, key: str, expert: bool) -> float:
    if key == "expert_gap":
        return 0.0 if expert else m.expert_gap
    return float(getattr(m.expert if expert else m.policy, key))


def results_table(rounds: dict[str, RoundRecord]) -> str:
    """Markdown table of the job's results: one row per method plus the expert."""
    head = ["method", "demos"] + [f"{k} ({d})" for k, _, _ in COLUMNS
                                  for d in ("noise", "wind")] + ["policy ms/action"]
    rows: list[list[str]] = []
    evaluated = {n: r for n, r in rounds.items() if r.evaluation is not None}
    for name, rec in evaluated.items():
        ev = rec.evaluation
        assert ev is not None
        cells = [name, _fmt(rec.demonstrations)]
        cells += [_fmt(_cell(ev[d], key, False) * scale) for _, key, scale in COLUMNS
                  for d in DEPLOYMENT_DOMAINS]
        cells.append(_fmt(ev[DEPLOYMENT_DOMAINS[0]].policy.ms_per_action.mean))
        rows.append(cells)
    if evaluated:
        ev = next(iter(evaluated.values())).evaluation
        assert ev is not None
        cells = ["expert (RTMPC)", "-"]
        cells += [_fmt(_cell(ev[d], key, True) * scale) for _, key, scale in COLUMNS
                  for d in DEPLOYMENT_DOMAINS]
        cells.append(_fmt(ev[DEPLOYMENT_DOMAINS[0]].expert.ms_per_action.mean))
        rows.append(cells)
    return markdown_table(head, rows)


def _success(stats: EpisodeStats) -> str:
    rate, lo, hi = stats.success_interval()
    return f"{100 * rate:.1f} ({100 * lo:.1f}–{100 * hi:.1f})"


def success_table(result: LearnResult) -> str:
    """Markdown table of the success rates with their 95 % Wilson intervals on each seed block:
    every method and the expert on the validation block, the job's policy and the expert on the
    test block (when flown)."""
    evaluations: list[tuple[str, str, PolicyEvaluation]] = [
        ("validation", name, rec.evaluation) for name, rec in result.rounds.items()
        if rec.evaluation is not None]
    if result.test is not None:
        evaluations.append(("test", result.method, result.test))
    rows: list[list[str]] = []
    for block in dict.fromkeys(b for b, _, _ in evaluations):
        mine = [(name, ev) for b, name, ev in evaluations if b == block]
        rows += [[block, name, _fmt(ev[DEPLOYMENT_DOMAINS[0]].policy.episodes),
                  *(_success(ev[d].policy) for d in DEPLOYMENT_DOMAINS)] for name, ev in mine]
        ev = mine[0][1]
        rows.append([block, "expert (RTMPC)", _fmt(ev[DEPLOYMENT_DOMAINS[0]].expert.episodes),
                     *(_success(ev[d].expert) for d in DEPLOYMENT_DOMAINS)])
    return markdown_table(["seed block", "method", "episodes per domain",
                           *(f"success % ({d}, 95 % Wilson)" for d in DEPLOYMENT_DOMAINS)], rows)


def _claim(cfg: LearnConfig) -> Path:
    """Create ``cfg.out`` or check that it holds this configuration's results."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = out / "config.json"
    mine = dumps(cfg)
    if stamp.exists() and stamp.read_text().strip() != mine and not _same_config(stamp, mine):
        raise ConfigError(str(out), "holds results of another configuration; pass a new --out "
                                    "folder or delete this one to start over")
    claim_folder(out, "learn")
    atomic_write_text(stamp, mine + "\n")
    return out


def _same_config(stamp: Path, mine: str) -> bool:
    """Whether the folder's ``config.json``, written in an older layout, is this configuration
    once converted (:meth:`LearnConfig.upgrade_fields`); it is then rewritten in the new one."""
    try:
        stored = read_json(stamp, LearnConfig)
    except ConfigError:
        return False
    return dumps(stored) == mine


def run_learn(cfg: LearnConfig, progress: bool = True) -> LearnResult:
    """Run (or resume) the main job."""
    log = print if progress else (lambda _msg: None)
    t_start = time.perf_counter()
    task = build_task(cfg.task)
    flight: ImportedFlight | None = None
    if cfg.flight.log is not None:  # every bad input refused before the folder is claimed
        flight = import_flight(cfg.flight, task, cfg.camera_model.load(), cfg.camera)
        log(f"[flight] {flight.report.summary()}")
    out = _claim(cfg)
    camera_model = cfg.camera_model
    if flight is not None:
        write_imported(flight, out / "flight")
        camera_model = dataclasses.replace(cfg.camera_model,
                                           file=str(out / "flight" / CAMERA_FILE))
    run_cfg = dataclasses.replace(cfg.run, train=dataclasses.replace(cfg.run.train,
                                                                     progress=progress))
    baseline = ExpertBaseline(task, cfg.run.eval_episodes)
    images = cfg.tube_images
    report, augment_world = None, None
    if not images.from_reconstruction:
        augment_world = images.augment_world(cfg.world, None)
    if augment_world is not None:
        require_augmentation_coverage(augment_world, task.windows, cfg.camera)
    if images.from_reconstruction:
        demo = DemoConfig(task=cfg.task, domain=Domain.NOISE, world=cfg.world,
                          policy_camera=cfg.camera, camera_model=camera_model,
                          seed=collection_seeds(cfg.seed, 0, cfg.run.demos_per_round)[0])
        report = reconstruct_demonstration(cfg.reconstruct, demo, out / "reconstruction",
                                           flight=flight)
        augment_world = images.augment_world(cfg.world, report.mesh)
    session = CameraSession(cfg.world, camera_model, cfg.camera, task.flight.dt,
                            cfg.render_workers)
    seen = session.source
    augment: ViewRenderer | CameraSession | None = None
    if images.views == "frames":
        augment = load_frame_renderer(out / "reconstruction", cfg.camera)
    elif augment_world is not None:
        augment = augmentation_camera(augment_world, images, camera_model, cfg.camera,
                                      task.flight.dt, cfg.render_workers)
    rounds: dict[str, RoundRecord] = {}
    test: PolicyEvaluation | None = None
    try:
        for name in cfg.methods:
            parsed = Method.parse(name)
            rounds[parsed.name] = run_method(
                parsed, cfg.seed, task, run_cfg, out / parsed.name, baseline, seen, log=log,
                augment_render=None if augment is None else image_source(augment),
                given=None if flight is None else [flight.demonstration])[-1]
        first = next(iter(rounds))
        if augment is not None and cfg.compare_true_room:
            parsed = Method.parse(first)
            rounds[f"{first}, true room"] = run_method(
                parsed, cfg.seed, task, run_cfg, out / f"{first}-true-room", baseline, seen,
                log=log, given=None if flight is None else [flight.demonstration])[-1]
        if cfg.run.test_episodes > 0:
            test = evaluate_run(Method.parse(cfg.methods[0]), task, out / first, cfg.run.rounds,
                                ExpertBaseline(task, cfg.run.test_episodes, "test"), seen)
            log(f"[{first}] test seed block:{_test_summary(test)}")
        final_dir = round_dir(out / first, cfg.run.rounds - 1)
        shutil.copyfile(final_dir / "train" / "policy.pt", out / "policy.pt")
        shutil.copyfile(final_dir / "policy.onnx", out / "policy.onnx")
        write_policy_card(load_policy(out / "policy.pt"), task.flight.dt, out / "policy.json")
        pair = EpisodePair.load(final_dir / PAIR_FILE)
        pair.plot(out / "trajectory_wind", first)
        if cfg.video:
            replay(task, seen, out / "replay_wind.mp4", Domain.NOISE_WIND, pair.seed,
                   out / "policy.onnx", title=f"{first} policy, noise+wind, seed {pair.seed}")
    finally:
        session.close()
        if augment is not None:
            augment.close()
    result = LearnResult(cfg.preset, first, rounds, time.perf_counter() - t_start,
                         MachineInfo.here(),
                         None if augment_world is None else augment_world.source, report, test,
                         None if report is None else read_path(out / "reconstruction"))
    table = results_table(rounds)
    write_json(out / "results.json", result)
    atomic_write_text(out / "report.md", _report(cfg, table, result))
    log("\n".join(["", *_augmentation_lines(result)[1:], "", table, "", success_table(result)]))
    return result


def _test_summary(ev: PolicyEvaluation) -> str:
    return " " + "; ".join(f"success {d} {_success(ev[d].policy)} %, expert "
                           f"{_success(ev[d].expert)} %" for d in DEPLOYMENT_DOMAINS)


def require_augmentation_coverage(world: WorldConfig, windows: np.ndarray,
                                  camera: CameraConfig) -> None:
    """Refuse, before any work, an augmentation world that lies under none of the flight.

    The flight area is the reference's horizontal extent (``windows`` (T + 1, N + 1, 8): the
    task's reference windows) at its mean height, down to the camera's far plane; a world that
    covers less than 1 % of it (a wrong scale, up axis or translation) cannot give the tube
    samples any view of the room, and training on it would end at 0 % success minutes later.
    """
    xyz = windows[:, 0, :3]
    pad = 0.25  # m: a reference on a line still has an area under it
    area = FlightArea(x=(float(xyz[:, 0].min()) - pad, float(xyz[:, 0].max()) + pad),
                      y=(float(xyz[:, 1].min()) - pad, float(xyz[:, 1].max()) + pad),
                      height=float(xyz[:, 2].mean()), depth=camera.far)
    require_flight_area_coverage(build_world(world), area=area,
                                 field="tube_images.world.source")


def _trajectory_text(cfg: LearnConfig) -> str:
    t = cfg.task.trajectory
    if t.kind == "waypoints":
        return f"waypoints from {t.waypoints}"
    params = t.lemniscate if t.kind == "lemniscate" else t.circle
    return f"{t.kind} ({', '.join(f'{k} {v}' for k, v in params.__dict__.items())})"


def _augmentation_lines(result: LearnResult) -> list[str]:
    if result.augment_world is None:
        return []
    lines = ["", f"Tube samples rendered from `{result.augment_world}`; the demonstrations and "
                 "every evaluation fly in the deployment world."]
    rep = result.reconstruction
    if rep is not None:
        lines.append(
            f"Reconstructed from the demonstration's {rep.images} images: "
            f"{rep.registered_fraction:.2f} registered, "
            + ("no true camera poses to compare with (a flight log)"
               if rep.camera_centre_error_median_m is None else
               f"camera centres within {rep.camera_centre_error_median_m:.3f} m (median) of "
               "the true ones")
            + f", coverage {rep.coverage:.3f}, {rep.triangles} triangles "
            f"(`reconstruction/report.md`); {rep.total_seconds:.0f} s.")
        path = result.reconstruction_path
        if path is not None and path.path != "mapping":
            lines.append(f"Reconstruction path: {path.path} (incremental mapping could not "
                         f"register the images: {'; '.join(path.reasons)}).")
        if rep.accuracy_median_m is not None:
            lines.append(f"Against the true room: surface within {rep.accuracy_median_m:.3f} m "
                         f"(median), completeness {rep.completeness or float('nan'):.3f}"
                         + _view_error_text(rep) + ".")
    return lines


def _view_error_text(rep: ReconstructionReport) -> str:
    parts = [f"{name} views grey MAE {v.mae_grey:.1f} ({100 * v.white_fraction:.1f} % white)"
             for name, v in (("reference", rep.reference_views), ("tube", rep.tube_views))
             if v is not None]
    return "; " + ", ".join(parts) if parts else ""


CONFIG_FILE = "config.json"  # the run's configuration (the folder's protocol)
RESULT_FILE = "results.json"
REPORT_FILE = "report.md"
FIGURE_FILES = ("trajectory_wind.png", "trajectory_wind.svg")


def make_learn_report(out: Path) -> Path:
    """Write ``report.md`` of the main job's folder ``out`` again from its records alone
    (``config.json`` and ``results.json``); the same records give the same bytes.

    Returns:
        The path of the report.
    """
    out = Path(out)
    cfg = read_json(out / CONFIG_FILE, LearnConfig)
    result = read_json(out / RESULT_FILE, LearnResult)
    # the rows in the order the job ran them: its methods, then its true-room comparison
    ran = sorted(result.rounds, key=lambda n: (cfg.methods.index(n) if n in cfg.methods
                                               else len(cfg.methods)))
    table = results_table({n: result.rounds[n] for n in ran})
    atomic_write_text(out / REPORT_FILE, _report(cfg, table, result))
    return out / REPORT_FILE


def archive_learn(out: Path, dest: Path) -> Path:
    """Copy the main job's records (``config.json``, ``results.json`` and the figure of its
    noise+wind episode; no datasets, checkpoints or policies) into ``dest`` and write its report
    there, from which :func:`make_learn_report` regenerates it.

    Returns:
        The path of the report.
    """
    copy_records(out, dest, [CONFIG_FILE, RESULT_FILE, *FIGURE_FILES])
    return make_learn_report(dest)


def _test_text(result: LearnResult) -> str:
    """The report's clause on the test block ('' when it was not flown)."""
    if result.test is None:
        return ""
    n = result.test[DEPLOYMENT_DOMAINS[0]].policy.episodes
    return (f"; {result.method} also flew {n} episodes per domain on "
            f"{seed_block_text('test', n)}, which no design choice saw, the expert the same seeds")


def _report(cfg: LearnConfig, table: str, result: LearnResult) -> str:
    """The report; one of a ``results.json`` whose records name no seed block (written before
    the blocks were named) keeps the words and tables it was written with."""
    validation = [r.evaluation.seed_block for r in result.rounds.values()
                  if r.evaluation is not None]
    named = result.test is not None or any(b is not None for b in validation)
    return "\n".join([
        f"# tubeaug learn — preset `{cfg.preset}`", "",
        f"Methods {', '.join(cfg.methods)}; {cfg.run.demos_per_round} demonstration(s) per round, "
        f"{cfg.run.rounds} round(s); {cfg.run.train.epochs} epochs; "
        f"{cfg.run.eval_episodes} evaluation episodes per domain on "
        f"{records_block_text(validation, cfg.run.eval_episodes, 'seeds')} shared with the "
        f"expert{_test_text(result)}. Reference: {_trajectory_text(cfg)}.",
        *_augmentation_lines(result), "", table, "",
        *(["Success per seed block with its 95 % Wilson interval (episodes treated as "
           "independent):", "", success_table(result), ""] if named else []),
        "Success: no state-constraint violation at any physics step. Expert gap: relative "
        "stage-cost difference to the expert on the same episodes, both successful. MSE over "
        "successful episodes.", "",
        "![policy under wind](trajectory_wind.png)", "",
        "Video of that episode: `replay_wind.mp4` (camera, top view, the expert's shadow plan "
        "and tube). Training curves: `tensorboard --logdir " + str(cfg.out) + "`.", "",
        f"Wall time {result.wall_time_s:.0f} s on {result.machine.cpu} "
        f"({', '.join(result.machine.isa)}).", ""])
