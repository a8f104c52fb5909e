"""A simulated flight as a flight log: what a vehicle's recorder would have written.

The expert flies one episode of the task in the simulated true room (:func:`tubeaug.eval.
expert.fly_expert`); the log then holds

* odometry at ``odometry_hz`` (100 Hz): at the control steps exactly the measurements o the
  expert acted on (so the offline replay of :mod:`tubeaug.flight.labels` gives back the flown
  expert's labels), between them the true state (position by cubic Hermite interpolation with
  the velocities, velocity and tilt linearly) plus fresh noise of the flight's noise model; in
  ENU/FLU (:func:`tubeaug.flight.frames.linear_to_odometry`);
* the vehicle camera's raw frames at ``camera_hz`` (30 Hz), filmed through its camera model at
  the interpolated true states (exposure loop and noise at the camera's own rate), with the
  camera's ``camera_info``;
* the commands applied and the wind force at the control steps, and optionally the expert's
  plan (x_bar_0, u_bar_0).

With a ``pilot`` (e.g. a trained policy's :class:`~tubeaug.learning.deployment.agents.
PolicyAgent`) the pilot flies instead, seeing the camera's policy view at the control rate as in
any evaluation (a replayed flight); its log has no plan (no expert planned it).

Stamps start at :data:`EPOCH_NS` (the control step 0 is the first estimate).
"""

from __future__ import annotations

import numpy as np

from tubeaug.agent import Agent
from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.eval.expert import fly_expert
from tubeaug.flight.frames import linear_to_odometry
from tubeaug.flight.log import FlightLog, Stream
from tubeaug.sim.flight import episode_rng
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.onboard.camera import CameraSession
from tubeaug.vision.worlds.world import WorldConfig

EPOCH_NS = 1_767_225_600 * 1_000_000_000  # 2026-01-01T00:00:00Z
#: the random stream of the odometry's noise between control steps (with the episode seed)
STREAM_ODOMETRY = 0x0D0
SUBFRAMES = 2


def interpolate(x: np.ndarray, dt: float, t: np.ndarray) -> np.ndarray:
    """States (len(t), 8) at times ``t`` [s] of states x (T + 1, 8) at the control steps:
    position by cubic Hermite with the velocities, velocity and tilt linearly."""
    k = np.clip(np.floor(t / dt + 1e-9).astype(int), 0, len(x) - 2)
    s = (t - k * dt) / dt
    a, b = x[k], x[k + 1]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    out = a + (b - a) * s[:, None]
    out[:, 0:3] = (h00[:, None] * a[:, 0:3] + h10[:, None] * dt * a[:, 3:6]
                   + h01[:, None] * b[:, 0:3] + h11[:, None] * dt * b[:, 3:6])
    return out


def simulated_log(task: Task, world: WorldConfig, camera: CameraModel, policy: CameraConfig,
                  domain: str = "noise", seed: int = 0, steps: int | None = None,
                  camera_hz: float = 30.0, odometry_hz: float = 100.0, plan: bool = False,
                  pilot: Agent | None = None) -> FlightLog:
    """The log of the expert's episode ``seed`` in ``domain`` (see the module docstring).

    Args:
        steps: control steps kept (None: the whole episode).
        plan: also log the expert's plan (refused with a ``pilot``).
        pilot: who flies (None: the expert).
    """
    require(camera_hz > 0 and odometry_hz > 0, "camera_hz", "rates must be positive")
    dt = task.flight.dt
    per = odometry_hz * dt
    require(abs(per - round(per)) < 1e-9 and round(per) >= 1, "odometry_hz",
            f"must be a whole multiple of the control rate {1 / dt:g} Hz, got {odometry_hz}")
    require(pilot is None or not plan, "plan", "a pilot's flight has no expert plan to log")
    if pilot is None:
        flown = fly_expert(task, domain, [seed])[0]
        ep, rec = flown.episode, flown.record
    else:
        with CameraSession(world, camera, policy, dt, subframes=SUBFRAMES) as seen:
            ep, rec = task.fly([pilot], [seed], domain, render=seen.source)[0], None
    n = ep.n_steps if steps is None else min(steps, ep.n_steps)
    x = ep.x[:n + 1]
    span = (n - 1) * dt  # the last control step's time
    every = int(round(per))
    t_odo = np.arange(0, (n - 1) * every + 1) / odometry_hz
    odo = interpolate(x, dt, t_odo)
    rng = episode_rng(seed, STREAM_ODOMETRY)
    odo += task.flight.noise.sample(rng, len(odo))
    odo[::every] = ep.o[:n]
    t_img = np.arange(0, int(np.floor(span * camera_hz + 1e-9)) + 1) / camera_hz
    with CameraSession(world, camera, policy, 1.0 / camera_hz, subframes=SUBFRAMES) as session:
        assert session.onboard is not None
        frames, _ = session.onboard.film(interpolate(x, dt, t_img), seed)
    pos, quat, v_body = linear_to_odometry(odo)
    odometry = np.concatenate([pos, quat, v_body, np.zeros((len(odo), 3))], axis=1)
    ctrl_ns = EPOCH_NS + np.rint(np.arange(n) * dt * 1e9).astype(np.int64)
    return FlightLog(
        frames=frames, frame_stamps_ns=EPOCH_NS + np.rint(t_img * 1e9).astype(np.int64),
        lens=camera.lens, odometry=odometry,
        odometry_stamps_ns=EPOCH_NS + np.rint(t_odo * 1e9).astype(np.int64),
        plan=Stream(ctrl_ns, np.concatenate([rec.x_bar0[:n], rec.u_bar0[:n]], axis=1))
        if plan and rec is not None else None,
        command=Stream(ctrl_ns, ep.u[:n]), wind=Stream(ctrl_ns, ep.wind[:n]), encoding="mono8")
