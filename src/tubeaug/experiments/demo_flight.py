"""The reconstruction's input from a flight: the expert's demonstration, imaged.

A workflow step above the library: it flies the expert's demonstration of the task (``domain``,
episode ``seed``; :mod:`tubeaug.eval`) — or takes one stored in a dataset
(:mod:`tubeaug.learning.data.store`) — renders the images from the TRUE world at the TRUE states
(what the camera saw), and gives :func:`tubeaug.reconstruction.pipeline.reconstruct`, which takes
plain arrays, the ESTIMATED camera poses: observer position x_hat[t, 0:3] and measured roll and
pitch o[t, 6:8] (never the true state).

Reconstruction camera (:class:`tubeaug.reconstruction.config.Imaging`): ``width`` x ``height``
(default 320 x 240, 4:3, like the paper's 640 x 480 camera at half size), same mounting as the
policy's camera, and by default a 130 deg horizontal field of view (116 deg vertical). It is wider
than the policy's 100 deg on purpose: tube samples tilt and shift the policy camera, so their
views reach wall parts that a narrower demonstration camera never photographs, and those parts
would be white (no surface) in the mesh; ``docs/reconstruction.md`` has the measured comparison.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import require
from tubeaug.eval.expert import fly_expert
from tubeaug.flight.imported import ImportedFlight
from tubeaug.learning.data.store import read_demonstrations
from tubeaug.reconstruction.config import Imaging, ReconstructionSetup
from tubeaug.reconstruction.pipeline import reconstruct
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.report import ReconstructionReport
from tubeaug.vision.camera.formation import RealCamera
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.camera.rectify import Undistortion
from tubeaug.vision.onboard.camera import CameraSession
from tubeaug.vision.onboard.config import CameraModelConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.coverage import require_flight_area_coverage
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import World, WorldConfig


@dataclass(frozen=True)
class DemoConfig:
    """Which demonstration to reconstruct from and how its images are taken.

    Attributes:
        task: the task whose expert flies the demonstration (reference, environment).
        domain: the expert's flight domain (``"noise"``: sensor noise, no wind; the source
            domain of the main job's demonstrations).
        seed: episode seed (0: the main job's demonstration, collection seed of method seed 0).
        steps: control steps of the demonstration used (10 Hz); at most the episode's length
            (None: all of them).
        world: the true world the images are rendered from.
        policy_camera: the policy's camera (footprint and photometric views of the report).
        imaging: the reconstruction camera and the report's tube views.
        camera_model: the vehicle's camera. A real camera (a file) takes the reconstruction's
            images itself: its frames at the imaged steps (every ``imaging.every`` steps, its
            auto-exposure and noise running as in flight), flat-fielded, brought to one
            exposure by their exposure metadata and undistorted with OpenCV
            (:class:`~tubeaug.vision.camera.rectify.Undistortion`); ``imaging``'s width,
            height and field of view are then unused. The ideal camera (no file) keeps
            the separate ideal reconstruction camera of ``imaging`` (earlier results).
    """

    task: TaskConfig = field(default_factory=TaskConfig)
    domain: str = "noise"
    seed: int = 0
    steps: int | None = None
    world: WorldConfig = field(default_factory=WorldConfig)
    policy_camera: CameraConfig = field(default_factory=CameraConfig)
    imaging: Imaging = field(default_factory=Imaging)
    camera_model: CameraModelConfig = field(default_factory=CameraModelConfig)

    def __post_init__(self) -> None:
        require(self.steps is None or self.steps >= 2, "demo.steps",
                "must be at least 2 control steps")

    def camera(self) -> CameraConfig:
        """The reconstruction camera (the policy camera's mounting, this size and FOV)."""
        pol, im = self.policy_camera, self.imaging
        fov = im.fov_deg
        if fov is None:
            half = math.tan(math.radians(pol.fov_deg) / 2) * im.width / im.height
            fov = math.degrees(2 * math.atan(half))
        return CameraConfig(fov, im.width, im.height, pol.near, pol.far, pol.T_BC)


@dataclass(frozen=True, eq=False)
class DemoStates:
    """A demonstration's states at the steps its camera imaged (see :func:`fly_demonstration`;
    not :class:`tubeaug.learning.data.records.Demonstration`, the stored training record).

    Attributes:
        x: (T, 8) true states at the imaged steps (world frame [p m, v m/s, roll, pitch rad]),
            from which the images are rendered.
        x_est: (T, 8) estimated states at the same steps [x_hat position and velocity,
            measured roll and pitch], from which the reconstruction's poses are made.
        reference: (S, 8) the episode's reference at every control step used.
        times: (T,) capture times [s].
        tube_half_widths: (8,) half-widths of the tube box of the report's tube views
            [m, m/s, rad].
    """

    x: np.ndarray
    x_est: np.ndarray
    reference: np.ndarray
    times: np.ndarray
    tube_half_widths: np.ndarray


def _tube(cfg: DemoConfig) -> np.ndarray:
    """The tube half-widths (8,) of the report's tube views."""
    given = cfg.imaging.tube_half_widths
    if given is not None:
        return np.asarray(given, float)
    return build_task(cfg.task).design.tube.z.upper.copy()


def fly_demonstration(cfg: DemoConfig) -> DemoStates:
    """Fly the expert once on ``cfg.task`` and pick the imaged steps."""
    task = build_task(cfg.task)
    flown = fly_expert(task, cfg.domain, [cfg.seed])[0]
    ep, x_hat = flown.episode, np.asarray(flown.record.x_hat)
    steps_used = ep.n_steps if cfg.steps is None else cfg.steps
    require(steps_used <= ep.n_steps, "demo.steps",
            f"must be at most the episode's {ep.n_steps} steps")
    steps = np.arange(0, steps_used, cfg.imaging.every)
    x_est = np.concatenate([x_hat[steps, 0:6], ep.o[steps, 6:8]], axis=1)
    half = _tube(cfg)
    return DemoStates(x=ep.x[steps], x_est=x_est, reference=ep.x_des[:steps_used],
                         times=steps * task.flight.dt, tube_half_widths=half)


def stored_demonstration(path: str, index: int, cfg: DemoConfig) -> DemoStates:
    """Demonstration ``index`` of the dataset file ``path``: its true states (to render what the
    camera saw at the reconstruction resolution), its estimated states (the observer's x_hat
    and the measured tilt of ``other``) and its reference."""
    demos = read_demonstrations(path)
    require(0 <= index < len(demos), "demonstration",
            f"{path} holds {len(demos)} demonstration(s); index {index} does not exist")
    d = demos[index]
    n = len(d) if cfg.steps is None else min(cfg.steps, len(d))
    steps = np.arange(0, n, cfg.imaging.every)
    x_est = np.concatenate([d.x_hat[steps, 0:6], d.other[steps, 3:5]], axis=1)
    half = _tube(cfg)
    return DemoStates(x=d.x[steps], x_est=x_est, reference=d.reference[:n, 0],
                         times=steps * build_task(cfg.task).flight.dt, tube_half_widths=half)


def demonstration_images(cfg: DemoConfig | None = None, demo: DemoStates | None = None
                         ) -> tuple[FlightImages, EvaluationInputs]:
    """The reconstruction input (images at true states, estimated poses) and the report's
    evaluation inputs (the episode's reference, the expert's tube, the true world) of ``demo``
    (default: the expert's demonstration flown by :func:`fly_demonstration`)."""
    cfg = cfg if cfg is not None else DemoConfig()
    world = build_world(cfg.world)
    if not cfg.world.is_default:  # a misplaced mesh: refused before the flight and the SfM
        require_flight_area_coverage(world)
    demo = demo if demo is not None else fly_demonstration(cfg)
    if cfg.camera_model.ideal:
        cam = cfg.camera()
        with Renderer(world, cam, max_batch=64) as r:
            images = r.render_states(demo.x)
        intrinsics = cam.intrinsics
    else:
        images, intrinsics, cam = _onboard_frames(cfg, world, demo)
    flight = FlightImages(images=images, intrinsics=intrinsics,
                          poses_estimated=camera_poses(demo.x_est, cam),
                          poses_true=camera_poses(demo.x, cam), timestamps=demo.times)
    evaluation = EvaluationInputs(reference=demo.reference,
                                  tube_half_widths=demo.tube_half_widths,
                                  policy_camera=cfg.policy_camera, true_world=world,
                                  tube_samples=cfg.imaging.tube_samples, seed=cfg.seed)
    return flight, evaluation


def _onboard_frames(cfg: DemoConfig, world: World, demo: DemoStates
                    ) -> tuple[np.ndarray, np.ndarray, CameraConfig]:
    """The vehicle camera's own frames of the demonstration, undistorted: images (T, H, W),
    their pinhole intrinsics and a camera of the vehicle's mounting for the poses."""
    model = cfg.camera_model.load()
    period = build_task(cfg.task).flight.dt * cfg.imaging.every
    with CameraSession(world, cfg.camera_model, cfg.policy_camera, period) as session:
        assert session.onboard is not None
        raw, exposure = session.onboard.film(demo.x, cfg.seed)
        real = session.onboard.real
    undistort = Undistortion(model.lens, real.gain_map, real.lut)
    images = undistort(raw, exposure)
    k = undistort.K
    fov = math.degrees(2 * math.atan(0.5 * model.lens.width / k[0, 0]))
    mount = CameraConfig(fov, model.lens.width, model.lens.height, model.near, model.far,
                         model.T_BC)
    return images, k, mount


def flight_log_images(flight: ImportedFlight, cfg: DemoConfig
                      ) -> tuple[FlightImages, EvaluationInputs]:
    """The reconstruction input of an imported flight log: its own raw frames at every
    ``imaging.every``-th control step, flat-fielded with the camera's calibrated vignetting and
    undistorted (no exposure compensation: a bag carries no exposure metadata), posed by the
    expert's replayed estimate x_hat of the step moved along its velocity to the frame's stamp
    with the logged tilt at that stamp (as the simulated demonstration's poses: observer
    position, measured tilt); no true poses (a real flight has none). The report's evaluation
    inputs are the task's reference, tube and ``cfg.world``."""
    model = flight.camera
    real = RealCamera(model)
    undistort = Undistortion(model.lens, real.gain_map, real.lut)
    steps = np.arange(0, len(flight.frames), cfg.imaging.every)
    d = flight.demonstration
    dt_frame = flight.frame_times_s[steps] - steps * build_task(cfg.task).flight.dt
    x_est = np.concatenate([d.x_hat[steps, 0:3] + d.x_hat[steps, 3:6] * dt_frame[:, None],
                            d.x_hat[steps, 3:6], flight.x_frame[steps, 6:8]], axis=1)
    k = undistort.K
    fov = math.degrees(2 * math.atan(0.5 * model.lens.width / k[0, 0]))
    mount = CameraConfig(fov, model.lens.width, model.lens.height, model.near, model.far,
                         model.T_BC)
    images = FlightImages(images=undistort(flight.frames[steps]), intrinsics=k,
                          poses_estimated=camera_poses(x_est, mount),
                          timestamps=flight.frame_times_s[steps])
    evaluation = EvaluationInputs(reference=d.reference[:, 0], tube_half_widths=_tube(cfg),
                                  policy_camera=cfg.policy_camera,
                                  true_world=build_world(cfg.world),
                                  tube_samples=cfg.imaging.tube_samples, seed=cfg.seed)
    return images, evaluation


def reconstruct_demonstration(setup: ReconstructionSetup, demo: DemoConfig, out_dir: Path,
                              dataset: Path | None = None, index: int = 0,
                              flight: ImportedFlight | None = None) -> ReconstructionReport:
    """Reconstruct the room from a demonstration's images into ``out_dir`` (resumable).

    Args:
        setup: imaging and stage settings (``setup.imaging`` replaces ``demo.imaging``).
        demo: the task, domain, seed, true world and policy camera of the demonstration.
        out_dir: the reconstruction's folder (mesh, report, contact sheet).
        dataset: take demonstration ``index`` of this dataset file instead of flying the
            expert (its stored true states are re-rendered at the reconstruction resolution).
        index: which demonstration of ``dataset``.
        flight: reconstruct from this imported flight log's own frames instead
            (:func:`flight_log_images`).
    """
    cfg = dataclasses.replace(demo, imaging=setup.imaging)
    if flight is not None:
        images, evaluation = flight_log_images(flight, cfg)
    else:
        stored = stored_demonstration(str(dataset), index, cfg) if dataset is not None else None
        images, evaluation = demonstration_images(cfg, stored)
    return reconstruct(images, setup.settings, out_dir, evaluation)
