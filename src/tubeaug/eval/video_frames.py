"""What an episode video shows (:class:`EpisodeFrames`, built from plain arrays by
:func:`episode_frames`) and how it is drawn and encoded (:class:`VideoOptions`); see
:mod:`tubeaug.eval.video`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.dynamics.state import NX
from tubeaug.errors import ConfigError, require
from tubeaug.sim.outcome import Outcome, StateConstraints
from tubeaug.vision.camera.pinhole import ImageSource
from tubeaug.vision.worlds.world import frozen_array


@dataclass(frozen=True, eq=False)
class EpisodeFrames:
    """What the video of one episode shows; T = number of control steps (T >= 0).

    All arrays are copied and made read-only. States are linear states
    [x, y, z (m, world frame, z up), vx, vy, vz (m/s), roll, pitch (rad)].

    Attributes:
        x: flown states (T+1, 8); x[0] the initial state. Non-finite entries (a diverged
            episode) are allowed and simply not drawn.
        x_des: reference states (T+1, 8), finite.
        images: onboard camera view at each state (T+1, H, W) uint8, white = nothing seen.
        dt: control period [s] (time of state k is k dt).
        lower: lower corner of the position constraint box (the walls, floor) (3,) [m].
        upper: upper corner (walls, ceiling) (3,) [m].
        wind: wind force applied during each step (T, 3) [N], world frame, or None.
        x_bar_plan: the MPC's nominal state plan at each step (T, N+1, 8), or None.
        tube_z: the tube's half-widths (8,), the box x_bar +- z around each plan point; needs
            ``x_bar_plan``. None draws the plan without a tube.
        outcome: how the episode ended, e.g. "SUCCESS", "WALL", "FLOOR"; "" writes none.
        end_step: the control step the episode ended at, 0..T (default T).
        title: who flies and where, e.g. "expert, noise+wind, seed 3".
    """

    x: np.ndarray
    x_des: np.ndarray
    images: np.ndarray
    dt: float
    lower: np.ndarray
    upper: np.ndarray
    wind: np.ndarray | None = None
    x_bar_plan: np.ndarray | None = None
    tube_z: np.ndarray | None = None
    outcome: str = ""
    end_step: int | None = None
    title: str = ""

    def __post_init__(self) -> None:
        x = frozen_array(self.x)
        require(x.ndim == 2 and x.shape[0] >= 1 and x.shape[1] == NX, "frames.x",
                f"must have shape (T+1, {NX}) with T+1 >= 1, got {x.shape}")
        n = x.shape[0]
        steps = n - 1
        x_des = frozen_array(self.x_des)
        require(x_des.shape == x.shape, "frames.x_des",
                f"must have the shape of x {x.shape}, got {x_des.shape}")
        require(bool(np.isfinite(x_des).all()), "frames.x_des", "must be finite")
        images = np.asarray(self.images)
        require(images.ndim == 3 and images.shape[1] > 0 and images.shape[2] > 0,
                "frames.images", f"must have shape (T+1, H, W), got {images.shape}")
        require(images.shape[0] == n, "frames.images",
                f"has {images.shape[0]} images for {n} states; one image per state")
        require(images.dtype == np.uint8, "frames.images",
                f"must be uint8 grey levels, got dtype {images.dtype}")
        dt = float(self.dt)
        require(np.isfinite(dt) and dt > 0, "frames.dt", f"must be positive, got {self.dt}")
        lower, upper = frozen_array(self.lower), frozen_array(self.upper)
        for name, a in (("frames.lower", lower), ("frames.upper", upper)):
            require(a.shape == (3,), name, f"must have 3 entries (x, y, z) [m], got {a.shape}")
            require(bool(np.isfinite(a).all()), name, "must be finite")
        require(bool((lower < upper).all()), "frames.upper",
                f"must exceed lower on every axis, got lower {lower} and upper {upper}")
        wind = None
        if self.wind is not None:
            wind = frozen_array(self.wind)
            require(wind.shape == (steps, 3), "frames.wind",
                    f"must have shape (T, 3) = ({steps}, 3), one force per step, "
                    f"got {wind.shape}")
            require(bool(np.isfinite(wind).all()), "frames.wind", "must be finite")
        plan = None
        if self.x_bar_plan is not None:
            plan = frozen_array(self.x_bar_plan)
            require(plan.ndim == 3 and plan.shape[0] == steps and plan.shape[1] >= 1
                    and plan.shape[2] == NX, "frames.x_bar_plan",
                    f"must have shape (T, N+1, {NX}) with T = {steps}, got {plan.shape}")
            require(bool(np.isfinite(plan).all()), "frames.x_bar_plan", "must be finite")
        tube = None
        if self.tube_z is not None:
            require(plan is not None, "frames.tube_z",
                    "the tube is drawn around the plan: give x_bar_plan too")
            tube = frozen_array(self.tube_z)
            require(tube.shape == (NX,), "frames.tube_z",
                    f"must have {NX} half-widths, got shape {tube.shape}")
            require(bool(np.isfinite(tube).all() and (tube >= 0).all()), "frames.tube_z",
                    "must be finite and non-negative")
        require(isinstance(self.outcome, str), "frames.outcome",
                f"must be a name such as 'SUCCESS', got {self.outcome!r}")
        require(isinstance(self.title, str), "frames.title", "must be a string")
        end = steps if self.end_step is None else self.end_step
        require(isinstance(end, int | np.integer) and 0 <= int(end) <= steps, "frames.end_step",
                f"must be an integer step in 0..{steps}, got {self.end_step!r}")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "x_des", x_des)
        object.__setattr__(self, "images", frozen_array(images, np.uint8))
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "wind", wind)
        object.__setattr__(self, "x_bar_plan", plan)
        object.__setattr__(self, "tube_z", tube)
        object.__setattr__(self, "end_step", int(end))

    @property
    def n_steps(self) -> int:
        """T, the number of control steps."""
        return int(self.x.shape[0]) - 1

    @property
    def image_size(self) -> tuple[int, int]:
        """(H, W) of the camera images [px]."""
        return int(self.images.shape[1]), int(self.images.shape[2])


def _as_images(images: object) -> np.ndarray:
    """Stack images as (T+1, H, W) uint8: accepts (T+1, 1, H, W) and floats in [0, 1]."""
    a = np.asarray(images if not isinstance(images, list | tuple) else np.stack(images))
    if a.ndim == 4 and a.shape[1] == 1:
        a = a[:, 0]
    if a.dtype != np.uint8:
        require(np.issubdtype(a.dtype, np.floating), "images",
                f"must be uint8 grey levels or floats in [0, 1], got dtype {a.dtype}")
        require(bool(np.isfinite(a).all() and (a >= 0).all() and (a <= 1).all()), "images",
                "floats must lie in [0, 1]")
        a = np.round(a * 255.0).astype(np.uint8)
    return a


def _outcome_name(outcome: object) -> str:
    """'SUCCESS', 'WALL', ... from an Outcome, its int code or its name."""
    if isinstance(outcome, str):
        return outcome
    try:
        return Outcome(int(outcome)).name  # type: ignore[call-overload]
    except (TypeError, ValueError) as err:
        raise ConfigError("outcome", f"not an outcome name or code: {outcome!r}") from err


def _half_widths(tube_z: object) -> np.ndarray:
    """Half-widths (n,) of a box given as half-widths or as an object with lower and upper."""
    if hasattr(tube_z, "lower") and hasattr(tube_z, "upper"):
        lo, hi = np.asarray(tube_z.lower, float), np.asarray(tube_z.upper, float)
        return np.maximum(np.abs(lo), np.abs(hi))
    return np.asarray(tube_z, dtype=float)


def episode_frames(
    x: np.ndarray,
    x_des: np.ndarray,
    dt: float,
    *,
    images: np.ndarray | Sequence[np.ndarray] | None = None,
    render: ImageSource | None = None,
    lower: np.ndarray | Sequence[float] | None = None,
    upper: np.ndarray | Sequence[float] | None = None,
    wind: np.ndarray | None = None,
    x_bar_plan: np.ndarray | None = None,
    tube_z: np.ndarray | object | None = None,
    outcome: object = "",
    end_step: int | None = None,
    title: str = "",
) -> EpisodeFrames:
    """An :class:`EpisodeFrames` from arrays as an episode's rollout produces them.

    Args:
        x: flown linear states (T+1, 8), world frame.
        x_des: reference states (T+1, 8).
        dt: control period [s].
        images: camera images, (T+1, H, W) or (T+1, 1, H, W), uint8 or floats in [0, 1], or a
            list of those per state. Give either ``images`` or ``render``.
        render: called once on the finite states of ``x`` (B, 8) to render their images
            (B, H, W) uint8; non-finite states (a diverged episode) get a white image.
        lower, upper: position constraint box (3,) [m], or a state box (8,) whose first three
            entries are used; default the flight environment's room.
        wind: wind force (T, 3) [N] per step, or (T+1, 3) per state (the last row dropped).
        x_bar_plan: the expert's nominal plans (T, N+1, 8).
        tube_z: tube half-widths (8,), or a box with ``lower``/``upper`` (e.g. the expert's
            ``Tube.z``), whose larger |corner| per axis is used.
        outcome: an ``Outcome``, its integer code or its name.
        end_step: the step the episode ended (default T).
        title: who flies and where.
    """
    x = np.asarray(x, dtype=float)
    require(x.ndim == 2 and x.shape[1:] == (NX,), "x",
            f"must have shape (T+1, {NX}), got {x.shape}")
    require((images is None) != (render is None), "images",
            "give exactly one of images (the camera views) and render (a function drawing them)")
    if render is not None:
        ok = np.isfinite(x).all(axis=1)
        seen = np.asarray(render(x[ok])) if ok.any() else None
        if seen is not None:
            require(seen.ndim == 3 and seen.shape[0] == int(ok.sum()) and seen.dtype == np.uint8,
                    "render", f"must return (B, H, W) uint8 images for B = {int(ok.sum())} "
                              f"states, got {seen.shape} {seen.dtype}")
            imgs = np.full((len(x), *seen.shape[1:]), 255, dtype=np.uint8)
            imgs[ok] = seen
        else:
            imgs = np.full((len(x), 1, 1), 255, dtype=np.uint8)
    else:
        imgs = _as_images(images)
    if lower is None or upper is None:
        box = StateConstraints()
        lower = box.position_lower if lower is None else lower
        upper = box.position_upper if upper is None else upper
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.ndim == 1 and lo.shape == hi.shape and len(lo) > 3:
        lo, hi = lo[:3], hi[:3]  # a state box: its position part
    if wind is not None:
        wind = np.asarray(wind, dtype=float)
        if wind.ndim == 2 and len(wind) == len(x):
            wind = wind[:-1]
    return EpisodeFrames(
        x=x, x_des=np.asarray(x_des, dtype=float), images=imgs, dt=dt,
        lower=lo, upper=hi, wind=wind,
        x_bar_plan=x_bar_plan, tube_z=None if tube_z is None else _half_widths(tube_z),
        outcome=_outcome_name(outcome), end_step=end_step, title=title)


@dataclass(frozen=True)
class VideoOptions:
    """How episode videos look and are encoded.

    Attributes:
        camera_scale: integer upscaling of the camera image (nearest neighbour).
        view_height: height of the top view panel [px].
        hold_s: how long the last frame (with the outcome) is held [s].
        stride: draw every ``stride``-th state (the last state is always drawn).
        wind_scale: length of the wind arrow per newton of horizontal force [m/N].
        crf: x264 constant rate factor (0 lossless .. 51; lower is better and larger).
        preset: x264 speed preset ("ultrafast" .. "veryslow").
        threads: encoder threads (0: as many as the encoder likes).
    """

    camera_scale: int = 4
    view_height: int = 384
    hold_s: float = 1.0
    stride: int = 1
    wind_scale: float = 0.5
    crf: int = 20
    preset: str = "veryfast"
    threads: int = 0

    def __post_init__(self) -> None:
        require(isinstance(self.camera_scale, int) and 1 <= self.camera_scale <= 16,
                "video.camera_scale", f"must be an integer in 1..16, got {self.camera_scale!r}")
        require(isinstance(self.view_height, int) and 160 <= self.view_height <= 2160,
                "video.view_height", f"must be an integer in 160..2160 px, got "
                                     f"{self.view_height!r}")
        require(np.isfinite(self.hold_s) and 0 <= self.hold_s <= 60, "video.hold_s",
                f"must be in [0, 60] s, got {self.hold_s}")
        require(isinstance(self.stride, int) and self.stride >= 1, "video.stride",
                f"must be a positive integer, got {self.stride!r}")
        require(np.isfinite(self.wind_scale) and self.wind_scale >= 0, "video.wind_scale",
                f"must be >= 0 m/N, got {self.wind_scale}")
        require(isinstance(self.crf, int) and 0 <= self.crf <= 51, "video.crf",
                f"must be an integer in 0..51, got {self.crf!r}")
        require(self.preset in _PRESETS, "video.preset",
                f"must be one of {', '.join(_PRESETS)}, got {self.preset!r}")
        require(isinstance(self.threads, int) and 0 <= self.threads <= 64, "video.threads",
                f"must be an integer in 0..64, got {self.threads!r}")


_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
            "slower", "veryslow")


