"""The ``tubeaug`` command: one entry point, one subcommand per job.

Every option is typed and documented (``tubeaug <command> --help``). Invalid input is reported as
one line naming the field and the reason, with a non-zero exit status and no traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Literal

import tyro
from tyro.extras import SubcommandApp

from tubeaug.errors import ConfigError

app = SubcommandApp()
bench = SubcommandApp()
app.command(bench, name="bench")

Domain = Literal["noise", "noise+wind"]


def _emit(result: dict, as_json: bool, title: str) -> None:
    """Print a flat result dict as one JSON object or as an aligned table."""
    if as_json:
        print(json.dumps(result, sort_keys=True))
        return
    print(title)
    width = max(len(k) for k in result) if result else 0
    for k, v in result.items():
        shown = f"{v:.6g}" if isinstance(v, float) else str(v)
        print(f"  {k:<{width}}  {shown}")


@app.command(name="expert")
def expert_cmd(
    domain: Domain = "noise",
    episodes: int = 20,
    seed: int = 0,
    out: Path | None = None,
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """Fly the output-feedback RTMPC expert along the figure-eight and report its metrics.

    Args:
        domain: deployment domain: sensing noise only, or noise and wind gusts.
        episodes: number of seeded episodes (episode i uses seed + i).
        seed: seed of the first episode.
        out: folder for the plot of one episode (top view + velocity); none written if omitted.
        json_: print one JSON object instead of a table.
    """
    from tubeaug.eval.expert_run import run_expert_episodes

    result = run_expert_episodes(domain=domain, episodes=episodes, seed=seed, out=out,
                                 progress=not json_)
    _emit(result, json_, f"expert, domain {domain}, {episodes} episodes")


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
                 workers: int = 2) -> None:
    """Renderer throughput (64x64, 128x128; single, batched, pooled) against pybullet's camera.

    Args:
        json_: print one JSON object.
        workers: renderer processes of the pooled measurement.
    """
    from tubeaug.bench import render as brender

    _emit(brender.run(workers=workers), json_, "bench render")


@bench.command(name="policy")
def bench_policy(json_: Annotated[bool, tyro.conf.arg(name="json")] = False) -> None:
    """Batch-1 latency of the policy (torch, ONNX Runtime) and of the expert (Table III);
    training and augmentation samples/s.

    Args:
        json_: print one JSON object.
    """
    from tubeaug.bench import policy as bpolicy

    _emit(bpolicy.run(), json_, "bench policy")


@app.command(name="render")
def render_cmd(
    out: Path,
    world: str = "default",
    state: tuple[float, float, float, float, float, float, float, float] = (
        0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0),
    along_reference: bool = False,
    views: int = 24,
    size: int = 64,
    scale: float = 1.0,
) -> None:
    """Render what the onboard camera sees: one view, or a contact sheet along the figure-eight.

    Args:
        out: PNG file to write.
        world: "default" (the procedural room) or a mesh file (OBJ+MTL, PLY, GLB/GLTF).
        state: linear state x, y, z [m], vx, vy, vz [m/s], roll, pitch [rad] (world frame).
        along_reference: write a contact sheet of views along the reference instead.
        views: number of views of the contact sheet.
        size: image side [px].
        scale: scale of a mesh file's coordinates [m per unit].
    """
    from tubeaug.vision.camera import CameraConfig
    from tubeaug.vision.sheets import along_reference_sheet, render_single
    from tubeaug.vision.world import WorldConfig

    wcfg = WorldConfig(source=world, scale=scale)
    cam = CameraConfig(width=size, height=size)
    if along_reference:
        path = along_reference_sheet(out, wcfg, n=views, camera=cam)
    else:
        render_single(wcfg, state, camera=cam, out=out)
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


@app.command(name="learn")
def learn_cmd() -> None:
    """The main job: one demonstration, tube-guided augmentation, training, evaluation against
    the expert in both domains. Options: --preset {quick,paper}, --json, and any config field
    (see `tubeaug learn --help`)."""
    learn_cli([])  # pragma: no cover - `main` dispatches `learn` before tyro sees it


def learn_cli(argv: list[str]) -> None:
    """``tubeaug learn [--preset NAME] [--json] [any config field ...]``.

    The preset (YAML shipped in ``tubeaug/configs``) gives the defaults; every field of
    :class:`tubeaug.learning.job.LearnConfig` can then be overridden, e.g.
    ``--run.train.epochs 5`` or ``--methods vsa-50+bc bc``.
    """
    from tubeaug.configs import load_preset, preset_names
    from tubeaug.learning.job import LearnConfig, run_learn

    args = list(argv)
    preset, as_json = "quick", False
    if "--preset" in args:
        i = args.index("--preset")
        if i + 1 >= len(args):
            raise ConfigError("--preset", f"needs a name: {', '.join(preset_names('learn'))}")
        preset = args[i + 1]
        del args[i:i + 2]
    if "--json" in args:
        as_json = True
        args.remove("--json")
    base = load_preset(LearnConfig, "learn", preset)
    cfg = tyro.cli(LearnConfig, default=base, args=args, prog="tubeaug learn",
                   description=f"Main job (preset {preset!r}; presets: "
                               f"{', '.join(preset_names('learn'))}; add --preset NAME, --json)."
                               " " + (learn_cli.__doc__ or "").split("\n")[0])
    result = run_learn(cfg, progress=not as_json)
    if as_json:
        print(json.dumps(result, sort_keys=True, default=float))


@app.command(name="sweep")
def sweep_cmd(
    preset: str | None = None,
    config: Path | None = None,
    methods: tuple[str, ...] | None = None,
    seeds: tuple[int, ...] | None = None,
    out: Path | None = None,
    backend: Literal["local", "ray"] | None = None,
    ray_address: str | None = None,
    workers: int | None = None,
    cpus_per_task: float | None = None,
    gpus_per_task: float | None = None,
    device: Literal["cpu", "cuda"] | None = None,
) -> None:
    """The paper's evaluation protocol over methods and seeds; rerun the same command to resume.

    Args:
        preset: "quick" (the default; about an hour on 2 cores) or "paper" (the full
            protocol).
        config: a YAML file with a preset's fields (SweepConfig), instead of --preset.
        methods: methods to run instead of the preset's, e.g. bc dagger vsa-100+dagger.
        seeds: method seeds instead of the preset's, e.g. 0 1 2.
        out: results folder (none: the preset's, runs/sweep-<preset>).
        backend: "local" (process pool) or "ray" (Ray tasks).
        ray_address: an existing Ray cluster (host:port, ray://host:port, auto); none: a local Ray.
        workers: jobs at once (local pool) or CPUs of the local Ray (none: the preset's).
        cpus_per_task: CPUs each Ray task reserves.
        gpus_per_task: GPUs each Ray task reserves (e.g. 0.25 to put four jobs on one GPU).
        device: train on "cpu" or "cuda".
    """
    from tubeaug.eval.sweep import load_sweep_config, run_sweep

    cfg = load_sweep_config(preset, config, methods=methods, seeds=seeds, out=out,
                            backend=backend, ray_address=ray_address, workers=workers,
                            cpus_per_task=cpus_per_task, gpus_per_task=gpus_per_task,
                            device=device)
    run_sweep(cfg)


@app.command(name="report")
def report_cmd(results_dir: tyro.conf.Positional[Path]) -> None:
    """Tables I-III and Figures 4-6 (Markdown, CSV, PNG, SVG) of a sweep's results folder.

    Args:
        results_dir: the folder a `tubeaug sweep` wrote (it holds sweep.json).
    """
    from tubeaug.eval.report import make_report

    print(f"wrote {make_report(results_dir)}")


@app.command(name="export")
def export_cmd(
    dataset: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="DATASET")],
    format: Literal["lerobot", "robomimic"],
    out: Path,
    overwrite: bool = False,
    camera: Literal["image", "video"] = "image",
    video_crf: int = 0,
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """Export a tubeaug dataset (demonstrations and tube-augmented samples) for other tools.

    Formats: "lerobot" (a LeRobot v3.0 dataset folder) or "robomimic" (OUT/dataset.hdf5).

    Args:
        dataset: the tubeaug HDF5 dataset file.
        format: "lerobot" or "robomimic".
        out: folder to create (must not exist or be empty, unless --overwrite).
        overwrite: replace a non-empty OUT.
        camera: lerobot only: "image" (lossless PNG frames in the parquet files) or "video"
            (H.264 MP4).
        video_crf: lerobot video only: 0 lossless, 1..51 lossy.
        json_: print one JSON object.
    """
    from tubeaug.export import export_dataset

    result = export_dataset(dataset, out, format, overwrite=overwrite, camera=camera,
                            video_crf=video_crf)
    _emit(result, json_, f"export {format}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tubeaug`` command."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "learn":
            learn_cli(argv[1:])
            return 0
        app.cli(prog="tubeaug", args=argv)
    except ConfigError as err:
        print(f"tubeaug: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tubeaug: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
