"""Your vehicle: a YAML file of its physical parameters, and the task flown with it.

::

    mass_kg: 1.69                       # > 0
    arm_length_m: 0.23                  # > 0; recorded (the attitude loop is inertia-normalised)
    inertia_kg_m2: [0.0107, 0.0107, 0.0164]   # principal moments, body frame, > 0
    rotors: 6                           # >= 3
    thrust_coefficient_n_per_rad2_s2: 8.0e-6  # rotor thrust k_f w^2 [N / (rad/s)^2]
    rotor_speed_min_rad_s: 330.0        # [rad/s], >= 0
    rotor_speed_max_rad_s: 900.0        # [rad/s], > min
    drag_linear_n_s_m: 0.1              # c1 [N s/m], >= 0
    drag_quadratic_n_s2_m2: 0.01        # c2 [N s^2/m^2], >= 0
    attitude_time_constant_s: 0.132     # tilt response's first-order time constant [s]
    max_tilt_cmd_rad: 0.9               # command limit on |roll_cmd|, |pitch_cmd| [rad]

The design steps (:func:`vehicle_task`): the collective thrust range is rotors x k_f x w^2 at
the rotor speed limits, as a ratio of the weight m g (the simulator's thrust limits and the
thrust command's box U); the attitude loop's natural frequency is omega_n = 1.98 / tau
(the critically damped loop's first-order fit: 15 rad/s gives 0.132 s), from which the plant's
tau is identified again on the nonlinear loop; the expert's LQR, observer, Monte Carlo tube and
tightened sets are then designed for that plant (:func:`tubeaug.control.design.design_expert`,
through :func:`tubeaug.envs.task.build_task`). Parameters for which no tube fits inside the
constraints (too little thrust margin, too slow an attitude loop) are refused with the axis and
by how much the tube exceeds it. Unknown keys and non-physical values are refused naming the key.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import yaml

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.quadrotor import AttitudeConfig
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError, require
from tubeaug.sim.outcome import InputConstraints

#: omega_n tau of the critically damped attitude loop's first-order fit (15 rad/s -> 0.132 s)
OMEGA_TAU = 1.98


@dataclass(frozen=True)
class VehicleFile:
    """A vehicle's parameters (SI units; see the module docstring)."""

    mass_kg: float
    arm_length_m: float
    inertia_kg_m2: tuple[float, float, float]
    rotors: int
    thrust_coefficient_n_per_rad2_s2: float
    rotor_speed_min_rad_s: float
    rotor_speed_max_rad_s: float
    drag_linear_n_s_m: float = 0.1
    drag_quadratic_n_s2_m2: float = 0.01
    attitude_time_constant_s: float = 0.132
    max_tilt_cmd_rad: float = 0.9

    def __post_init__(self) -> None:
        for name in ("mass_kg", "arm_length_m", "thrust_coefficient_n_per_rad2_s2",
                     "rotor_speed_max_rad_s", "attitude_time_constant_s", "max_tilt_cmd_rad"):
            v = getattr(self, name)
            require(isinstance(v, int | float) and not isinstance(v, bool) and v > 0, name,
                    f"must be a positive number, got {v!r}")
        for name in ("rotor_speed_min_rad_s", "drag_linear_n_s_m", "drag_quadratic_n_s2_m2"):
            v = getattr(self, name)
            require(isinstance(v, int | float) and not isinstance(v, bool) and v >= 0, name,
                    f"must be a number >= 0, got {v!r}")
        require(len(self.inertia_kg_m2) == 3 and all(i > 0 for i in self.inertia_kg_m2),
                "inertia_kg_m2", f"must be three positive moments, got {self.inertia_kg_m2}")
        require(isinstance(self.rotors, int) and self.rotors >= 3, "rotors",
                f"must be a whole number >= 3, got {self.rotors!r}")
        require(self.rotor_speed_min_rad_s < self.rotor_speed_max_rad_s, "rotor_speed_min_rad_s",
                "must be below rotor_speed_max_rad_s")
        require(self.max_tilt_cmd_rad < 1.5, "max_tilt_cmd_rad", "must be below pi/2 rad")

    def thrust_ratios(self, gravity: float = 9.81) -> tuple[float, float]:
        """(min, max) collective thrust over the weight m g."""
        per = self.rotors * self.thrust_coefficient_n_per_rad2_s2 / (self.mass_kg * gravity)
        return per * self.rotor_speed_min_rad_s ** 2, per * self.rotor_speed_max_rad_s ** 2


def load_vehicle(path: str | Path) -> VehicleFile:
    """The vehicle of a YAML file (ConfigError naming the file and the key if bad)."""
    path = Path(path)
    require(path.is_file(), f"--vehicle {path}", "no such file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(f"--vehicle {path}", f"not valid YAML: {' '.join(str(err).split())}"
                          ) from err
    require(isinstance(data, dict), f"--vehicle {path}", "must be a mapping of parameters")
    known = {f.name for f in dataclasses.fields(VehicleFile)}
    for key in data:
        require(key in known, f"--vehicle {path}: {key}",
                f"unknown key; known: {', '.join(sorted(known))}")
    if "inertia_kg_m2" in data and isinstance(data["inertia_kg_m2"], list):
        data["inertia_kg_m2"] = tuple(data["inertia_kg_m2"])
    try:
        return VehicleFile(**data)
    except TypeError as err:
        raise ConfigError(f"--vehicle {path}", str(err)) from err
    except ConfigError as err:
        raise ConfigError(f"--vehicle {path}: {err.field}", err.reason) from err


def vehicle_task(task: TaskConfig, vehicle: VehicleFile, name: str = "vehicle") -> TaskConfig:
    """``task`` flown by ``vehicle``, its expert and tube designed for it (the design is built
    here once, so that a vehicle without a tube is refused before any work).

    Raises:
        ConfigError: thrust limits that do not hold hover, or no tube inside the constraints.
    """
    g = task.flight.vehicle.gravity
    lo, hi = vehicle.thrust_ratios(g)
    require(lo < 1.0 < hi, f"{name}: rotor_speed_max_rad_s",
            f"the rotors give {lo:.2f}..{hi:.2f} x the weight: hover (1.0) must lie inside")
    try:
        params = VehicleParams(mass=vehicle.mass_kg, gravity=g,
                               inertia=tuple(vehicle.inertia_kg_m2),  # type: ignore[arg-type]
                               drag_linear=vehicle.drag_linear_n_s_m,
                               drag_quadratic=vehicle.drag_quadratic_n_s2_m2,
                               thrust_min_ratio=lo, thrust_max_ratio=hi)
    except ConfigError as err:
        raise ConfigError(f"{name}: {err.field}", err.reason) from err
    w = OMEGA_TAU / vehicle.attitude_time_constant_s
    att = task.flight.attitude
    attitude = AttitudeConfig(natural_frequency=(w, w, att.natural_frequency[2]),
                              damping=att.damping)
    flight = dataclasses.replace(task.flight, vehicle=params, attitude=attitude,
                                 inputs=InputConstraints(max_tilt_cmd=vehicle.max_tilt_cmd_rad))
    out = dataclasses.replace(task, flight=flight)
    try:
        build_task(out)
    except ConfigError as err:
        raise ConfigError(name, f"no tube exists for this vehicle: {err.field}: {err.reason}"
                          ) from err
    return out
