"""Typed, frozen records of expert demonstrations and of tube-augmented training samples.

Frames and units follow :mod:`tubeaug.dynamics.state`: positions in the world frame I (z up) [m],
velocities in I [m/s], roll and pitch ZYX Euler angles [rad], commands
u = [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2, collective acceleration minus g)].
Images are the downward camera's grayscale views, uint8, channel-first (1, H, W).

Both records validate themselves in ``__post_init__`` (shapes, lengths, dtypes, finiteness) and
raise :class:`~tubeaug.errors.ConfigError` naming the field. Numeric arrays are stored read-only:
float64 in a :class:`Demonstration` (exact expert data, small), float32 in
:class:`AugmentedSamples` (large, what the network consumes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tubeaug.dynamics.state import NU, NX, OTHER_INDEX
from tubeaug.errors import require

N_OTHER = len(OTHER_INDEX)  # o_other = [v (3), roll, pitch]


def _as_float(name: str, value: object, dtype: type[np.floating],
              shape: tuple[int | None, ...]) -> np.ndarray:
    """Read-only float array of ``dtype`` after checking kind, rank, fixed sizes and finiteness."""
    arr = np.asarray(value)
    require(arr.dtype.kind in "fiu", name, f"must be a real numeric array, got dtype {arr.dtype}")
    require(arr.ndim == len(shape), name, f"must have shape {_fmt(shape)}, got {arr.shape}")
    for got, want in zip(arr.shape, shape, strict=True):
        require(want is None or got == want, name,
                f"must have shape {_fmt(shape)}, got {arr.shape}")
    out: np.ndarray = np.array(arr, dtype=dtype, copy=True)
    require(bool(np.isfinite(out).all()), name, "contains NaN or infinite values")
    out.flags.writeable = False
    return out


def _as_image(name: str, value: object, length: int) -> np.ndarray | None:
    """Read-only uint8 image stack (length, 1, H, W), or None."""
    if value is None:
        return None
    arr = np.asarray(value)
    require(arr.dtype == np.uint8, name, f"must be uint8 grayscale, got dtype {arr.dtype}")
    require(arr.ndim == 4 and arr.shape[1] == 1, name,
            f"must have shape (T, 1, H, W), got {arr.shape}")
    require(arr.shape[0] == length, name, f"has {arr.shape[0]} images for {length} steps")
    require(arr.shape[2] > 0 and arr.shape[3] > 0, name, f"empty images, shape {arr.shape}")
    out = np.array(arr, copy=True)
    out.flags.writeable = False
    return out


def _fmt(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("T" if s is None else str(s) for s in shape) + ")"


def _length(name: str, value: object) -> int:
    arr = np.asarray(value)
    require(arr.ndim >= 1 and arr.shape[0] > 0, name, "must hold at least one step")
    return int(arr.shape[0])


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One closed-loop episode of the expert (or, for DAgger, of the learner labelled by it).

    Step t = 0..T-1 holds what the expert saw and decided at control time t Ts.

    Attributes:
        other: (T, 5) noisy o_other = [v (world, m/s), roll, pitch (rad)] as measured.
        reference: (T, N+1, 8) reference window X_des_t, world frame, absolute.
        u: (T, 3) expert command u_t = u_bar + K (x_hat - x_bar): the imitation label.
        x_hat: (T, 8) the expert observer's state estimate (auxiliary target).
        x_bar: (T, 8) first nominal MPC state x_bar*_0 (the tube's centre).
        u_bar: (T, 3) first nominal MPC input u_bar*_0.
        x: (T, 8) true linear state [p, v, roll, pitch] of the simulator.
        timing_ms: (T,) expert computation time per step [ms].
        seed: the episode's seed (initial state, noise, wind).
        domain: the domain it was collected in, e.g. "noise" or "noise+wind".
        image: (T, 1, H, W) uint8 camera images, or None for state-only (SA) data.
    """

    other: np.ndarray
    reference: np.ndarray
    u: np.ndarray
    x_hat: np.ndarray
    x_bar: np.ndarray
    u_bar: np.ndarray
    x: np.ndarray
    timing_ms: np.ndarray
    seed: int
    domain: str
    image: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = _length("demonstration.u", self.u)
        ref = np.asarray(self.reference)
        require(ref.ndim == 3 and ref.shape[1] >= 2, "demonstration.reference",
                f"must have shape (T, N+1, 8), got {ref.shape}")
        window = int(ref.shape[1])
        fields = {
            "other": (n, N_OTHER), "reference": (n, window, NX), "u": (n, NU),
            "x_hat": (n, NX), "x_bar": (n, NX), "u_bar": (n, NU), "x": (n, NX),
            "timing_ms": (n,),
        }
        for name, shape in fields.items():
            arr = _as_float(f"demonstration.{name}", getattr(self, name), np.float64, shape)
            object.__setattr__(self, name, arr)
        require(bool((self.timing_ms >= 0).all()), "demonstration.timing_ms", "must be >= 0")
        object.__setattr__(self, "image", _as_image("demonstration.image", self.image, n))
        require(isinstance(self.seed, int | np.integer), "demonstration.seed",
                f"must be an integer, got {type(self.seed).__name__}")
        object.__setattr__(self, "seed", int(self.seed))
        require(isinstance(self.domain, str) and bool(self.domain), "demonstration.domain",
                "must be a non-empty string such as 'noise'")

    def __len__(self) -> int:
        return int(self.u.shape[0])

    @property
    def has_image(self) -> bool:
        """Whether camera images are stored."""
        return self.image is not None


