"""The reference an episode flies, selected and parameterised by one config dataclass.

Loads from YAML through :func:`tubeaug.configs.from_dict`, for example::

    kind: circle
    circle: {radius: 1.5, speed: 2.0, height: 1.5, centre: [0.0, 0.0], direction: cw}

or ``{kind: waypoints, waypoints: path/to/file.csv}`` (see :mod:`tubeaug.trajectories.waypoints`
for the file format). The episode length follows the reference: :attr:`TrajectoryConfig.duration`
and :meth:`TrajectoryConfig.episode_steps`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path

from tubeaug.errors import ConfigError
from tubeaug.trajectories.base import Trajectory
from tubeaug.trajectories.circle import Circle
from tubeaug.trajectories.lemniscate import Lemniscate
from tubeaug.trajectories.waypoints import Waypoints, read_waypoints_csv

KINDS = ("lemniscate", "circle", "waypoints")
_CHECK_GRAVITY = 9.81  # gravity used only to validate parameters at construction


@dataclass(frozen=True)
class LemniscateParams:
    """The paper's figure-eight, every parameter settable (see :class:`Lemniscate`).

    Defaults are the paper's (those of :class:`Lemniscate`, read from it, so they cannot drift).

    Attributes:
        a: half-length along x [m].
        b: half-width along y [m].
        height: flight height [m].
        peak_speed: speed at the crossing [m/s].
        duration: episode length [s].
        ramp: duration of the start ramp from hover [s].
    """

    a: float = Lemniscate.a
    b: float = Lemniscate.b
    height: float = Lemniscate.height
    peak_speed: float = Lemniscate.peak_speed
    duration: float = Lemniscate.duration
    ramp: float = Lemniscate.ramp

    def __post_init__(self) -> None:
        _validate(self, "lemniscate")

    def build(self, gravity: float) -> Lemniscate:
        """The figure-eight with tilts for gravity ``gravity`` [m/s^2]."""
        return Lemniscate(**dataclasses.asdict(self), gravity=gravity)


@dataclass(frozen=True)
class CircleParams:
    """A horizontal circle at constant speed (see :class:`Circle`).

    The defaults (r = 1.5 m, 2.0 m/s, 1.5 m high, centred) keep the reference well inside the
    expert's tightened constraints: tilt speed^2 / (r g) = 0.27 rad against about 0.35 rad, |y|
    <= 1.5 m against about 2.36 m, per-axis speed <= 2 m/s against about 3 m/s, z = 1.5 m in
    about [1.12, 2.38] m; the expert then flies it with noise and wind without a failure.

    Attributes:
        radius: radius [m].
        speed: speed along the circle after the ramp [m/s].
        height: flight height z [m].
        centre: (x, y) of the centre in the world frame [m].
        direction: "ccw" (counter-clockwise seen from above, z up) or "cw".
        start_angle: angle of the start point about the centre from the +x axis [rad].
        duration: episode length [s].
        ramp: duration of the start ramp from hover [s].
    """

    radius: float = Circle.radius
    speed: float = Circle.speed
    height: float = Circle.height
    centre: tuple[float, float] = Circle.centre
    direction: str = Circle.direction
    start_angle: float = Circle.start_angle
    duration: float = Circle.duration
    ramp: float = Circle.ramp

    def __post_init__(self) -> None:
        _validate(self, "circle")

    def build(self, gravity: float) -> Circle:
        """The circle with tilts for gravity ``gravity`` [m/s^2]."""
        return Circle(**dataclasses.asdict(self), gravity=gravity)


@dataclass(frozen=True)
class TrajectoryConfig:
    """Which reference to fly and its parameters.

    Attributes:
        kind: "lemniscate" (the paper's figure-eight, the default), "circle" or "waypoints".
        lemniscate: parameters used when kind is "lemniscate".
        circle: parameters used when kind is "circle".
        waypoints: CSV file ``t,x,y,z`` (s, m) used when kind is "waypoints" (required then,
            and only then); its last time is the episode length.
    """

    kind: str = "lemniscate"
    lemniscate: LemniscateParams = field(default_factory=LemniscateParams)
    circle: CircleParams = field(default_factory=CircleParams)
    waypoints: Path | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError("trajectory.kind",
                              f"must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "waypoints":
            if self.waypoints is None:
                raise ConfigError("trajectory.waypoints",
                                  "kind 'waypoints' needs a waypoint CSV file (t,x,y,z)")
            read_waypoints_csv(self.waypoints)  # ConfigError naming the file and the row
        elif self.waypoints is not None:
            raise ConfigError("trajectory.waypoints",
                              f"a waypoint file is set but kind is {self.kind!r}; set kind: "
                              "waypoints to fly it, or remove the file")

    def build(self, gravity: float) -> Trajectory:
        """The selected reference, with tilts for gravity ``gravity`` [m/s^2] (the vehicle's)."""
        if self.kind == "lemniscate":
            return self.lemniscate.build(gravity)
        if self.kind == "circle":
            return self.circle.build(gravity)
        assert self.waypoints is not None  # checked at construction
        return Waypoints.from_csv(self.waypoints, gravity=gravity)

    def choose(self, choice: str) -> TrajectoryConfig:
        """This config with the reference ``choice``: "lemniscate", "circle" (with this config's
        parameters) or the path of a waypoint CSV file (the ``--trajectory`` option)."""
        if choice in ("lemniscate", "circle"):
            return dataclasses.replace(self, kind=choice, waypoints=None)
        if choice.lower().endswith(".csv") or Path(choice).exists():
            return dataclasses.replace(self, kind="waypoints", waypoints=Path(choice))
        raise ConfigError("trajectory", f"must be 'lemniscate', 'circle' or a waypoint CSV file "
                                        f"(t,x,y,z), got {choice!r}")

    @property
    def duration(self) -> float:
        """Length of an episode flown on the selected reference [s]."""
        return float(self.build(_CHECK_GRAVITY).duration)

    def episode_steps(self, dt: float) -> int:
        """Control steps of period ``dt`` [s] that cover :attr:`duration` (rounded up)."""
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError("dt", f"must be a positive control period [s], got {dt}")
        return max(1, math.ceil(self.duration / dt - 1e-9))


def _validate(params: LemniscateParams | CircleParams, kind: str) -> None:
    """Build the trajectory once so that its own checks run; errors name the config field."""
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if isinstance(f.default, float) and (isinstance(value, bool)
                                             or not isinstance(value, numbers.Real)):
            raise ConfigError(f"trajectory.{kind}.{f.name}", f"must be a number, got {value!r}")
    try:
        params.build(_CHECK_GRAVITY)
    except ConfigError as e:
        name = e.field.rsplit(".", 1)[-1]
        raise ConfigError(f"trajectory.{kind}.{name}", e.reason) from None
    except TypeError as e:  # e.g. a string where a number belongs
        raise ConfigError(f"trajectory.{kind}", f"invalid value: {e}") from None
