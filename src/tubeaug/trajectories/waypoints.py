"""Time-stamped waypoints (a CSV file ``t,x,y,z``) through a rest-to-rest quintic spline.

The spline
----------
Tilt follows acceleration (differential flatness of the hover model: pitch = a_x / g,
roll = -a_y / g), so the position reference must have continuous velocity AND acceleration, or
the reference tilt would jump. The reference must also start and end at rest: zero velocity and
zero acceleration (level, hovering) at the first and last waypoint. That is four end conditions
per axis besides interpolation.

A cubic spline cannot meet them: its two free end conditions give either zero velocity
(clamped) or zero acceleration (natural), not both, and a clamped cubic leaves an acceleration,
hence a tilt step, at the start and the end. The interpolating quintic B-spline (degree 5,
knots at the waypoint times) has exactly two free conditions at each end, which are set to
zero first and second derivative. It is C4 (velocity, acceleration, jerk and snap continuous,
so the tilt rate is continuous too), passes through every waypoint at its time, and with two
waypoints it is the single rest-to-rest quintic (the minimum-jerk move). Built with
:func:`scipy.interpolate.make_interp_spline`.

Like any interpolant it may overshoot between waypoints; the expert's feasibility check against
the tightened constraints (:func:`tubeaug.trajectories.base.check_reference_feasible`) reports
where. Spread the times so that segments have similar speeds, and add waypoints to shape turns.

The CSV file
------------
A header line ``t,x,y,z`` then one waypoint per row: time [s] and position [m] in the world frame
(z up). Times start at 0 and strictly increase; at least two waypoints. Blank lines are ignored.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from tubeaug.errors import ConfigError, require

HEADER = ("t", "x", "y", "z")
DEGREE = 5
EXAMPLE_DIR = Path(__file__).resolve().parents[1] / "configs" / "trajectories"


def example_waypoints(name: str = "square") -> Path:
    """Path of the waypoint file ``<name>.csv`` shipped with the package; ConfigError if none."""
    path = EXAMPLE_DIR / f"{name}.csv"
    if not path.is_file():
        names = sorted(p.stem for p in EXAMPLE_DIR.glob("*.csv"))
        raise ConfigError("waypoints", f"no shipped waypoint file {name!r}; available: "
                                       f"{', '.join(names)}")
    return path


@dataclass(frozen=True)
class Waypoints:
    """A reference through time-stamped waypoints, at rest at both ends and after the last.

    Attributes:
        times: waypoint times (n,) [s], starting at 0 and strictly increasing, n >= 2.
        positions: waypoint positions (n, 3) [x, y, z] [m], world frame, z up.
        gravity: g [m/s^2] for the tilt of the reference.
        source: where the waypoints came from (a file), for messages only.
    """

    times: tuple[float, ...]
    positions: tuple[tuple[float, float, float], ...]
    gravity: float = 9.81
    source: str = field(default="", compare=False)
    _spline: BSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            times = tuple(float(t) for t in self.times)
            positions = tuple((float(p[0]), float(p[1]), float(p[2])) for p in self.positions
                              if len(p) == 3)
        except (TypeError, ValueError) as e:
            raise ConfigError("waypoints", f"times and positions must be numbers: {e}") from None
        require(len(positions) == len(times) == len(self.positions), "waypoints.positions",
                f"must be one (x, y, z) per time: {len(times)} times, "
                f"{len(self.positions)} positions")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        validate_waypoints(self.times, self.positions, lambda i: f"waypoints[{i}]")
        require(math.isfinite(self.gravity) and self.gravity > 0, "waypoints.gravity",
                f"must be positive [m/s^2], got {self.gravity}")
        t = np.asarray(self.times, dtype=float)
        p = np.asarray(self.positions, dtype=float)
        rest = [(1, np.zeros(3)), (2, np.zeros(3))]
        object.__setattr__(self, "_spline",
                           make_interp_spline(t, p, k=DEGREE, bc_type=(rest, rest), axis=0))

    @classmethod
    def from_csv(cls, path: str | Path, gravity: float = 9.81) -> Waypoints:
        """The waypoints of CSV file ``path`` (see the module docstring for the format)."""
        times, positions = read_waypoints_csv(path)
        return cls(times=times, positions=positions, gravity=gravity, source=str(path))

    @property
    def duration(self) -> float:
        """Time of the last waypoint [s]; the reference holds the last point at rest after it."""
        return float(self.times[-1])

    def states(self, t: np.ndarray) -> np.ndarray:
        """Desired states (..., 8) [x, y, z, vx, vy, vz, roll, pitch] at times t (...) [s].

        Outside [0, duration] the reference is at rest at the first or last waypoint.
        """
        t = np.asarray(t, dtype=float)
        inside = ((t >= 0) & (t <= self.duration))[..., None]
        tc = np.clip(t, 0.0, self.duration)
        p = self._spline(tc)
        v = np.where(inside, self._spline(tc, 1), 0.0)
        acc = np.where(inside, self._spline(tc, 2), 0.0)
        roll = -acc[..., 1] / self.gravity
        pitch = acc[..., 0] / self.gravity
        return np.concatenate([p, v, roll[..., None], pitch[..., None]], axis=-1)


def validate_waypoints(times: Sequence[float], positions: Sequence[Sequence[float]],
                       where: Callable[[int], str]) -> None:
    """ConfigError unless the waypoints are finite, >= 2, start at t = 0 and strictly increase.

    Args:
        times: waypoint times (n,) [s].
        positions: waypoint positions (n, 3) [m].
        where: the field naming waypoint i (0-based) in a message.
    """
    for i, (t, p) in enumerate(zip(times, positions, strict=True)):
        bad = [(name, v) for name, v in zip(HEADER, (t, *p), strict=True)
               if not math.isfinite(v)]
        if bad:
            raise ConfigError(where(i), f"{bad[0][0]} must be a finite number, got {bad[0][1]}")
    if len(times) < 2:
        raise ConfigError(where(max(len(times) - 1, 0)),
                          f"need at least 2 waypoints (start and end), got {len(times)}")
    if times[0] != 0:
        raise ConfigError(where(0), f"the first waypoint's time must be 0 s (the start of the "
                                    f"episode), got t = {times[0]}")
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise ConfigError(where(i), f"times must strictly increase: t = {times[i]} s is not "
                                        f"after the previous waypoint's t = {times[i - 1]} s")


def read_waypoints_csv(path: str | Path) -> tuple[tuple[float, ...],
                                                  tuple[tuple[float, float, float], ...]]:
    """Read and validate waypoint CSV file ``path`` with header ``t,x,y,z`` (s, m).

    Returns:
        times (n,) [s] and positions (n, 3) [m], validated by :func:`validate_waypoints`.

    Raises:
        ConfigError: naming the file (and the row and line where one is at fault) and the reason:
            missing file, wrong or missing header, a row without 4 values, a non-numeric value,
            fewer than 2 waypoints, a first time other than 0, non-increasing times.
    """
    path = Path(path)
    if not path.is_file():
        where = "" if path.is_absolute() else f" (relative to the working directory {Path.cwd()})"
        raise ConfigError(str(path), ("waypoint file not found" if not path.exists()
                                      else "is not a file") + where)
    with path.open(newline="") as f:
        lines = [(n, row) for n, row in enumerate(csv.reader(f), start=1)
                 if any(cell.strip() for cell in row)]
    if not lines:
        raise ConfigError(str(path), f"empty file; expected the header {','.join(HEADER)}")
    header_line, header = lines[0]
    if tuple(cell.strip().lower() for cell in header) != HEADER:
        raise ConfigError(f"{path}, line {header_line}",
                          f"expected the header {','.join(HEADER)}, got {','.join(header)!r}")
    rows = lines[1:]
    times: list[float] = []
    positions: list[tuple[float, float, float]] = []
    for k, (n, row) in enumerate(rows, start=1):
        where = f"{path}, row {k} (line {n})"
        if len(row) != len(HEADER):
            raise ConfigError(where, f"expected {len(HEADER)} values {','.join(HEADER)}, "
                                     f"got {len(row)}: {','.join(row)!r}")
        values = []
        for name, cell in zip(HEADER, row, strict=True):
            try:
                values.append(float(cell))
            except ValueError:
                raise ConfigError(where, f"{name} must be a number, got {cell.strip()!r}"
                                  ) from None
        times.append(values[0])
        positions.append((values[1], values[2], values[3]))
    if not rows:
        raise ConfigError(str(path), "need at least 2 waypoints (start and end), got 0")
    validate_waypoints(times, positions,
                       lambda i: f"{path}, row {i + 1} (line {rows[i][0]})")
    return tuple(times), tuple(positions)
