"""Physical parameters of the simulated multirotor (defaults from the authors' 1.3 kg hexarotor)."""

from __future__ import annotations

from dataclasses import dataclass

from tubeaug.errors import require


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body, drag and actuation parameters. SI units throughout.

    Attributes:
        mass: vehicle mass [kg].
        gravity: gravitational acceleration [m/s^2], world z points up.
        inertia: principal moments of inertia (Ixx, Iyy, Izz) [kg m^2], body frame.
        drag_linear: c1 in F = -(c1 |v_rel| + c2 |v_rel|^2) v_rel/|v_rel| [N s/m].
        drag_quadratic: c2 in the same law [N s^2/m^2].
        thrust_min_ratio: minimum collective thrust as a fraction of the weight m g.
        thrust_max_ratio: maximum collective thrust as a fraction of the weight m g.
    """

    mass: float = 1.3
    gravity: float = 9.81
    inertia: tuple[float, float, float] = (0.0082, 0.0082, 0.0126)
    drag_linear: float = 0.1
    drag_quadratic: float = 0.01
    thrust_min_ratio: float = 0.3
    thrust_max_ratio: float = 2.0

    def __post_init__(self) -> None:
        require(self.mass > 0, "vehicle.mass", f"must be positive, got {self.mass}")
        require(self.gravity > 0, "vehicle.gravity", f"must be positive, got {self.gravity}")
        require(len(self.inertia) == 3, "vehicle.inertia", "must have three principal moments")
        require(all(i > 0 for i in self.inertia), "vehicle.inertia",
                f"all moments must be positive, got {self.inertia}")
        require(self.drag_linear >= 0, "vehicle.drag_linear", "must be >= 0")
        require(self.drag_quadratic >= 0, "vehicle.drag_quadratic", "must be >= 0")
        require(0 <= self.thrust_min_ratio < 1.0, "vehicle.thrust_min_ratio",
                f"must lie in [0, 1) so that hover is reachable, got {self.thrust_min_ratio}")
        require(self.thrust_max_ratio > 1.0, "vehicle.thrust_max_ratio",
                f"must exceed 1 so that hover is reachable, got {self.thrust_max_ratio}")

    @property
    def weight(self) -> float:
        """m g [N]."""
        return self.mass * self.gravity