@dataclass(frozen=True, eq=False)
class AugmentedSamples:
    """M training samples, e.g. states drawn inside the tube around a demonstration's steps.

    Attributes:
        other: (M, 5) o_other = [v, roll, pitch]; noise-free S C x+ for tube samples.
        reference: (M, N+1, 8) reference window of the source step, world frame.
        u: (M, 3) label, u+ = u_bar*_t + K (x+ - x_bar*_t) clipped to U (the ancillary law;
            or the expert's own command from x+, ``AugmentConfig.label``).
        x_target: (M, 8) auxiliary target (x+ for tube samples); input of the state policy.
        source_step: (M,) index t of the demonstration step each sample was drawn around.
        image: (M, 1, H, W) uint8 rendered views of x+, or None for SA.
        seed: seed of the augmentation's random generator, or None if unknown.
    """

    other: np.ndarray
    reference: np.ndarray
    u: np.ndarray
    x_target: np.ndarray
    source_step: np.ndarray
    image: np.ndarray | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        m = _length("samples.u", self.u)
        ref = np.asarray(self.reference)
        require(ref.ndim == 3 and ref.shape[1] >= 2, "samples.reference",
                f"must have shape (M, N+1, 8), got {ref.shape}")
        fields = {"other": (m, N_OTHER), "reference": (m, int(ref.shape[1]), NX), "u": (m, NU),
                  "x_target": (m, NX)}
        for name, shape in fields.items():
            object.__setattr__(self, name,
                               _as_float(f"samples.{name}", getattr(self, name), np.float32, shape))
        step = np.asarray(self.source_step)
        require(step.dtype.kind in "iu", "samples.source_step",
                f"must be integer step indices, got dtype {step.dtype}")
        require(step.shape == (m,), "samples.source_step",
                f"must have shape ({m},), got {step.shape}")
        require(bool((step >= 0).all()), "samples.source_step", "step indices must be >= 0")
        step = step.astype(np.int64)
        step.flags.writeable = False
        object.__setattr__(self, "source_step", step)
        object.__setattr__(self, "image", _as_image("samples.image", self.image, m))
        if self.seed is not None:
            require(isinstance(self.seed, int | np.integer), "samples.seed",
                    "must be an int or None")
            object.__setattr__(self, "seed", int(self.seed))

    def __len__(self) -> int:
        return int(self.u.shape[0])

    @property
    def has_image(self) -> bool:
        """Whether rendered images are stored."""
        return self.image is not None

