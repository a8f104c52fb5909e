"""``tubeaug envelope``: the robustness envelope. Success rate and expert gap of the expert and of
trained policies against the size of one perturbation of the deployment plant at a time, one job
definition on the job grid (:mod:`tubeaug.runner.grid`).

A job is one (method, family, level), id ``<family>/<level>/<method>``: the method (the expert,
or a policy file trained elsewhere and only flown here) flies ``eval_episodes`` seeded episodes
(the first seeds of ``seed_block``, the validation block unless told, which every method
shares) in the deployment domain of the family, on a plant
perturbed by the level; the expert flies the same seeds on the same plant for the expert gap
(:func:`tubeaug.eval.evaluate.evaluate_policy`). Its record is ``record.json``
(:class:`EnvelopeRecord`) in the job's folder; the protocol is ``envelope.json``.

The expert's design (its linear model, tau, W, V, the tightened constraints) is the nominal
task's, always: only the simulated plant and its environment change. A family maps a level to
dotted overrides of the task's flight config (:func:`level_overrides`), laid over it by
:func:`tubeaug.configs.apply_overrides` as a study condition's are. Families (a level L):

- ``wind`` (noise+wind): every gust has magnitude exactly L m g (nominal re-draw period);
  L = 0: no wind force. W's bound is 0.25 m g.
- ``wind_period`` (noise+wind): the gust is re-drawn every L s, magnitude as in training.
- ``mass``: the vehicle weighs (1 + L) times the model's mass while its thrust map stays
  calibrated for the model's mass (thrust [N] = m_model (g + thrust_cmd) / cos(roll)
  cos(pitch), within the motors' limits in N, which do not change); drag and wind act on the
  true mass. A payload the low-level controller does not know about.
- ``drag``: both drag coefficients times L.
- ``attitude_tau``: the attitude loop's natural frequency (roll and pitch) divided by 1 + L,
  which makes its tilt time constant (1 + L) times the nominal one (the loop's response is
  time-scaled; the 100 Hz sampling makes it approximate).
- ``noise``: every sensing-noise sigma times L (V, the expert's sensing set, stays nominal).
- ``light_<name>`` (noise+wind), one per deployment lighting family of
  :data:`tubeaug.vision.worlds.lights.FAMILIES` (``light_dimmed``, ``light_lamp_off``,
  ``light_lamp_added``, ``light_sun_moved``, ``light_shadow_over``): the plant is nominal and
  the policy flies in ``world`` under the family's lighting at level L in {1, 2} over the
  world's own (:func:`deployment_world`). They need a lit world: on an unlit one (``world.
  lighting`` None) they are refused naming ``families``.
- ``camera_<name>`` (noise+wind), one per camera-setting family of
  :data:`tubeaug.vision.camera.families.CAMERA_FAMILIES` (``camera_exposure_up``,
  ``camera_exposure_down``, ``camera_vignetting``, ``camera_defocus``, ``camera_latency``,
  ``camera_mounting``, ``camera_compression``): the plant is nominal and the policy flies
  through the camera its file was trained through (``PolicyNet.camera``) changed by the family
  at level L in {1, 2} (:func:`deployment_camera`), its runner still undistorting with the
  calibrated lens. Every policy file must carry a camera: one trained on ideal pinhole images is
  refused naming ``families``. Any policy with a camera flies through it in every family.

The model-mismatch families (mass, drag, attitude_tau, noise) fly in ``mismatch_domain``
(default "noise": sensing noise, no wind). Levels the model cannot fly (a non-positive mass, a
hover the thrust limits cannot reach, drag <= 0, a noise scale < 0, a gust the thrust limits
cannot balance, a period that is not a positive multiple of the control period, a lighting
level other than 1 and 2 or one the world's lighting lacks the lights for) are refused
with a :class:`~tubeaug.errors.ConfigError` naming the field before any work; a level the
expert flies but fails is a result (its outcome counts), not an error.

Resume: rerunning the same command skips jobs with a record. The protocol may gain policies and
levels; a policy file whose content changed (its SHA-256 is in the protocol) is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.agent import Agent, Observation
from tubeaug.configs import apply_overrides
from tubeaug.envs.task import Task, TaskConfig, build_task
from tubeaug.errors import ConfigError, require
from tubeaug.eval.evaluate import ExpertBaseline, SeedBlock, check_seed_block, evaluate_policy
from tubeaug.eval.records import DomainMetrics
from tubeaug.experiments.replay import policy_runner
from tubeaug.experiments.rounds import round_dir
from tubeaug.io import read_json, write_json
from tubeaug.learning.deployment.agents import PolicyAgent
from tubeaug.learning.deployment.frames import policy_camera
from tubeaug.machine import MachineInfo
from tubeaug.runner.grid import (
    RECORD_FILE,
    Job,
    RecordFileGrid,
    protocol_of,
    read_records,
    run_grid,
)
from tubeaug.sim.disturbances import Domain, check_domain
from tubeaug.sim.flight import FlightConfig
from tubeaug.sim.loop import EpisodeResult
from tubeaug.vision.camera.families import CAMERA_FAMILIES
from tubeaug.vision.camera.families import LEVELS as CAMERA_LEVELS
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig, ImageSource
from tubeaug.vision.onboard.camera import CameraSession
from tubeaug.vision.onboard.config import CameraModelConfig
from tubeaug.vision.worlds import lights
from tubeaug.vision.worlds.world import WorldConfig

ENVELOPE_FILE = "envelope.json"
EXPERT = "expert"
FLIGHT_FAMILIES = ("wind", "wind_period", "mass", "drag", "attitude_tau", "noise")
#: The lighting families: ``light_<name>`` for each deployment lighting family.
LIGHT_FAMILIES = tuple(f"light_{name}" for name in lights.FAMILIES)
#: The camera-setting families: ``camera_<name>`` for each of
#: :data:`tubeaug.vision.camera.families.CAMERA_FAMILIES`.
CAMERA_SETTING_FAMILIES = tuple(f"camera_{name}" for name in CAMERA_FAMILIES)
FAMILIES = FLIGHT_FAMILIES + LIGHT_FAMILIES + CAMERA_SETTING_FAMILIES
#: The families flown in noise+wind (the others in ``mismatch_domain``).
WIND_FAMILIES = ("wind", "wind_period", *LIGHT_FAMILIES, *CAMERA_SETTING_FAMILIES)
#: W's bound on the force-like disturbance, as a fraction of the weight (marked in the plots).
W_BOUND = 0.25
#: What a level means, per family (axis labels of the report).
LEVEL_LABELS = {
    "wind": "gust magnitude [fraction of m g]",
    "wind_period": "gust re-draw period [s]",
    "mass": "mass mismatch [fraction of the model's mass]",
    "drag": "drag coefficients [x nominal]",
    "attitude_tau": "attitude time-constant mismatch [fraction]",
    "noise": "sensing noise [x V's sigma]",
    **{f: f"{f.removeprefix('light_').replace('_', ' ')} level (docs/lighting.md)"
       for f in LIGHT_FAMILIES},
    **{f: f"{f.removeprefix('camera_').replace('_', ' ')} level (docs/camera.md)"
       for f in CAMERA_SETTING_FAMILIES},
}


@dataclass(frozen=True)
class EnvelopeLevels:
    """The levels of each family (see the module docstring for what a level means).

    Attributes:
        wind: gust magnitudes [fraction of the weight m g]; each gust is exactly this strong.
        wind_period: gust re-draw periods [s] (multiples of the control period).
        mass: relative mass mismatches (true mass = (1 + level) x the model's).
        drag: factors on both drag coefficients.
        attitude_tau: relative mismatches of the attitude loop's time constant.
        noise: factors on every sensing-noise sigma.
        light_dimmed, light_lamp_off, light_lamp_added, light_sun_moved, light_shadow_over:
            levels (1, 2) of the deployment lighting families.
        camera_exposure_up, camera_exposure_down, camera_vignetting, camera_defocus,
        camera_latency, camera_mounting, camera_compression: levels (1, 2) of the camera-setting
            families (:mod:`tubeaug.vision.camera.families`).
    """

    wind: tuple[float, ...] = (0.0, 0.075, 0.15, 0.20, 0.25, 0.30)
    wind_period: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0)
    mass: tuple[float, ...] = (-0.2, -0.1, 0.0, 0.1, 0.2)
    drag: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0)
    attitude_tau: tuple[float, ...] = (-0.3, -0.15, 0.0, 0.15, 0.3)
    noise: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25, 1.5)
    light_dimmed: tuple[float, ...] = (1.0, 2.0)
    light_lamp_off: tuple[float, ...] = (1.0, 2.0)
    light_lamp_added: tuple[float, ...] = (1.0, 2.0)
    light_sun_moved: tuple[float, ...] = (1.0, 2.0)
    light_shadow_over: tuple[float, ...] = (1.0, 2.0)
    camera_exposure_up: tuple[float, ...] = (1.0, 2.0)
    camera_exposure_down: tuple[float, ...] = (1.0, 2.0)
    camera_vignetting: tuple[float, ...] = (1.0, 2.0)
    camera_defocus: tuple[float, ...] = (1.0, 2.0)
    camera_latency: tuple[float, ...] = (1.0, 2.0)
    camera_mounting: tuple[float, ...] = (1.0, 2.0)
    camera_compression: tuple[float, ...] = (1.0, 2.0)

    def of(self, family: str) -> tuple[float, ...]:
        return tuple(float(v) for v in getattr(self, family))


def check_level(flight: FlightConfig, family: str, level: float) -> None:
    """Refuse a level the model cannot fly (ConfigError naming ``levels.<family>``)."""
    name = f"levels.{family}"
    v = flight.vehicle
    require(np.isfinite(level), name, f"levels must be finite, got {level}")
    if family == "wind":
        top = min(1.0 - v.thrust_min_ratio, v.thrust_max_ratio - 1.0)
        require(0.0 <= level < top, name,
                f"a gust of {level} m g is outside [0, {top:.3g}) m g: the thrust limits "
                f"[{v.thrust_min_ratio}, {v.thrust_max_ratio}] m g cannot balance it in every "
                "direction")
    elif family == "wind_period":
        steps = level / flight.dt
        require(level > 0 and abs(steps - round(steps)) <= 1e-9 * max(steps, 1.0), name,
                f"a re-draw period must be a positive multiple of the control period "
                f"{flight.dt} s, got {level}")
    elif family == "mass":
        scale = 1.0 + level
        require(scale > 0, name, f"a mismatch of {level} gives a non-positive mass")
        require(v.thrust_min_ratio < scale < v.thrust_max_ratio, name,
                f"a vehicle of {scale:.3g} x the model's mass cannot hover with thrust limits "
                f"[{v.thrust_min_ratio}, {v.thrust_max_ratio}] x the model's weight")
    elif family == "drag":
        require(level > 0, name, f"drag factors must be > 0, got {level}")
    elif family == "attitude_tau":
        require(level > -1.0, name, f"a time-constant mismatch must be > -1, got {level}")
    elif family == "noise":
        require(level >= 0, name, f"noise scales must be >= 0, got {level}")
    elif family in LIGHT_FAMILIES:
        require(level in lights.LEVELS, name,
                f"lighting levels are {', '.join(map(str, lights.LEVELS))}, got {level}")
    elif family in CAMERA_SETTING_FAMILIES:
        require(level in CAMERA_LEVELS, name,
                f"camera-setting levels are {', '.join(map(str, CAMERA_LEVELS))}, got {level}")
    else:
        raise ConfigError("families", f"unknown family {family!r}; valid: {', '.join(FAMILIES)}")


def level_overrides(flight: FlightConfig, family: str, level: float) -> dict[str, Any]:
    """The dotted overrides of ``flight`` (a :class:`FlightConfig`) that perturb its plant by
    ``family`` at ``level``, e.g. ``{"vehicle.mass": m (1 + level), ...}`` for ``mass``
    (relative families scale the nominal values; ``wind`` and ``wind_period`` set them).

    Raises:
        ConfigError: a level the model cannot fly (:func:`check_level`).
    """
    check_level(flight, family, level)
    v = flight.vehicle
    if family in LIGHT_FAMILIES or family in CAMERA_SETTING_FAMILIES:  # not the plant
        return {}
    if family == "wind":
        return {"wind.min_ratio": level, "wind.max_ratio": level}
    if family == "wind_period":
        return {"wind.period": level}
    if family == "mass":
        s = 1.0 + level
        return {"vehicle.mass": v.mass * s, "vehicle.thrust_min_ratio": v.thrust_min_ratio / s,
                "vehicle.thrust_max_ratio": v.thrust_max_ratio / s}
    if family == "drag":
        return {"vehicle.drag_linear": v.drag_linear * level,
                "vehicle.drag_quadratic": v.drag_quadratic * level}
    if family == "attitude_tau":
        wn = flight.attitude.natural_frequency
        return {"attitude.natural_frequency": [wn[0] / (1.0 + level), wn[1] / (1.0 + level),
                                               wn[2]]}
    return {"noise.three_sigma": [s * level for s in flight.noise.three_sigma]}


def deployment_world(world: WorldConfig, family: str, level: float) -> WorldConfig:
    """The world a policy flies in for ``family`` at ``level``: ``world`` itself, or for a
    lighting family ``world`` under :func:`tubeaug.vision.worlds.lights.family_lighting` of
    its own lighting (ConfigError naming ``families`` on an unlit world, ``levels.<family>``
    for a level its lighting lacks the lights for)."""
    if family not in LIGHT_FAMILIES:
        return world
    base = world.light
    if base is None:
        raise ConfigError("families", f"{family} changes the world's lighting, but "
                                      "world.lighting is None (unlit): give the world a "
                                      "lighting (e.g. world.lighting: lamps_and_window) or "
                                      "drop the family")
    try:
        lit = lights.family_lighting(family.removeprefix("light_"), base, int(level),
                                     world.room_size)
    except ConfigError as err:
        raise ConfigError(f"levels.{family}", err.reason) from err
    return dataclasses.replace(world, lighting=lit)


def deployment_camera(policy: Path, family: str, level: float) -> CameraModel | None:
    """The camera a policy file flies with for ``family`` at ``level``: the camera stored in
    the file (None: a policy of the ideal pinhole), changed by a camera-setting family; a
    camera-setting family for a file without a camera is a ConfigError naming ``families``."""
    stored = policy_camera(policy)
    if stored is None:
        require(family not in CAMERA_SETTING_FAMILIES, "families",
                f"{family} changes the policy's camera, but {policy} was trained on ideal "
                "pinhole images (no camera in the file)")
        return None
    model = CameraModel.from_mapping(stored["model"])
    if family in CAMERA_SETTING_FAMILIES:
        model = CAMERA_FAMILIES[family.removeprefix("camera_")](model, int(level))
    return model


def perturbed_flight(flight: FlightConfig, family: str, level: float
                     ) -> tuple[FlightConfig, float]:
    """(the simulated plant of ``family`` at ``level``, the thrust map's scale m_model / m_true):
    :func:`level_overrides` laid over ``flight`` by :func:`tubeaug.configs.apply_overrides`.

    Only the plant and its environment change; the expert keeps its nominal design.
    """
    overrides = level_overrides(flight, family, level)
    scale = 1.0 / (1.0 + level) if family == "mass" else 1.0
    return apply_overrides(flight, overrides, f"levels.{family}"), scale


class ThrustCalibration:
    """An agent's commands through a thrust map calibrated for another mass: thrust_cmd becomes
    (g + thrust_cmd) scale - g, scale = m_model / m_true (the other commands pass unchanged),
    so that the collective thrust [N] the simulated vehicle produces is the model's."""

    def __init__(self, agent: Agent, scale: float, gravity: float) -> None:
        self.agent, self.scale, self.gravity = agent, float(scale), float(gravity)

    def reset(self, obs: Observation) -> None:
        self.agent.reset(obs)

    def act(self, obs: Observation) -> np.ndarray:
        u = np.array(self.agent.act(obs), dtype=float)
        u[2] = (self.gravity + u[2]) * self.scale - self.gravity
        return u


@dataclass(frozen=True, eq=False)
class PerturbedTask(Task):
    """The nominal task (reference, expert design, cost) flown on a perturbed plant.

    Attributes:
        thrust_scale: m_model / m_true of the thrust map (1: none; see :class:`ThrustCalibration`).
    """

    thrust_scale: float = 1.0

    def fly(self, agents: Sequence[Agent], seeds: Sequence[int], domain: str,
            render: ImageSource | None = None, on_step: Callable[[int], object] | None = None,
            keep_images: bool = False) -> list[EpisodeResult]:
        if self.thrust_scale != 1.0:
            g = self.flight.vehicle.gravity
            agents = [ThrustCalibration(a, self.thrust_scale, g) for a in agents]
        return super().fly(agents, seeds, domain, render, on_step, keep_images)


def perturbed_task(task: Task, family: str, level: float) -> PerturbedTask:
    """``task`` with its plant perturbed (its design, reference and cost unchanged)."""
    flight, scale = perturbed_flight(task.flight, family, level)
    fields = {f.name: getattr(task, f.name) for f in dataclasses.fields(Task)}
    fields["flight"] = flight
    return PerturbedTask(**fields, thrust_scale=scale)


def slug(text: str) -> str:
    """A folder name of a method or a level."""
    return re.sub(r"[^a-z0-9.]+", "-", text.lower()).strip("-")


def level_slug(level: float) -> str:
    """A level's folder name: e.g. 0.25 -> "0.25", -0.2 -> "m0.2"."""
    return f"{level:g}".replace("-", "m")


def resolve_policy(path: Path, field_name: str) -> Path:
    """The policy file of ``path``: a ``.pt``/``.onnx`` file, or a run folder's final policy
    (``policy.onnx`` or ``policy.pt`` in it, else its last ``round_XX``'s)."""
    path = Path(path)
    if path.is_file():
        require(path.suffix in (".pt", ".onnx"), field_name,
                f"a policy file must be .pt or .onnx, got {path}")
        return path.resolve()
    require(path.is_dir(), field_name, f"no such policy file or run folder: {path}")
    rounds = sorted(p for p in path.glob("round_*") if p.is_dir())
    folders = [path] + ([round_dir(path, len(rounds) - 1)] if rounds else [])
    for folder in folders:
        for name in ("policy.onnx", "policy.pt", "train/policy.pt"):
            if (folder / name).is_file():
                return (folder / name).resolve()
    raise ConfigError(field_name, f"{path} holds no policy.onnx or policy.pt (in it or in its "
                                  "last round_XX folder)")


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class EnvelopeConfig:
    """The envelope.

    Attributes:
        preset: the preset's name.
        out: results folder.
        policies: method name -> policy file (.pt or .onnx) or a run folder (a learn run's or a
            sweep job's, whose final policy is flown); the expert always flies too.
        families: the families to fly (a subset of :data:`FAMILIES`: wind, wind_period,
            mass, drag, attitude_tau, noise and the lighting families ``light_<name>``,
            these on a lit ``world`` only); default the six flight families.
        levels: the levels of each family.
        eval_episodes: episodes per (method, family, level), on the seeds of ``seed_block``
            every method shares.
        seed_block: the seed block flown (:data:`tubeaug.eval.evaluate.SEED_BLOCKS`): the
            validation block design choices are made on, or the test block none sees.
        mismatch_domain: the domain of the model-mismatch families (mass, drag,
            attitude_tau, noise); the wind and lighting families fly noise+wind.
        task: the nominal task (the expert's design is built from it, never perturbed).
        world: the deployment world (camera images of visuomotor policies); its lighting is
            the base of the lighting families.
        camera: the onboard camera (as the policies were trained with).
        workers: jobs at once (None: all cores).
    """

    preset: str = "custom"
    out: Path = Path("runs/envelope")
    policies: dict[str, Path] = field(default_factory=dict)
    families: tuple[str, ...] = FLIGHT_FAMILIES
    levels: EnvelopeLevels = field(default_factory=EnvelopeLevels)
    eval_episodes: int = 20
    seed_block: SeedBlock = "validation"
    mismatch_domain: Domain = Domain.NOISE
    task: TaskConfig = field(default_factory=TaskConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    workers: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mismatch_domain",
                           check_domain(self.mismatch_domain, "mismatch_domain"))
        require(self.eval_episodes >= 1, "eval_episodes",
                f"must be >= 1, got {self.eval_episodes}")
        check_seed_block(self.seed_block)
        require(self.workers is None or self.workers >= 1, "workers", "must be >= 1")
        for f in self.families:
            require(f in FAMILIES, "families", f"unknown family {f!r}; valid: "
                                               f"{', '.join(FAMILIES)}")
        require(len(set(self.families)) == len(self.families), "families", "repeat")
        slugs = [slug(m) for m in self.policies]
        require(EXPERT not in slugs and all(slugs) and len(set(slugs)) == len(slugs), "policies",
                f"method names must give distinct folders other than {EXPERT!r}: {slugs}")
        for f in self.families:
            levels = self.levels.of(f)
            require(len(levels) > 0, f"levels.{f}", "needs at least one level")
            keys = [level_slug(v) for v in levels]
            require(len(set(keys)) == len(keys), f"levels.{f}", f"levels repeat: {levels}")
            for v in levels:
                check_level(self.task.flight, f, v)
                deployment_world(self.world, f, v)

    @property
    def methods(self) -> tuple[str, ...]:
        return (EXPERT, *self.policies)

    def domain(self, family: str) -> Domain:
        return Domain.NOISE_WIND if family in WIND_FAMILIES else self.mismatch_domain

    def record_path(self, method: str, family: str, level: float) -> Path:
        return Path(self.out) / family / level_slug(level) / slug(method) / RECORD_FILE

    def record_paths(self) -> list[Path]:
        """Where each (family, level, method) record lies, in that order."""
        return [self.record_path(m, f, level) for f in self.families
                for level in self.levels.of(f) for m in self.methods]


@dataclass(frozen=True)
class EnvelopeRecord:
    """The result of one (method, family, level).

    Attributes:
        method: "expert" or the policy's method name.
        family, level: the perturbation (see the module docstring).
        domain: the deployment domain flown.
        policy: the policy file flown (None: the expert) and its SHA-256.
        metrics: the method's episodes against the expert's on the same seeds and plant
            (success rate, outcome counts, tracking MSE, stage cost, expert gap [%]).
        success: success rate with its 95 % Wilson interval (rate, low, high) [0, 1].
        wall_time_s: wall time of the job [s].
        machine: where it ran.
        seed_block: the seed block flown (None: a record written before the blocks were named,
            flown on the seeds that are now the validation block).
    """

    method: str
    family: str
    level: float
    domain: Domain
    policy: str | None
    policy_sha256: str | None
    metrics: DomainMetrics
    success: tuple[float, float, float]
    wall_time_s: float
    machine: MachineInfo
    seed_block: str | None = None


@dataclass(frozen=True)
class EnvelopeTask:
    """One (method, family, level) for a worker (picklable)."""

    config: EnvelopeConfig
    method: str
    family: str
    level: float
    policy: Path | None
    policy_sha256: str | None


def _agents(task: Task, path: Path) -> tuple[Callable[[], Agent], bool]:
    """(a factory of agents flying the policy file, whether it needs camera images)."""
    runner = policy_runner(path)
    if "state" in runner.input_keys:
        return (lambda: PolicyAgent(runner, task.design.observer())), False
    return (lambda: PolicyAgent(runner)), "image" in runner.input_keys


def run_envelope_task(job: EnvelopeTask) -> EnvelopeRecord:
    """Fly one (method, family, level) and the expert on the same seeds and plant."""
    t0 = time.perf_counter()
    cfg = job.config
    task = perturbed_task(build_task(cfg.task), job.family, job.level)
    domain = cfg.domain(job.family)
    baseline = ExpertBaseline(task, cfg.eval_episodes, cfg.seed_block)
    if job.policy is None:
        flown = [e.episode for e in baseline.episodes(domain)]
        metrics = DomainMetrics.of(flown, flown, task.cost)
    else:
        make_agent, needs_images = _agents(task, job.policy)
        if needs_images:
            world = deployment_world(cfg.world, job.family, job.level)
            model = deployment_camera(job.policy, job.family, job.level)
            camera: CameraModelConfig | CameraModel = (CameraModelConfig() if model is None
                                                       else model)
            with CameraSession(world, camera, cfg.camera, task.flight.dt) as session:
                ev = evaluate_policy(task, make_agent, baseline, session.source, (domain,))
        else:
            ev = evaluate_policy(task, make_agent, baseline, None, (domain,))
        metrics = ev.metrics[domain]
    stats = metrics.policy
    return EnvelopeRecord(job.method, job.family, float(job.level), domain,
                          None if job.policy is None else str(job.policy), job.policy_sha256,
                          metrics, stats.success_interval(), time.perf_counter() - t0,
                          MachineInfo.here(), baseline.block)


def _protocol(cfg: EnvelopeConfig, hashes: dict[str, str]) -> dict[str, Any]:
    """What decides results: all but out and workers; policies by content (SHA-256), the
    families and levels keyed so that more may be added."""
    data = protocol_of(cfg, run_only=("out", "workers", "preset", "policies", "families",
                                       "levels"))
    data["policies"] = dict(hashes)
    data["families"] = {f: {"domain": str(cfg.domain(f)),
                            "levels": {level_slug(v): v for v in cfg.levels.of(f)}}
                        for f in cfg.families}
    return data


@dataclass(frozen=True)
class EnvelopeProtocol:
    """``envelope.json``: the configuration (the union of every run's policies, families and
    levels; policies as resolved files) and each policy file's SHA-256."""

    config: EnvelopeConfig
    sha256: dict[str, str]


def _merge(stored: EnvelopeConfig, now: EnvelopeConfig) -> EnvelopeConfig:
    policies = dict(stored.policies)
    policies.update({k: v for k, v in now.policies.items() if k not in policies})
    families = stored.families + tuple(f for f in now.families if f not in stored.families)
    levels = {f: stored.levels.of(f) + tuple(v for v in now.levels.of(f)
                                             if level_slug(v) not in
                                             {level_slug(s) for s in stored.levels.of(f)})
              for f in FAMILIES}
    return dataclasses.replace(stored, policies=policies, families=families,
                               levels=EnvelopeLevels(**levels))


class EnvelopeGrid(RecordFileGrid[EnvelopeTask]):
    """The envelope as a job definition (see the module docstring)."""

    record_type = EnvelopeRecord
    kind = "envelope"
    growable = ("policies", "families", *(f"families.{f}.levels" for f in FAMILIES))

    def __init__(self, cfg: EnvelopeConfig) -> None:
        resolved = {m: resolve_policy(p, f"policies.{m}") for m, p in cfg.policies.items()}
        camera_family = next((f for f in cfg.families if f in CAMERA_SETTING_FAMILIES), None)
        if camera_family is not None:  # a camera family needs a camera in every policy file
            for p in resolved.values():
                deployment_camera(p, camera_family, 1)
        self.cfg = dataclasses.replace(cfg, out=Path(cfg.out).resolve(), policies=resolved)
        self.out = self.cfg.out
        self.workers = cfg.workers
        self.hashes = {m: file_sha256(p) for m, p in resolved.items()}

    def protocol(self) -> dict[str, Any]:
        return _protocol(self.cfg, self.hashes)

    def _stored(self) -> EnvelopeProtocol | None:
        path = self.out / ENVELOPE_FILE
        return read_json(path, EnvelopeProtocol) if path.exists() else None

    def stored_protocol(self) -> dict[str, Any] | None:
        stored = self._stored()
        return None if stored is None else _protocol(stored.config, stored.sha256)

    def refusal_hint(self) -> str:
        return ("Pass a new folder with --out (or delete this one) to start a new envelope; only "
                "more policies, families, levels and workers may change")

    def write_protocol(self) -> None:
        stored = self._stored()
        cfg = dataclasses.replace(self.cfg, out=Path("."))
        if stored is None:
            write_json(self.out / ENVELOPE_FILE, EnvelopeProtocol(cfg, self.hashes))
            return
        merged = EnvelopeProtocol(_merge(stored.config, cfg), {**self.hashes, **stored.sha256})
        if merged != stored:
            write_json(self.out / ENVELOPE_FILE, merged)

    def stages(self) -> Sequence[Sequence[Job[EnvelopeTask]]]:
        cfg = self.cfg
        jobs = []
        for f in cfg.families:
            for level in cfg.levels.of(f):
                for m in cfg.methods:
                    path = cfg.policies.get(m)
                    jobs.append(Job(f"{f}/{level_slug(level)}/{slug(m)}",
                                    EnvelopeTask(cfg, m, f, level, path, self.hashes.get(m))))
        return [jobs]

    def function(self) -> Callable[[EnvelopeTask], EnvelopeRecord]:
        return run_envelope_task

    def record_path(self, job: Job[EnvelopeTask]) -> Path:
        return self.cfg.record_path(job.task.method, job.task.family, job.task.level)

    def describe(self, job: Job[EnvelopeTask], result: EnvelopeRecord) -> str:
        rate, lo, hi = result.success
        return (f"{result.method}, {result.family} {result.level:g}: success {rate:.2f} "
                f"({lo:.2f}-{hi:.2f}), expert gap {result.metrics.expert_gap:.1f} %, "
                f"{result.wall_time_s:.0f} s")


def run_envelope(cfg: EnvelopeConfig, say: Callable[[str], None] = print
                 ) -> list[EnvelopeRecord]:
    """Run (or resume) every (method, family, level) not finished in ``cfg.out``; returns every
    finished record.

    Raises:
        ConfigError: a missing policy, a folder in use or holding another protocol.
    """
    grid = EnvelopeGrid(cfg)
    run_grid(grid, say)
    return read_records(grid.cfg.record_paths(), EnvelopeRecord)
