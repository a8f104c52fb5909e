"""Glue to the rest of the project: the expert's demonstration as reconstruction input.

This is the one module of the package that flies the expert (``tubeaug.eval``) or knows the
controller's design; the rest takes plain arrays. It flies the expert's demonstration
(``domain``, episode ``seed``), renders the images from the TRUE world at the TRUE states (what
the camera saw), and gives the reconstruction the ESTIMATED camera poses: observer position
x_hat[t, 0:3] and measured roll and pitch o[t, 6:8] (never the true state).

Reconstruction camera: ``width`` x ``height`` (default 320 x 240, 4:3, like the paper's 640 x 480
camera at half size), same mounting as the policy's camera, and by default a 130 deg horizontal
field of view (116 deg vertical). It is wider than the policy's 100 deg on purpose: tube samples
tilt the policy camera by up to ~0.4 rad and shift it by up to ~0.9 m, so their views reach wall
parts that a narrower demonstration camera never photographs, and those parts would be white (no
surface) in the mesh. Measured on the default demonstration (``docs/reconstruction.md``): with the
vertical field of view equal to the policy's 100 deg (115.6 deg horizontal) 8.9 % of the
tube-sample views' pixels are white, with 130 deg 4.6 %; SfM and alignment are as good.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tubeaug.errors import require
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.vision.camera import CameraConfig, camera_poses
from tubeaug.vision.world import WorldConfig


@dataclass(frozen=True)
class DemoConfig:
    """Which demonstration to reconstruct from and how its images are taken.

    Attributes:
        domain: the expert's flight domain (``"noise"``: sensor noise, no wind).
        seed: episode seed.
        steps: control steps of the demonstration used (10 Hz); at most the episode's length.
        every: one image every this many steps.
        width, height: reconstruction image size [px].
        fov_deg: horizontal field of view [deg] (see the module docstring); None: the one whose
            vertical field of view equals the policy camera's horizontal one.
        world: the true world the images are rendered from.
        policy_camera: the policy's camera (footprint and photometric views of the report).
        tube_half_widths: (8,) tube half-widths for the tube-sample views; None: the expert's
            tube (its design's box Z).
        tube_samples: tube-sample views in the report.
    """

    domain: str = "noise"
    seed: int = 0
    steps: int = 300
    every: int = 2
    width: int = 320
    height: int = 240
    fov_deg: float | None = 130.0
    world: WorldConfig = field(default_factory=WorldConfig)
    policy_camera: CameraConfig = field(default_factory=CameraConfig)
    tube_half_widths: tuple[float, ...] | None = None
    tube_samples: int = 600

    def __post_init__(self) -> None:
        require(self.steps >= 2, "demo.steps", "must be at least 2 control steps")
        require(self.every >= 1, "demo.every", "must be at least 1")
        require(self.width >= 16 and self.height >= 16, "demo.width",
                "width and height must be at least 16 px")
        require(self.fov_deg is None or 0 < self.fov_deg < 180, "demo.fov_deg",
                "must lie in (0, 180) degrees or be None")
        require(self.tube_half_widths is None or len(self.tube_half_widths) == 8,
                "demo.tube_half_widths", "must have 8 values or be None")

    def camera(self) -> CameraConfig:
        """The reconstruction camera (the policy camera's mounting, this size and FOV)."""
        pol = self.policy_camera
        fov = self.fov_deg
        if fov is None:
            half = math.tan(math.radians(pol.fov_deg) / 2) * self.width / self.height
            fov = math.degrees(2 * math.atan(half))
        return CameraConfig(fov, self.width, self.height, pol.near, pol.far, pol.T_BC)


@dataclass(frozen=True, eq=False)
class Demonstration:
    """The flown demonstration's arrays (see :func:`fly_demonstration`).

    Attributes:
        x: (T, 8) true states at the imaged steps; x_est: (T, 8) estimated states
            [x_hat position and velocity, measured roll and pitch]; reference: (S, 8) the
            episode's reference at every control step used; times: (T,) [s];
            tube_half_widths: (8,).
    """

    x: np.ndarray
    x_est: np.ndarray
    reference: np.ndarray
    times: np.ndarray
    tube_half_widths: np.ndarray


def _fly(domain: str, seed: int) -> tuple[np.ndarray, ...]:
    """Fly the expert once: x (T+1, 8), o (T+1, 8), x_hat (T, 8), x_des (T+1, 8), dt [s],
    episode steps, tube half-widths (8,).

    Works with the task API (``tubeaug.envs.task``) and with the earlier set-up API
    (``tubeaug.eval.setup``), whichever this code base has.
    """
    try:
        from tubeaug.envs.task import build_task
    except ImportError:
        build_task = None
    if build_task is not None:
        from tubeaug.eval.expert import fly_expert as fly_task

        task = build_task()
        flown = fly_task(task, domain, [seed])[0]
        ep = flown.episode
        return (ep.x, ep.o, np.asarray(flown.record.x_hat), ep.x_des, task.flight.dt,
                task.episode_steps, task.design.tube.z.upper.copy())
    from tubeaug.control.design import design_expert
    from tubeaug.eval.expert_run import fly_expert
    from tubeaug.eval.setup import default_setup

    setup = default_setup()
    ep = fly_expert(setup, domain, [seed])[0]
    return (ep.x, ep.o, np.asarray(ep.expert.x_hat), ep.x_des, setup.flight.dt,
            setup.flight.episode_steps, design_expert(setup.expert).tube.z.upper.copy())


def fly_demonstration(cfg: DemoConfig) -> Demonstration:
    """Fly the expert once and pick the imaged steps."""
    x, o, x_hat, x_des, dt, episode_steps, tube = _fly(cfg.domain, cfg.seed)
    require(cfg.steps <= episode_steps, "demo.steps",
            f"must be at most the episode's {episode_steps} steps")
    steps = np.arange(0, cfg.steps, cfg.every)
    x_est = np.concatenate([x_hat[steps, 0:6], o[steps, 6:8]], axis=1)
    half = (np.asarray(cfg.tube_half_widths, float) if cfg.tube_half_widths is not None
            else tube)
    return Demonstration(x=x[steps], x_est=x_est, reference=x_des[:cfg.steps],
                         times=steps * dt, tube_half_widths=half)


def demonstration_images(cfg: DemoConfig | None = None
                         ) -> tuple[FlightImages, EvaluationInputs]:
    """The default reconstruction input (images at true states, estimated poses) and the
    report's evaluation inputs (the episode's reference, the expert's tube, the true world)."""
    from tubeaug.vision.loader import build_world
    from tubeaug.vision.renderer import Renderer

    cfg = cfg if cfg is not None else DemoConfig()
    demo = fly_demonstration(cfg)
    cam = cfg.camera()
    world = build_world(cfg.world)
    with Renderer(world, cam, max_batch=64) as r:
        images = r.render_states(demo.x)
    flight = FlightImages(images=images, intrinsics=cam.intrinsics,
                          poses_estimated=camera_poses(demo.x_est, cam),
                          poses_true=camera_poses(demo.x, cam), timestamps=demo.times)
    evaluation = EvaluationInputs(reference=demo.reference,
                                  tube_half_widths=demo.tube_half_widths,
                                  policy_camera=cfg.policy_camera, true_world=world,
                                  tube_samples=cfg.tube_samples, seed=cfg.seed)
    return flight, evaluation
