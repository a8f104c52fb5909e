"""Actions of an export scaled by the input box U into [-0.95, 0.95], and back.

Both exports store ``action`` as ``a = m (2 (u - lower) / (upper - lower) - 1)`` per component
of u = [roll_cmd, pitch_cmd, thrust_cmd], with (lower, upper) the input box U of the vehicle the
data was collected with (what the expert clips its commands to) and the margin
m = :data:`MARGIN` (0.95): U maps to [-m, m], strictly inside (-1, 1), so that a policy ending
in ``tanh`` (robomimic's BC actor) can output every label, including the commands the expert
clipped to U's faces (5.7-9.3 % of the tube labels per component sit there), which a map onto
[-1, 1] put at +-1, where ``tanh`` only tends. The box, the margin and the formulas are recorded
in the export's metadata (LeRobot: ``meta/tubeaug.json``; robomimic: ``data.attrs["tubeaug"]``,
both under ``"actions"``); :func:`to_command` undoes the scaling for a model's output:

    u = lower + (a / m + 1) (upper - lower) / 2

(exports written before the margin record none and were scaled with m = 1, which
:func:`to_command` assumes for them). ``actions="raw"`` keeps the commands in their units (then
``"actions"`` says ``"raw"``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.state import INPUT_NAMES
from tubeaug.errors import ConfigError, require
from tubeaug.sim.outcome import InputConstraints

MODES = ("normalized", "raw")
#: U maps to [-MARGIN, MARGIN]: reachable by tanh (atanh(0.95) = 1.83, slope 0.0975 there)
MARGIN = 0.95
#: slack when checking that stored commands lie in U (float32 rounding of float64 bounds)
TOLERANCE = 1e-5


@dataclass(frozen=True)
class ActionBox:
    """The input box U = [lower, upper] (3,) used to scale actions, where it came from, and the
    margin m: U maps to [-m, m]."""

    lower: np.ndarray
    upper: np.ndarray
    origin: str
    margin: float = MARGIN

    def __post_init__(self) -> None:
        require(self.lower.shape == self.upper.shape == (len(INPUT_NAMES),), "actions.box",
                f"needs {len(INPUT_NAMES)} lower and upper bounds")
        require(bool(np.all(self.upper > self.lower)), "actions.box",
                f"upper {self.upper.tolist()} must exceed lower {self.lower.tolist()}")
        require(0.0 < self.margin <= 1.0, "actions.margin",
                f"must be in (0, 1], got {self.margin!r}")

    def normalize(self, u: np.ndarray) -> np.ndarray:
        """Commands (..., 3) -> actions in [-m, m] (float64)."""
        unit = 2.0 * (np.asarray(u, np.float64) - self.lower) / (self.upper - self.lower) - 1.0
        return self.margin * unit

    def denormalize(self, a: np.ndarray) -> np.ndarray:
        """Actions (..., 3) in [-m, m] -> commands [roll_cmd, pitch_cmd, thrust_cmd]."""
        unit = np.asarray(a, np.float64) / self.margin
        return self.lower + (unit + 1.0) * (self.upper - self.lower) / 2.0

    def metadata(self) -> dict[str, Any]:
        return {"mode": "normalized", "names": list(INPUT_NAMES),
                "lower": self.lower.tolist(), "upper": self.upper.tolist(),
                "margin": self.margin, "origin": self.origin,
                "normalize": "a = margin * (2 * (u - lower) / (upper - lower) - 1)",
                "denormalize": "u = lower + (a / margin + 1) * (upper - lower) / 2"}


def box_of(config: dict[str, Any]) -> ActionBox:
    """U for a dataset: its config's ``u_lower``/``u_upper`` where it records them, else the
    input box of the default vehicle (:class:`tubeaug.sim.outcome.InputConstraints`), which is
    what tubeaug's expert clips its commands to."""
    lo, hi = config.get("u_lower"), config.get("u_upper")
    if lo is not None and hi is not None:
        return ActionBox(np.asarray(lo, np.float64), np.asarray(hi, np.float64),
                         "dataset config u_lower/u_upper")
    lower, upper = InputConstraints().as_box(VehicleParams())
    return ActionBox(np.asarray(lower, np.float64), np.asarray(upper, np.float64),
                     "default vehicle input box (tubeaug.sim.outcome.InputConstraints)")


def check_fits(box: ActionBox, u: np.ndarray, where: str) -> None:
    """Refuse commands outside U (one ConfigError naming ``where`` and the worst row)."""
    u = np.asarray(u, np.float64)
    out = (u < box.lower - TOLERANCE) | (u > box.upper + TOLERANCE)
    if bool(out.any()):
        rows = np.flatnonzero(out.any(axis=1))
        raise ConfigError(where, f"{rows.size} of {len(u)} actions lie outside the input box U "
                                 f"(lower {box.lower.tolist()}, upper {box.upper.tolist()}), "
                                 f"e.g. {u[rows[0]].tolist()}: they cannot be scaled to "
                                 f"[-{box.margin}, {box.margin}]; "
                                 "export them with --actions raw")


def read_metadata(export: str | Path) -> dict[str, Any]:
    """The ``"actions"`` entry of an export: a LeRobot folder, a robomimic folder or its
    ``dataset.hdf5``."""
    path = Path(export)
    if (path / "meta/tubeaug.json").is_file():
        meta = json.loads((path / "meta/tubeaug.json").read_text())
    else:
        file = path / "dataset.hdf5" if path.is_dir() else path
        require(file.is_file(), str(export), "not a tubeaug LeRobot or robomimic export")
        with h5py.File(file, "r") as f:
            meta = json.loads(f["data"].attrs["tubeaug"])
    actions = meta.get("actions")
    require(isinstance(actions, dict), str(export), "the export records no action scaling")
    return dict(actions)


def to_command(a: np.ndarray, export: str | Path | dict[str, Any]) -> np.ndarray:
    """A model's output ``a`` (..., 3), trained on an export, as commands
    [roll_cmd, pitch_cmd, thrust_cmd] in their units (float64).

    Args:
        a: actions as stored in the export (in [-m, m] unless it was written with raw
            actions).
        export: the export (LeRobot folder, robomimic folder or file) or its ``"actions"``
            metadata.
    """
    meta = export if isinstance(export, dict) else read_metadata(export)
    if meta.get("mode") == "raw":
        return np.asarray(a, np.float64)
    box = ActionBox(np.asarray(meta["lower"], np.float64), np.asarray(meta["upper"], np.float64),
                    str(meta.get("origin", "")), float(meta.get("margin", 1.0)))
    return box.denormalize(a)
