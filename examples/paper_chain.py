"""The paper's chain, from library calls only (Tagliabue & How, IROS 2022).

One expert demonstration is flown in the true room with its camera images, the room is
reconstructed from that demonstration's images and estimated poses, the demonstration is
tube-augmented (VSA: extra states sampled in the tube of the robust tube MPC, labelled by its
ancillary controller, seen through images rendered from the reconstruction), a visuomotor
policy is trained on the stored dataset, exported to ONNX and flown against the expert in the
true room, in both deployment domains. ``tubeaug learn`` runs this chain (with plain BC beside
it, resuming, plots and a report); this script shows the library calls it is made of.

Run::

    python examples/paper_chain.py --out runs/paper_chain --epochs 16 --samples 100

Writes into ``--out``: ``reconstruction/`` (the textured mesh and its report), ``data.h5`` (the
demonstration and its tube samples), ``train/policy.pt``, ``policy.onnx`` and
``results.json`` (the success rates per domain).
"""

from __future__ import annotations

import argparse
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import torch

from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.eval.evaluate import ExpertBaseline, evaluate_policy
from tubeaug.io import to_jsonable, write_json
from tubeaug.learning.data.store import DatasetWriter
from tubeaug.learning.deployment.agents import PolicyAgent
from tubeaug.learning.deployment.inference import OnnxPolicy, export_onnx
from tubeaug.learning.imitation.augment import AugmentConfig, TubeLaw, iter_tube_samples
from tubeaug.learning.imitation.collect import collect
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy
from tubeaug.learning.training.jitter import PhotometricJitter
from tubeaug.learning.training.trainer import TrainConfig, train
from tubeaug.reconstruction.config import Imaging, ReconstructionConfig
from tubeaug.reconstruction.pipeline import reconstruct
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS, Domain
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import WorldConfig


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("runs/paper_chain"), help="output folder")
    p.add_argument("--epochs", type=int, default=4, help="training epochs (paper: 50)")
    p.add_argument("--samples", type=int, default=10,
                   help="S, tube samples per demonstration step (paper: 50, 100, 200)")
    p.add_argument("--episodes", type=int, default=4,
                   help="evaluation episodes per deployment domain (paper: 20)")
    p.add_argument("--seed", type=int, default=0, help="demonstration, sampling and training")
    args = p.parse_args(argv)
    for name in ("epochs", "samples", "episodes"):
        if getattr(args, name) < 1:
            p.error(f"--{name} must be at least 1")
    return args


