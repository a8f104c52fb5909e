"""Contact sheets along a reference: what the camera sees while flying it (``tubeaug render
--along-reference``; like the right half of the paper's Fig. 2).

The views come from :mod:`tubeaug.vision.sheets` (plain states in, images out); this module
chooses the states, evenly spaced in time along one lap of a trajectory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tubeaug.errors import require
from tubeaug.trajectories.base import Trajectory
from tubeaug.trajectories.lemniscate import Lemniscate
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.sheets import contact_sheet, render_views, save_png
from tubeaug.vision.worlds.world import World, WorldConfig


def reference_states(traj: Trajectory | None = None, n: int = 24, t0: float | None = None,
                     t1: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """n reference states (n, 8) and their times (n,) [s], evenly spaced along one lap.

    Defaults: the paper's figure-eight, from the end of its start ramp over one lap.
    """
    require(n > 0, "n", f"must be a positive number of views, got {n}")
    traj = traj if traj is not None else Lemniscate()
    if t0 is None:
        t0 = float(getattr(traj, "ramp", 0.0))
    if t1 is None:
        omega = getattr(traj, "omega", None)
        t1 = t0 + (2 * np.pi / omega if omega else float(traj.duration) - t0)
    times = np.linspace(t0, t1, n, endpoint=False)
    return traj.states(times), times


def render_along_reference(world: World | WorldConfig | Renderer | None = None,
                           traj: Trajectory | None = None, n: int = 24,
                           camera: CameraConfig | None = None
                           ) -> tuple[np.ndarray, list[str]]:
    """Views (n, H, W) uint8 along a reference and a label per view (time and position).

    Args:
        world: the world (or a WorldConfig, or an open Renderer to reuse).
        traj: a Trajectory (default: the paper's figure-eight, one lap after the ramp).
        n: number of views.
        camera: the camera (default CameraConfig()).
    """
    states, times = reference_states(traj, n)
    images = render_views(world, states, camera)
    labels = [f"t {t:4.1f} s  ({s[0]:+.1f}, {s[1]:+.1f}) m"
              for t, s in zip(times, states, strict=True)]
    return images, labels


def along_reference_sheet(out: str | Path, world: World | WorldConfig | None = None,
                          n: int = 24, camera: CameraConfig | None = None, cols: int = 6,
                          traj: Trajectory | None = None) -> Path:
    """Render views along a reference (default: the figure-eight) and write their contact sheet
    to ``out`` (PNG)."""
    images, labels = render_along_reference(world, traj=traj, n=n, camera=camera)
    return save_png(contact_sheet(images, labels, cols=cols), out)
