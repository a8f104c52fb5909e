"""Input and output normalisation of the policies, stored as buffers beside the weights.

Statistics are computed once from the training data (:meth:`PolicyDataset.statistics`) and kept
for the life of a policy: incremental training on new data keeps the old statistics, so the
function the weights encode does not shift underneath them.

Layout: the image has one scalar mean/std (grey levels 0..255); o_other (5), u (3) and the state
(8) are per component; the reference window (N+1, 8) is normalised per state component, shared
by all N+1 window positions, so the window's shape in time is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import require
from tubeaug.learning.data.records import N_OTHER


@dataclass(frozen=True, eq=False)
class NormStats:
    """Means and standard deviations of the training data (raw, before any floor).

    Attributes:
        image_mean, image_std: grey level statistics over all pixels [0..255].
        other_mean, other_std: (5,) of o_other [m/s, rad].
        reference_mean, reference_std: (8,) per state component over all window positions.
        u_mean, u_std: (3,) of the labels [rad, rad, m/s^2].
        state_mean, state_std: (8,) of the state (auxiliary target; state-policy input).
        count: number of samples they were computed from.
    """

    image_mean: float
    image_std: float
    other_mean: np.ndarray
    other_std: np.ndarray
    reference_mean: np.ndarray
    reference_std: np.ndarray
    u_mean: np.ndarray
    u_std: np.ndarray
    state_mean: np.ndarray
    state_std: np.ndarray
    count: int

    def __post_init__(self) -> None:
        sizes = {"other": N_OTHER, "reference": NX, "u": NU, "state": NX}
        for name, n in sizes.items():
            for kind in ("mean", "std"):
                arr = np.asarray(getattr(self, f"{name}_{kind}"), dtype=np.float64)
                require(arr.shape == (n,), f"stats.{name}_{kind}", f"must have shape ({n},)")
                require(bool(np.isfinite(arr).all()), f"stats.{name}_{kind}", "must be finite")
                object.__setattr__(self, f"{name}_{kind}", arr)
        require(self.count > 0, "stats.count", "statistics of an empty dataset")
        require(bool(np.isfinite([self.image_mean, self.image_std]).all()), "stats.image",
                "must be finite")


class _Affine(nn.Module):
    """y = (x - mean) / std and back, with buffers (saved in the state dict)."""

    # Buffers, registered in __init__ (declared here: nn.Module's __getattr__ is untyped).
    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, shape: tuple[int, ...], std: float = 1.0) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape))
        self.register_buffer("std", torch.full(shape, std))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std

    def denormalize(self, y: torch.Tensor) -> torch.Tensor:
        return y * self.std + self.mean

    def set(self, mean: np.ndarray | float, std: np.ndarray | float, floor: float) -> None:
        m = torch.as_tensor(np.asarray(mean, dtype=np.float32)).reshape(self.mean.shape)
        s = torch.as_tensor(np.maximum(np.asarray(std, dtype=np.float64), floor).astype(np.float32))
        self.mean.copy_(m)
        self.std.copy_(s.reshape(self.std.shape))


class Normalizer(nn.Module):
    """All normalisation buffers of a policy; ``fitted`` tells whether stats were set."""

    fitted: torch.Tensor  # a buffer, registered in __init__

    def __init__(self) -> None:
        super().__init__()
        self.image = _Affine((), std=255.0)
        self.other = _Affine((N_OTHER,))
        self.reference = _Affine((NX,))
        self.u = _Affine((NU,))
        self.state = _Affine((NX,))
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))

    @property
    def is_fitted(self) -> bool:
        """Whether :meth:`fit` has been called (or fitted buffers were loaded)."""
        return bool(self.fitted)

    @torch.no_grad()
    def fit(self, stats: NormStats, min_std: float, image_min_std: float) -> None:
        """Set every buffer from ``stats``, flooring each std (a constant input stays finite)."""
        self.image.set(stats.image_mean, stats.image_std, image_min_std)
        self.other.set(stats.other_mean, stats.other_std, min_std)
        self.reference.set(stats.reference_mean, stats.reference_std, min_std)
        self.u.set(stats.u_mean, stats.u_std, min_std)
        self.state.set(stats.state_mean, stats.state_std, min_std)
        self.fitted.fill_(True)
