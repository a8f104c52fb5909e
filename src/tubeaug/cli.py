"""The ``tubeaug`` command: one entry point, one subcommand per job.

Every option is typed and documented (``tubeaug <command> --help``). Invalid input is reported as
one line naming the field and the reason, with a non-zero exit status and no traceback.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import tyro
from tyro.extras import SubcommandApp

from tubeaug.errors import ConfigError
from tubeaug.io import dumps
from tubeaug.reconstruction.config import Imaging, ReconstructionConfig

if TYPE_CHECKING:
    from tubeaug.experiments.registry import Registration
    from tubeaug.vision.worlds.world import WorldConfig

app = SubcommandApp()
bench = SubcommandApp()
flight = SubcommandApp()
app.command(flight, name="flight", help=(
    "Flight logs as ROS 2 bags (docs/flight-logs.md): import (a bag as the project's "
    "demonstration record), export (a simulated flight as a bag), replay (a policy on a "
    "logged flight's frames and estimates)."))
app.command(bench, name="bench", help=(
    "Benchmarks, each measured in one process against its reference, as ratios: expert (the "
    "fast QP vs CVXPY), render (images/s vs pybullet), policy (inference latency vs the "
    "expert, training samples/s fast vs fp32), sim (steps/s vs RotorPy). `--json` for numbers."))

Domain = Literal["noise", "noise+wind"]


def _flat(result: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in result.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _emit(result: dict[str, Any], as_json: bool, title: str) -> None:
    """Print a (nested) result dict as one JSON object or as an aligned table."""
    if as_json:
        print(dumps(result, indent=None))  # one line, strict JSON
        return
    print(title)
    flat = _flat(result)
    width = max(len(k) for k in flat) if flat else 0
    for k, v in flat.items():
        shown = f"{v:.6g}" if isinstance(v, float) else str(v)
        print(f"  {k:<{width}}  {shown}")


def _emit_record(report: Any, out: Path | None, as_json: bool,
                 summary: Callable[[Any], str], table: Callable[[Any], str]) -> None:
    """Write a typed record to ``out`` (if given), then print it as one JSON line or as its
    ``summary`` line and markdown ``table`` (each formatted only when printed)."""
    from tubeaug.io import write_json

    if out is not None:
        write_json(out, report)
    if as_json:
        print(dumps(report, indent=None))
        return
    print(summary(report))
    print(table(report), end="")


@app.command(name="expert")
def expert_cmd(
    domain: Domain = "noise",
    episodes: int = 20,
    seed: int = 0,
    out: Path | None = None,
    trajectory: str = "lemniscate",
    tube: Literal["monte_carlo", "support", "empirical"] = "monte_carlo",
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """Fly the output-feedback RTMPC expert along the reference and report its metrics.

    Args:
        domain: deployment domain: sensing noise only, or noise and wind gusts.
        episodes: number of seeded episodes (episode i uses seed + i).
        seed: seed of the first episode.
        out: folder for the plot of one episode (top view + velocity); none written if omitted.
        trajectory: lemniscate (the paper's figure-eight), circle, or a waypoint CSV file
            (t,x,y,z [s, m]).
        tube: the tube that tightens the constraints: monte_carlo (the paper's), support
            (exact) or empirical (calibrated on flights of the nonlinear simulator).
        json_: print one JSON object instead of a table.
    """
    from tubeaug.envs.task import build_task, task_config
    from tubeaug.eval.expert import run_expert_episodes
    from tubeaug.io import to_jsonable

    task = build_task(task_config(trajectory, tube_method=tube))
    summary = run_expert_episodes(task, domain=domain, episodes=episodes, seed=seed, out=out,
                                  progress=not json_)
    _emit(to_jsonable(summary, strict=False), json_,
          f"expert, domain {domain}, {episodes} episodes")


@app.command(name="tube-coverage")
def tube_coverage_cmd(
    episodes: int = 100,
    domain: Literal["noise", "noise+wind", "both"] = "both",
    seed: int = 2_000_000,
    tube: Literal["monte_carlo", "empirical"] = "monte_carlo",
    trajectory: str = "lemniscate",
    calibration_episodes: int = 100,
    out: Path | None = None,
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """How often the deviations x - x_bar and x_hat - x_bar of held-out nonlinear flights of
    the expert leave the Monte Carlo, the exact and the empirical tube, per state component,
    with 95 % Clopper-Pearson intervals and the worst ratio to the tube's half-width.

    Args:
        episodes: held-out flights per domain (flight i uses seed + i).
        domain: noise, noise+wind, or both.
        seed: seed of the first held-out flight (apart from the evaluation seeds and the
            empirical tube's calibration seeds).
        tube: the tube that tightens the constraints of the expert that flies.
        trajectory: lemniscate (the paper's figure-eight), circle, or a waypoint CSV file.
        calibration_episodes: calibration flights per domain of the empirical tube.
        out: also write the record as JSON to this file.
        json_: print the record as one JSON object instead of tables.
    """
    from tubeaug.envs.task import build_task, task_config
    from tubeaug.eval.tube_coverage import markdown, measure_tube_coverage, summary_line

    task = build_task(task_config(trajectory, tube_method=tube,
                                  empirical_episodes=calibration_episodes))
    domains = ["noise", "noise+wind"] if domain == "both" else [domain]
    report = measure_tube_coverage(task, episodes=episodes, seed=seed, domains=domains)
    _emit_record(report, out, json_, summary_line, markdown)


@bench.command(name="expert")
def bench_expert(json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
                 steps: int = 300) -> None:
    """Time the fast expert QP against the CVXPY reference on one closed loop (one process).

    Args:
        json_: print one JSON object.
        steps: closed-loop steps.
    """
    from tubeaug.bench import expert as bexpert
    from tubeaug.bench import sim as bsim

    result = bexpert.run(n_steps=steps)
    result.update(bsim.run())
    _emit(result, json_, "bench expert")


@bench.command(name="render")
def bench_render(json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
                 workers: int = 2, world: str | None = None) -> None:
    """Renderer throughput (64x64, 128x128; single, batched, pooled) against pybullet's camera;
    with --world, a mesh's images/s beside the default room's.

    Args:
        json_: print one JSON object.
        workers: renderer processes of the pooled measurement.
        world: a mesh file (e.g. a reconstruction) to measure against the default room.
    """
    from tubeaug.bench import render as brender
    from tubeaug.vision.worlds.world import WorldConfig

    if world is not None:
        _emit(brender.run_world(WorldConfig(source=world), workers=workers), json_,
              f"bench render {world}")
        return
    _emit(brender.run(workers=workers), json_, "bench render")


@bench.command(name="policy")
def bench_policy(json_: Annotated[bool, tyro.conf.arg(name="json")] = False) -> None:
    """Batch-1 latency and action error of the policy's inference options (torch, ONNX Runtime
    variants, OpenVINO if installed) timed interleaved with the expert (Table III), the default's
    speed-up over the expert; training samples/s, fast path vs fp32 batch 32 (train_speedup);
    augmentation samples/s.

    Args:
        json_: print one JSON object.
    """
    from tubeaug.bench import policy as bpolicy

    _emit(bpolicy.run(), json_, "bench policy")


@bench.command(name="training")
def bench_training(
    batch_size: int = 128,
    threads: int = 1,
    extra: tuple[str, ...] = ("fast_fp32_b32", "fast_fp32_b128", "main_job"),
    repeats: int = 5,
    samples: int = 8192,
    profile: bool = True,
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """Training samples/s of the fast path and of the plain fp32 batch-32 reference (one
    thread, torch's default Adam, contiguous layout), each configuration in its own process,
    one epoch per block, blocks interleaved, medians; per core (samples/s over CPU share:
    train_speedup_per_core, <name>_speedup_per_core) and per wall second, with the machine and
    its load.

    Args:
        batch_size: batch of the fast path.
        threads: torch threads of the fast path and its variants (the reference keeps one).
        extra: more configurations to interleave (names of tubeaug.bench.training.EXTRA).
        repeats: timed blocks per configuration.
        samples: rows of the synthetic dataset (one epoch per block).
        profile: add the fast path's phase profile and top operators.
        json_: print one JSON object.
    """
    from tubeaug.bench import training as btraining

    _emit(btraining.run(samples=samples, repeats=repeats, batch_size=batch_size,
                        threads=threads, extra=extra, profile=profile, baseline_threads=1),
          json_, "bench training")


def _placed_world(world: str, up: Literal["z", "y"], scale: float,
                  rotation_deg: tuple[float, float, float],
                  translation: tuple[float, float, float],
                  matrix: tuple[float, ...] | None) -> WorldConfig:
    """The WorldConfig of a world given on the command line with its placement options."""
    from tubeaug.vision.worlds.placement import as_matrix4
    from tubeaug.vision.worlds.world import WorldConfig

    return WorldConfig(source=world, up=up, scale=scale, rotation_deg=rotation_deg,
                       translation=translation,
                       matrix=None if matrix is None else as_matrix4(matrix, "world.matrix"))


@app.command(name="sample-coverage")
def sample_coverage_cmd(
    wind: tuple[float, ...] = (0.0, 0.15, 0.20, 0.25),
    scales: tuple[float, ...] = (1.0, 1.25, 1.5),
    episodes: int = 20,
    trajectory: str = "lemniscate",
    out: Path | None = None,
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """How much of the states the expert's evaluation flights visit lie in the region VSA
    samples around ONE demonstration (the tube section scaled by each factor, around the
    demonstration's nominal states), per state component and wind level, with 95 %
    Clopper-Pearson intervals.

    Args:
        wind: gust magnitudes [fraction of m g], every gust at the level (as the envelope's
            wind family).
        scales: factors of the sampling tube's section (``run.tube_scale``; 1: the tube).
        episodes: evaluation flights per level (the shared evaluation seeds).
        trajectory: lemniscate (the paper's figure-eight), circle, or a waypoint CSV file.
        out: also write the record as JSON to this file.
        json_: print the record as one JSON object instead of a table.
    """
    from tubeaug.envs.task import build_task, task_config
    from tubeaug.experiments.sample_coverage import (
        markdown,
        measure_sample_coverage,
        summary_line,
    )

    task = build_task(task_config(trajectory))
    report = measure_sample_coverage(task, wind, scales, episodes=episodes)
    _emit_record(report, out, json_, summary_line, markdown)


@app.command(name="render")
def render_cmd(
    out: Path,
    world: str = "default",
    state: tuple[float, float, float, float, float, float, float, float] = (
        0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0),
    along_reference: bool = False,
    views: int = 24,
    size: int = 64,
    up: Literal["z", "y"] = "z",
    scale: float = 1.0,
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0),
    matrix: tuple[float, ...] | None = None,
    trajectory: str = "lemniscate",
) -> None:
    """Render what the onboard camera sees: one view, or a contact sheet along the reference.

    A mesh file is placed by p_world = M U p_file: U from --up, M from --scale, --rotation-deg
    and --translation, or from --matrix. A mesh that covers (almost) none of the flight area is
    refused with its bounds after the transform.

    Args:
        out: PNG file to write.
        world: "default" (the procedural room) or a mesh file (OBJ+MTL, PLY, GLB/GLTF).
        state: linear state x, y, z [m], vx, vy, vz [m/s], roll, pitch [rad] (world frame).
        along_reference: write a contact sheet of views along the reference instead.
        views: number of views of the contact sheet.
        size: image side [px].
        up: the mesh file's up axis ("y" for glTF and most Y-up OBJ exports).
        scale: scale of a mesh file's coordinates [m per unit].
        rotation_deg: roll, pitch, yaw [deg] (ZYX Euler) applied after scaling.
        translation: x, y, z [m] applied last.
        matrix: instead of the three above: a 4 x 4 similarity, 16 numbers row by row.
        trajectory: the reference of --along-reference: lemniscate, circle, or a waypoint CSV
            file (t,x,y,z [s, m]).
    """
    from tubeaug.envs.task import task_config
    from tubeaug.experiments.sheets import along_reference_sheet
    from tubeaug.vision.camera.pinhole import CameraConfig
    from tubeaug.vision.sheets import render_single
    from tubeaug.vision.worlds.coverage import require_flight_area_coverage
    from tubeaug.vision.worlds.loader import build_world

    wcfg = _placed_world(world, up, scale, rotation_deg, translation, matrix)
    cam = CameraConfig(width=size, height=size)
    scene = build_world(wcfg)
    if not wcfg.is_default:
        require_flight_area_coverage(scene)
    if along_reference:
        task = task_config(trajectory)
        traj = task.trajectory.build(task.flight.vehicle.gravity)
        path = along_reference_sheet(out, scene, n=views, camera=cam, traj=traj)
    else:
        render_single(scene, state, camera=cam, out=out)
        path = out
    print(f"wrote {path}")


@bench.command(name="sim")
def bench_sim(json_: Annotated[bool, tyro.conf.arg(name="json")] = False) -> None:
    """Simulator throughput: one vehicle, 64 batched, and RotorPy on the same inputs.

    Args:
        json_: print one JSON object.
    """
    from tubeaug.bench import sim as bsim

    _emit(bsim.run(), json_, "bench sim")


TRAJECTORY_HELP = ("the reference: lemniscate (the paper's figure-eight, the default), circle, "
                   "or a waypoint CSV file with columns t,x,y,z [s, m]")


def _with_trajectory(cfg: Any, choice: str) -> Any:
    """``cfg`` (a LearnConfig or SweepConfig) flying the reference ``choice``."""
    import dataclasses

    return dataclasses.replace(cfg, task=cfg.task.with_trajectory(choice))


def _with_augment_world(cfg: Any, path: str) -> Any:
    """``cfg`` rendering its tube samples from the mesh file ``path`` (a LearnConfig's
    ``tube_images: {kind: mesh}``, a SweepConfig's ``augment_world``)."""
    import dataclasses

    from tubeaug.experiments.tube_images import TubeImages
    from tubeaug.vision.worlds.world import WorldConfig

    world = WorldConfig(source=path)
    if hasattr(cfg, "tube_images"):
        return dataclasses.replace(cfg, tube_images=TubeImages(kind="mesh", world=world))
    return dataclasses.replace(cfg, augment_world=world)


def _with_augment_views(cfg: Any, views: str) -> Any:
    """``cfg`` rendering its tube samples from the reconstruction's ``views``: ``frames`` (the
    demonstration's own frames) or ``mesh`` (its baked texture; ``tube_images.views``)."""
    import dataclasses

    from tubeaug.errors import ConfigError, require

    if not hasattr(cfg, "tube_images"):
        raise ConfigError("--augment-views", "only the main job (tubeaug learn) takes it")
    require(views in ("mesh", "frames"), "--augment-views",
            f"must be 'mesh' or 'frames', got {views!r}")
    images = dataclasses.replace(cfg.tube_images, views="baked" if views == "mesh" else views)
    return dataclasses.replace(cfg, tube_images=images)


def _with_flight(cfg: Any, path: str) -> Any:
    """``cfg`` learning from the flight log ``path`` (a LearnConfig's ``flight.log``)."""
    import dataclasses

    from tubeaug.errors import ConfigError

    if not hasattr(cfg, "flight"):
        raise ConfigError("--flight", "only the main job (tubeaug learn) takes it")
    return dataclasses.replace(cfg, flight=dataclasses.replace(cfg.flight, log=path))


def _with_vehicle(cfg: Any, path: str) -> Any:
    """``cfg`` flown by the vehicle of the file ``path``, its expert and tube designed for it
    (refused when no tube exists)."""
    import dataclasses

    from tubeaug.flight.vehicle import load_vehicle, vehicle_task

    task = vehicle_task(cfg.task, load_vehicle(path), name=f"--vehicle {path}")
    return dataclasses.replace(cfg, task=task)


def _without_tensorboard(cfg: Any, _: str) -> Any:
    """``cfg`` writing no TensorBoard events."""
    import dataclasses

    run = dataclasses.replace(cfg.run, tensorboard=False,
                              train=dataclasses.replace(cfg.run.train, tensorboard=False))
    return dataclasses.replace(cfg, run=run)


def config_command(name: str, argv: list[str]) -> None:
    """``tubeaug KIND [--preset NAME | --config FILE] [--json] [--trajectory T]
    [--any.field VALUE]`` for the experiment kind ``name`` of the registry."""
    from tubeaug.configs import Shortcut, config_cli
    from tubeaug.experiments.registry import experiment, registration

    kind = experiment(name)
    shortcuts = [
        Shortcut("--trajectory", TRAJECTORY_HELP, _with_trajectory),
        Shortcut("--augment-world", "PATH: render the tube samples from this mesh (e.g. "
                 "`tubeaug reconstruct`'s); demonstrations and evaluation stay in the deployment "
                 "world", _with_augment_world),
        Shortcut("--augment-views", "frames|mesh: the tube samples from the reconstruction's "
                 "demonstration frames warped through its depth, or from its baked texture "
                 "(tube_images.views)", _with_augment_views),
        Shortcut("--no-tensorboard", "write no TensorBoard event files", _without_tensorboard,
                 takes_value=False),
        Shortcut("--flight", "LOG: learn from a recorded flight (a rosbag2 folder or .mcap "
                 "file; docs/flight-logs.md) instead of the simulated demonstration",
                 _with_flight),
        Shortcut("--vehicle", "FILE: fly the vehicle of this YAML file (mass, inertia, rotors, "
                 "drag, attitude time constant, command limits); the expert and tube are "
                 "designed for it", _with_vehicle),
    ] if kind.cli_shortcuts else []
    cfg, as_json = config_cli(kind.config_type, kind.preset_prefix, argv, f"tubeaug {name}",
                              registration(name).summary, shortcuts,
                              default_preset=kind.default_preset)
    result = kind.run(cfg, progress=not as_json)
    if kind.report_after_run:
        print(f"wrote {kind.report(kind.folder(cfg))}")
    elif as_json and result is not None:
        print(dumps(result, indent=None))


@app.command(name="replay")
def replay_cmd(
    out: Path,
    policy: Path | None = None,
    domain: Literal["noise", "noise+wind", "dr"] = "noise+wind",
    seed: int = 1_000_000,
    trajectory: str = "lemniscate",
    world: str = "default",
) -> None:
    """One episode as an MP4 video: the onboard camera beside the top view with the reference,
    the MPC's plan and tube, the wind, the time and the outcome.

    Args:
        out: the .mp4 file to write.
        policy: a policy file (policy.pt or policy.onnx) to fly; none: the expert flies. A policy
            is shadowed by the expert, whose plan and tube the video shows.
        domain: the domain of the episode.
        seed: the episode's seed (1000000 is the first evaluation episode).
        trajectory: lemniscate (the paper's figure-eight), circle, or a waypoint CSV file
            (t,x,y,z [s, m]).
        world: "default" (the procedural room) or a mesh file.
    """
    from tubeaug.envs.task import build_task, task_config
    from tubeaug.experiments.replay import replay
    from tubeaug.vision.render.renderer import Renderer
    from tubeaug.vision.worlds.world import WorldConfig

    task = build_task(task_config(trajectory))
    with Renderer(WorldConfig(source=world)) as renderer:
        path, episode = replay(task, renderer.render_states, out, domain, seed, policy)
    print(f"wrote {path} ({episode.n_steps} steps, {episode.outcome.name})")


@app.command(name="reconstruct")
def reconstruct_cmd(
    out: Path,
    dataset: Path | None = None,
    demonstration: int = 0,
    seed: int = 0,
    trajectory: str = "lemniscate",
    world: str = "default",
    style: Literal["mosaic", "pitch", "concrete", "carpet"] = "mosaic",
    up: Literal["z", "y"] = "z",
    scale: float = 1.0,
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0),
    matrix: tuple[float, ...] | None = None,
    imaging: Imaging = Imaging(),  # noqa: B008 - a frozen config, read only
    settings: ReconstructionConfig = ReconstructionConfig(),  # noqa: B008 - frozen, read only
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """The room as a textured mesh from one demonstration's camera images: structure from motion
    (pycolmap) aligned to the expert's ESTIMATED poses, stereo depth, TSDF fusion, a baked
    texture; with report.json/report.md and a contact sheet of true vs reconstructed views.

    Args:
        out: the output folder (a rerun resumes from its finished stages).
        dataset: reconstruct from demonstration --demonstration of this dataset file instead of
            flying the expert's source-domain demonstration of episode seed --seed.
        demonstration: which demonstration of --dataset.
        seed: the episode seed of the flown demonstration (0: the main job's).
        trajectory: lemniscate (the paper's figure-eight), circle, or a waypoint CSV file.
        world: the deployment world the demonstration's images are rendered from: "default"
            (the procedural room) or a mesh file, placed as in `tubeaug render` (--up, --scale,
            --rotation-deg, --translation or --matrix).
        style: the procedural room's surfaces: mosaic (the default room), or the texture-poor
            pitch, concrete or carpet (docs/vision.md); ignored for a mesh file.
        up: the mesh file's up axis ("y" for glTF and most Y-up OBJ exports).
        scale: scale of a mesh file's coordinates [m per unit], e.g. 0.01 for centimetres.
        rotation_deg: roll, pitch, yaw [deg] (ZYX Euler) applied after scaling.
        translation: x, y, z [m] applied last.
        matrix: instead of the three above: a 4 x 4 similarity, 16 numbers row by row.
        imaging: the reconstruction camera (320x240 by default) and the report's tube views.
        settings: the stages' settings.
        json_: print the report as one JSON object.
    """
    from tubeaug.envs.task import task_config
    from tubeaug.experiments.demo_flight import DemoConfig, reconstruct_demonstration
    from tubeaug.reconstruction.config import ReconstructionSetup

    task = task_config(trajectory)
    placed = _placed_world(world, up, scale, rotation_deg, translation, matrix)
    demo = DemoConfig(task=task, seed=seed, world=dataclasses.replace(placed, style=style))
    report = reconstruct_demonstration(ReconstructionSetup(imaging, settings), demo, out,
                                       dataset=dataset, index=demonstration)
    if json_:
        print(dumps(report, indent=None))
    else:
        print(f"wrote {report.mesh}: {report.registered}/{report.images} images registered, "
              f"camera centres {report.camera_centre_error_median_m} m (median) from the true "
              f"ones, coverage {report.coverage:.3f}{_path_text(out)}; see "
              f"{Path(out) / 'report.md'}")


def _path_text(out: Path) -> str:
    """", path priors" when a reconstruction in ``out`` fell back, else nothing."""
    from tubeaug.reconstruction.pipeline import read_path

    path = read_path(out)
    return "" if path is None or path.path == "mapping" else f", path {path.path}"


@app.command(name="report")
def report_cmd(results_dir: tyro.conf.Positional[Path], archive: Path | None = None) -> None:
    """The report of a results folder, from its records alone: a sweep's Tables I-III and
    Figures 4-6 (Markdown, CSV, PNG, SVG) in its report/ folder, a study's or an envelope's
    table and figures, the main job's report.md. The kind is read from the folder's
    tubeaug.json (folders from before it: from sweep.json, study.json, envelope.json or
    results.json).

    Args:
        results_dir: the folder a `tubeaug learn`, `sweep`, `study` or `envelope` wrote.
        archive: also copy the records (sweep.json, every job.json and Fig. 6 file; a study's
            records and reconstruction reports; no datasets, checkpoints or meshes) into this
            folder and write the report there, so that `tubeaug report ARCHIVE` regenerates it
            from the records alone.
    """
    from tubeaug.experiments.registry import experiment, kind_of

    kind = experiment(kind_of(results_dir))
    print(f"wrote {kind.report(results_dir)}")
    if archive is not None:
        print(f"wrote {kind.archive_folder(results_dir, archive)}")


def _export_formats() -> Any:
    """``--format``'s choices: the registered export formats, read when ``tubeaug export`` is
    parsed (the annotation is evaluated then), so a format registered by an imported module
    is offered too."""
    from tubeaug.export import write  # noqa: F401  (registers the built-in formats)
    from tubeaug.export.registry import names

    return tyro.constructors.PrimitiveConstructorSpec(
        nargs=1, metavar="{" + ",".join(names()) + "}", instance_from_str=lambda args: args[0],
        is_instance=lambda value: isinstance(value, str), str_from_instance=lambda v: [v],
        choices=names())


@app.command(name="camera")
def camera_cmd(policy: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="POLICY")],
               out: Path | None = None) -> None:
    """Say which camera a policy file (policy.pt or policy.onnx) expects; --out writes that
    camera's file (ROS camera_info layout with its sensor: block) for the vehicle's runner
    (tubeaug.learning.deployment.frames.FramePolicy).

    Args:
        policy: the policy file.
        out: write the camera file here (a policy trained on ideal images has none).
    """
    from tubeaug.errors import require
    from tubeaug.learning.deployment.frames import policy_camera
    from tubeaug.learning.networks.policy import camera_text
    from tubeaug.vision.camera.model import CameraModel, save_camera

    camera = policy_camera(policy)
    size = int(camera["policy_view"]["width"]) if camera is not None else 64
    print(f"{policy}: expects {camera_text(camera, size)}")
    if out is not None:
        require(camera is not None, "out", f"{policy} expects the ideal pinhole: no camera file")
        assert camera is not None
        save_camera(CameraModel.from_mapping(camera["model"]), out)
        print(f"wrote {out}")


@app.command(name="export")
def export_cmd(
    dataset: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="DATASET")],
    format: Annotated[str, _export_formats()],
    out: Path,
    overwrite: bool = False,
    camera: Literal["image", "video"] = "image",
    video_crf: int = 0,
    actions: Literal["normalized", "raw"] = "normalized",
    channels: int = 3,
    reference: Literal["environment_state", "state"] = "environment_state",
    video_pix_fmt: Literal["yuv420p", "yuvj444p"] = "yuv420p",
    valid_fraction: float = 0.1,
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """Export a tubeaug dataset (demonstrations and tube-augmented samples) for other tools.

    Formats: "lerobot" (a LeRobot v3.0 dataset folder), "robomimic" (OUT/dataset.hdf5) and
    any other registered one (tubeaug.export.registry).

    Args:
        dataset: the tubeaug HDF5 dataset file.
        format: a registered export format.
        out: folder to create, with missing parents (must not exist or be empty, unless
            --overwrite).
        overwrite: replace a non-empty OUT.
        camera: lerobot only: "image" (lossless PNG frames in the parquet files) or "video"
            (H.264 MP4).
        video_crf: lerobot video only: 0 lossless, 1..51 lossy.
        actions: "normalized" (the input box U scaled to [-0.95, 0.95], recorded in
            the metadata) or "raw" (commands in their units).
        channels: camera channels: 3 (grey replicated, what ResNet policies and robomimic's
            rgb modality expect) or 1 (smaller; not with --camera video).
        reference: lerobot only: the flattened reference window as
            observation.environment_state, or appended to observation.state ("state").
        video_pix_fmt: lerobot video only: yuv420p (LeRobot's; grey within 1) or yuvj444p
            (full range, exact with --video-crf 0).
        valid_fraction: robomimic only: share held out in mask/valid (demonstrations, or the
            last steps of a single demonstration).
        json_: print one JSON object.
    """
    from tubeaug.export.write import export_dataset

    result = export_dataset(dataset, out, format, overwrite=overwrite, camera=camera,
                            video_crf=video_crf, actions=actions, channels=channels,
                            reference=reference, video_pix_fmt=video_pix_fmt,
                            valid_fraction=valid_fraction)
    _emit(result, json_, f"export {format}")


def _flight_task(vehicle: Path | None, trajectory: str) -> Any:
    from tubeaug.envs.task import build_task, task_config
    from tubeaug.flight.vehicle import load_vehicle, vehicle_task

    cfg = task_config(trajectory)
    if vehicle is not None:
        cfg = vehicle_task(cfg, load_vehicle(vehicle), name=f"--vehicle {vehicle}")
    return build_task(cfg)


@flight.command(name="import")
def flight_import_cmd(
    log: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="LOG")],
    out: Path,
    calibration: Path | None = None,
    camera: str = "downward_wide",
    vehicle: Path | None = None,
    trajectory: str = "lemniscate",
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """Import a flight log (rosbag2 folder or .mcap) as the project's demonstration record:
    OUT/demonstration.h5 (labelled by the expert replayed offline), frames.npz, camera.yaml,
    import.json (rates, frames, offsets).

    Args:
        log: the bag.
        out: the folder to write (replaced whole).
        calibration: a camera file to use instead of the log's camera_info.
        camera: the camera file whose sensor and mounting go with the log's lens (shipped
            name or path).
        vehicle: the vehicle file the expert is designed for (default: the project's vehicle).
        trajectory: the reference the flight followed (lemniscate, circle or a CSV file).
        json_: print the import's report as one JSON object.
    """
    from tubeaug.flight.config import ImportConfig
    from tubeaug.flight.imported import import_flight
    from tubeaug.vision.camera.pinhole import CameraConfig
    from tubeaug.vision.onboard.config import CameraModelConfig

    cfg = ImportConfig(log=str(log), calibration=None if calibration is None
                       else str(calibration))
    base = CameraModelConfig(file=camera).load()
    imported = import_flight(cfg, _flight_task(vehicle, trajectory), base, CameraConfig(), out)
    print(dumps(imported.report, indent=None) if json_ else imported.report.summary())


@flight.command(name="export")
def flight_export_cmd(
    out: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="OUT")],
    domain: Literal["noise", "noise+wind"] = "noise",
    seed: int = 0,
    steps: int | None = None,
    camera: str = "downward_wide",
    world: str = "lamps_and_window",
    vehicle: Path | None = None,
    trajectory: str = "lemniscate",
    encoding: Literal["mono8", "bgr8", "rgb8"] = "mono8",
    camera_hz: float = 30.0,
    odometry_hz: float = 100.0,
    plan: bool = True,
    policy: Path | None = None,
) -> None:
    """Write a simulated flight (the expert's demonstration, or a policy's flight) as a
    rosbag2 MCAP bag OUT (a folder) with the topics `flight import` reads (camera frames,
    camera_info, odometry, plan, commands, wind).

    Args:
        out: the bag folder to create.
        domain: the flight's domain.
        seed: the episode's seed.
        steps: control steps to keep (default: the whole episode).
        camera: the vehicle's camera file (shipped name or path).
        world: the default room's lighting ("lamps_and_window", the main job's; "unlit").
        vehicle: a vehicle file to fly (default: the project's vehicle).
        trajectory: the reference (lemniscate, circle or a CSV file).
        encoding: the image topic's encoding.
        camera_hz: the camera's frame rate [Hz].
        odometry_hz: the odometry's rate [Hz] (a whole multiple of the 10 Hz control rate).
        plan: also write the expert's plan (/tubeaug/plan; not with --policy).
        policy: a visuomotor policy file (.onnx or .pt) to fly instead of the expert, seeing
            the camera's policy view (a replayed flight; no plan).
    """
    from tubeaug.flight.bag import write_log
    from tubeaug.flight.simulate import simulated_log
    from tubeaug.vision.camera.pinhole import CameraConfig
    from tubeaug.vision.onboard.config import CameraModelConfig
    from tubeaug.vision.worlds.world import WorldConfig

    task = _flight_task(vehicle, trajectory)
    model = CameraModelConfig(file=camera).load()
    room = WorldConfig(lighting=None if world == "unlit" else world)
    pilot, view = None, CameraConfig()
    if policy is not None:
        from tubeaug.errors import require
        from tubeaug.learning.deployment.agents import PolicyAgent
        from tubeaug.learning.deployment.frames import policy_camera
        from tubeaug.learning.deployment.inference import OnnxPolicy, TorchPolicy
        from tubeaug.learning.networks.policy import load_policy

        runner = (OnnxPolicy(policy) if policy.suffix == ".onnx"
                  else TorchPolicy(load_policy(policy)))
        pilot = PolicyAgent(runner)
        spec = policy_camera(policy)
        require(spec is not None, "--policy", f"{policy} records no camera: it cannot fly "
                "through the vehicle's camera")
        assert spec is not None
        v = spec["policy_view"]
        view = CameraConfig(float(v["fov_deg"]), int(v["width"]), int(v["height"]))
    log = simulated_log(task, room, model, view, domain, seed, steps, camera_hz,
                        odometry_hz, plan and pilot is None, pilot)
    print(f"wrote {write_log(log, out, encoding=encoding)}")


@flight.command(name="replay")
def flight_replay_cmd(
    log: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="LOG")],
    policy: Path,
    out: Path = Path("runs/flight-replay"),
    vehicle: Path | None = None,
    trajectory: str = "lemniscate",
) -> None:
    """Run a policy (policy.onnx with its camera) on a logged flight's frames and estimates and
    write its commands beside the logged ones and the expert's (OUT/commands.csv, replay.json):
    an offline check before a real flight.

    Args:
        log: the bag.
        policy: the ONNX policy file.
        out: the folder of the commands and the report.
        vehicle: the vehicle file the expert is designed for (default: the project's vehicle).
        trajectory: the reference the flight followed (lemniscate, circle or a CSV file).
    """
    from tubeaug.flight.config import ImportConfig
    from tubeaug.flight.replay import replay_policy

    report = replay_policy(ImportConfig(log=str(log)), _flight_task(vehicle, trajectory),
                           policy, out)
    print(dumps(report, indent=None))


def _experiments_help(kinds: list[Registration]) -> str:
    """The experiment commands (dispatched by :func:`main` from the registry), for ``--help``."""
    import textwrap

    width = max((len(k.name) for k in kinds), default=0) + 4
    lines = ["experiments: tubeaug KIND [--preset NAME | --config FILE] [--json]",
             "             [--any.field VALUE]; tubeaug KIND --help for its fields"]
    for k in kinds:
        lines += textwrap.wrap(k.summary, 80, initial_indent=f"  {k.name:<{width - 2}}",
                               subsequent_indent=" " * width, break_on_hyphens=False)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tubeaug`` command."""
    from tubeaug.experiments.registry import registrations

    argv = list(sys.argv[1:] if argv is None else argv)
    kinds = registrations()
    try:
        if argv and argv[0] in {k.name for k in kinds}:
            config_command(argv[0], argv[1:])
            return 0
        app.cli(prog="tubeaug", args=argv, description=_experiments_help(kinds))
    except ConfigError as err:
        print(f"tubeaug: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tubeaug: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