def stage(text: str) -> None:
    print(f"\n== {text}", flush=True)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    # 1. The task (Sec. III, IV-A): the 3.5 m/s figure-eight, the multirotor's flight
    # configuration and the expert's design: the Luenberger observer, the LQR ancillary
    # controller K, the tube Z that bounds the error between the true and the nominal state
    # under sensing noise and wind (the set W), and the tightened constraints of the MPC.
    stage("task: reference, plant, expert design (observer, LQR K, tube Z)")
    task = build_task(TaskConfig())
    print(f"  {len(task.windows) - 1} control steps of {task.flight.dt} s, horizon "
          f"{task.horizon}; tube half-widths {np.round(task.design.tube.z.upper, 3).tolist()}")
    camera = CameraConfig()  # the policy's onboard camera
    true_room = build_world(WorldConfig())  # the procedural room: the deployment world

    with ExitStack() as stack:
        room = stack.enter_context(Renderer(true_room, camera))

        # 2. ONE demonstration (Sec. IV-B): the output-feedback RTMPC flies the reference in
        # the source domain (sensing noise, no wind); every step records the measurements, the
        # camera image, the observer's estimate x_hat, the command u and the MPC's nominal
        # plan (x_bar*_0, u_bar*_0), the centre of the tube the augmentation samples.
        stage("demonstration: the expert flies once in the true room (noise domain)")
        demos, episodes = collect(task, Domain.NOISE, [args.seed], render=room.render_states)
        demo = demos[0]
        print(f"  {len(demo)} steps, success {episodes[0].success}, images "
              f"{demo.image.shape if demo.image is not None else None}")

        # 3. Reconstruction: a textured mesh of the room from the demonstration's own images
        # (a wider, larger camera on the same flight) and its ESTIMATED poses: observer
        # position and velocity, measured roll and pitch, never the true state.
        stage("reconstruction: SfM on the estimated poses, stereo, TSDF, textured mesh")
        imaging = Imaging()
        recon_camera = CameraConfig(imaging.fov_deg or camera.fov_deg, imaging.width,
                                    imaging.height, camera.near, camera.far, camera.T_BC)
        steps = np.arange(0, len(demo), imaging.every)
        x_est = np.concatenate([demo.x_hat[steps, 0:6], demo.other[steps, 3:5]], axis=1)
        with Renderer(true_room, recon_camera, max_batch=64) as wide:
            images = wide.render_states(demo.x[steps])  # what the camera saw, at true states
        flight = FlightImages(images=images, intrinsics=recon_camera.intrinsics,
                              poses_estimated=camera_poses(x_est, recon_camera),
                              poses_true=camera_poses(demo.x[steps], recon_camera),
                              timestamps=steps * task.flight.dt)
        checks = EvaluationInputs(reference=demo.reference[:, 0],
                                  tube_half_widths=task.design.tube.z.upper.copy(),
                                  policy_camera=camera, true_world=true_room,
                                  tube_samples=imaging.tube_samples, seed=args.seed)
        report = reconstruct(flight, ReconstructionConfig(progress=False),
                             out / "reconstruction", checks)
        accuracy = report.accuracy_median_m
        print(f"  {report.images} images, {report.registered_fraction:.2f} registered, "
              f"coverage {report.coverage:.3f}, {report.triangles} triangles, surface within "
              f"{float('nan') if accuracy is None else accuracy:.3f} m of the true room "
              f"(median), {report.total_seconds:.0f} s -> {report.mesh}")

        # 4. Tube-guided augmentation, VSA-S (Sec. IV-C): per demonstration step t, S states
        # x+ ~ U(x_bar*_t + 1.5 Z), labelled u+ = clip(u_bar*_t + K (x+ - x_bar*_t), U); the
        # image of each x+ is rendered from the RECONSTRUCTION, and the pixels where it has no
        # surface (what no demonstration frame saw) are filled with random texture.
        stage(f"augmentation: VSA-{args.samples}, images rendered from the reconstruction")
        recon = stack.enter_context(Renderer(WorldConfig(source=report.mesh), camera))
        law = TubeLaw.of_design(task.design)
        aug = AugmentConfig(samples_per_step=args.samples, seed=args.seed, fill_unseen=True,
                            tube_scale=1.5)
        data = out / "data.h5"
        config = {"method": f"vsa-{args.samples}", "seed": args.seed,
                  "trajectory": to_jsonable(task.config.trajectory),
                  "samples_per_step": args.samples, "tube_z": task.design.tube.z.upper,
                  "tube_scale": aug.tube_scale}
        n_samples = 0
        with DatasetWriter(data, config=config, seeds=[args.seed]) as writer:
            group = writer.add_demonstration(demo)
            for block in iter_tube_samples(demo, law, aug, recon.render_states):
                writer.add_samples(block, demo=group)
                n_samples += len(block)
        print(f"  {data}: {len(demo)} demonstration steps + {n_samples} tube samples")

        # 5. Training (Sec. IV-D): the CNN maps the image, o_other (velocity, tilt) and the
        # reference window to the command, with the state as an auxiliary output; random
        # camera gains, gamma, blur and noise on the images (photometric jitter).
        stage(f"training: visuomotor policy, {args.epochs} epochs")
        torch.manual_seed(args.seed)
        policy = VisuomotorPolicy(PolicyConfig(
            u_lower=task.plant.input_lower, u_upper=task.plant.input_upper,
            window=task.horizon + 1))
        result = train(policy, data, TrainConfig(
            epochs=args.epochs, lr=1e-3, lr_schedule="cosine", batch_size=32, seed=args.seed,
            precision="fp32", photometric=PhotometricJitter(p=0.8), progress=False,
            tensorboard=False), out / "train")
        last = result.history[-1]
        print(f"  {len(result.history)} epochs, last train loss {last.train_loss:.4g}, "
              f"val loss {last.val_loss:.4g} -> {result.policy_path}")

        # 6. Deployment: the policy as an ONNX graph (normalisation folded into the weights),
        # run by ONNX Runtime at batch 1, as onboard.
        stage("export: ONNX")
        onnx = export_onnx(result.policy, out / "policy.onnx")
        runner = OnnxPolicy(onnx)
        print(f"  {onnx} ({onnx.stat().st_size} bytes, inputs {list(runner.input_keys)})")

        # 7. Evaluation (Sec. V): policy and expert on the same seeded episodes in the TRUE
        # room, in the source domain (noise) and under wind gusts (noise+wind); success is
        # no state-constraint violation at any physics step.
        stage(f"evaluation: {args.episodes} episodes per domain, policy vs expert")
        baseline = ExpertBaseline(task, args.episodes)
        evaluation = evaluate_policy(task, lambda: PolicyAgent(OnnxPolicy(onnx)), baseline,
                                     room.render_states)

    rates = {str(d): {"policy": evaluation.metrics[d].policy.success_rate,
                      "expert": evaluation.metrics[d].expert.success_rate,
                      "expert_gap_percent": evaluation.metrics[d].expert_gap}
             for d in DEPLOYMENT_DOMAINS}
    write_json(out / "results.json", {"samples_per_step": args.samples,
                                      "epochs": args.epochs, "episodes": args.episodes,
                                      "demonstration_steps": len(demo), "tube_samples": n_samples,
                                      "success": rates, "evaluation": evaluation.metrics})
    stage(f"success rates ({time.perf_counter() - t0:.0f} s)")
    for domain, r in rates.items():
        print(f"  {domain:<11} policy {r['policy']:.2f}  expert {r['expert']:.2f}  "
              f"expert gap {r['expert_gap_percent']:.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
