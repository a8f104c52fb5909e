"""Axis-aligned boxes and the expert's uncertainty sets W (process) and V (sensing).

The tube, the tightened constraints and the terminal set are all boxes, so every set operation
the expert needs (Minkowski sum, Pontryagin difference) is exact and per axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.errors import ConfigError, require


def _frozen(x: np.ndarray | Sequence[float]) -> np.ndarray:
    a = np.array(x, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Box:
    """The box {x : lower <= x <= upper} (n,). Units are those of the state it bounds.

    Attributes:
        lower: (n,) lower corner (may be -inf).
        upper: (n,) upper corner (may be +inf). ``lower > upper`` on an axis means empty.
    """

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        lo, hi = _frozen(self.lower), _frozen(self.upper)
        require(lo.ndim == 1 and lo.shape == hi.shape, "box",
                f"lower and upper must be 1-D of equal length, got {lo.shape} and {hi.shape}")
        require(not (np.isnan(lo).any() or np.isnan(hi).any()), "box", "NaN corner")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def symmetric(cls, half_width: np.ndarray | Sequence[float]) -> Box:
        """The box [-h, h]."""
        h = np.asarray(half_width, dtype=float)
        return cls(-h, h)

    @property
    def dim(self) -> int:
        return int(self.lower.shape[0])

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @property
    def half_width(self) -> np.ndarray:
        return 0.5 * (self.upper - self.lower)

    def is_empty(self) -> bool:
        return bool(np.any(self.lower > self.upper))

    def contains(self, x: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Membership of points x (..., n): bool array (...)."""
        x = np.asarray(x, dtype=float)
        return np.all((x >= self.lower - tol) & (x <= self.upper + tol), axis=-1)

    def minkowski(self, other: Box) -> Box:
        """self ⊕ other."""
        return Box(self.lower + other.lower, self.upper + other.upper)

    def pontryagin(self, other: Box) -> Box:
        """self ⊖ other = {c : c + b in self for all b in other} (may be empty)."""
        return Box(self.lower - other.lower, self.upper - other.upper)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n points (n, dim) uniform in the (bounded) box."""
        return rng.uniform(self.lower, self.upper, size=(n, self.dim))


def tighten(outer: Box, tube: Box, names: Sequence[str], field: str) -> Box:
    """outer ⊖ tube, raising ConfigError if the result is empty on some axis.

    Args:
        outer: constraint box (n,).
        tube: error box (n,) to subtract.
        names: (n,) axis names for the message.
        field: config field named in the error.
    """
    out = outer.pontryagin(tube)
    bad = np.flatnonzero(out.lower > out.upper)
    if bad.size:
        i = int(bad[0])
        tube_w = float(tube.upper[i] - tube.lower[i])
        box_w = float(outer.upper[i] - outer.lower[i])
        raise ConfigError(
            field,
            f"tightening empties the constraint on {names[i]}: the tube is {tube_w:.4g} wide, "
            f"the constraint [{outer.lower[i]:.4g}, {outer.upper[i]:.4g}] only {box_w:.4g}, "
            f"so the tube exceeds it by {tube_w - box_w:.4g}; shrink the tube (Q, R, W, V) "
            "or widen the constraint",
        )
    return out


@dataclass(frozen=True, eq=False)
class UncertaintySets:
    """Process set W = Bw {f : |f_j| <= f_max_j} and sensing set V = {v : |v_k| <= v_max_k}.

    Attributes:
        w_map: (n, n_f) Bw, a world-frame force [N] held over one period into the state.
        f_max: (n_f,) force bounds [N].
        v_max: (n_o,) measurement bounds (units of the measured state: m, m/s, rad).
    """

    w_map: np.ndarray
    f_max: np.ndarray
    v_max: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "w_map", _frozen(self.w_map))
        object.__setattr__(self, "f_max", _frozen(self.f_max))
        object.__setattr__(self, "v_max", _frozen(self.v_max))
        require(self.w_map.shape[1] == self.f_max.shape[0], "expert.w_fraction",
                "Bw columns and force bounds disagree")
        require(bool(np.all(self.f_max >= 0)), "expert.w_fraction", "force bounds must be >= 0")
        require(bool(np.all(self.v_max >= 0)), "noise.three_sigma", "sensing bounds must be >= 0")

    @property
    def v_box(self) -> Box:
        return Box.symmetric(self.v_max)

    @property
    def eps_max(self) -> np.ndarray:
        """(n_f + n_o,) half-widths of the stacked generator box eps = [f; v]."""
        return np.concatenate([self.f_max, self.v_max])


def paper_uncertainty(w_map: np.ndarray, weight: float, w_fraction: float,
                      v_bound: Sequence[float]) -> UncertaintySets:
    """W: force box ||f||_inf <= w_fraction * m g [N] through Bw; V: the 3-sigma sensing box."""
    require(w_fraction >= 0, "expert.w_fraction", f"must be >= 0, got {w_fraction}")
    n_f = w_map.shape[1]
    return UncertaintySets(w_map=w_map, f_max=np.full(n_f, w_fraction * weight),
                           v_max=np.asarray(v_bound, dtype=float))
