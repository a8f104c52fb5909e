"""LeRobot's per-feature statistics (meta/stats.json and the ``stats/`` columns of
meta/episodes): min, max, mean, std, count and the quantiles q01..q99, per episode and merged.

Each function returns arrays by statistic name plus ``_finite``, the number of rows that entered
(the weight when merging; not written).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)


def quantile_keys() -> list[str]:
    return [f"q{int(round(q * 100)):02d}" for q in QUANTILES]


def frame_stats(arr: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's per-feature statistics over frames: min, max, mean, std, count, q01..q99."""
    a = arr.astype(np.float64)
    if a.ndim == 1:
        a = a[:, None]
    rows = np.isfinite(a).all(axis=tuple(range(1, a.ndim)))
    finite = int(rows.sum())
    a = a[rows] if finite else np.zeros((1, *a.shape[1:]))  # NaN rows (tube timing) left out
    out = {"min": a.min(axis=0), "max": a.max(axis=0), "mean": a.mean(axis=0),
           "std": a.std(axis=0)}
    if arr.dtype.kind in "iub":  # integer features: min and max stay integers, as LeRobot's
        out["min"], out["max"] = out["min"].astype(np.int64), out["max"].astype(np.int64)
    for key, v in zip(quantile_keys(), np.quantile(a, QUANTILES, axis=0), strict=True):
        out[key] = v
    out["count"] = np.array([arr.shape[0]])
    out["_finite"] = np.array([finite])  # weight when merging; not written
    return out


def image_stats(images: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel statistics of uint8 images (n, C, H, W), scaled to [0, 1], shaped (C, 1, 1)
    as LeRobot stores them; exact, from each channel's 256-bin histogram."""
    values = np.arange(256) / 255.0
    per: dict[str, list[float]] = {k: [] for k in ("min", "max", "mean", "std",
                                                   *quantile_keys())}
    for c in range(images.shape[1]):
        hist = np.bincount(images[:, c].reshape(-1), minlength=256).astype(np.float64)
        total = hist.sum()
        mean = float(hist @ values / total)
        present = np.flatnonzero(hist)
        per["min"].append(values[present[0]])
        per["max"].append(values[present[-1]])
        per["mean"].append(mean)
        per["std"].append(float(np.sqrt(max(hist @ values**2 / total - mean**2, 0.0))))
        cum = np.cumsum(hist)
        for key, q in zip(quantile_keys(), QUANTILES, strict=True):
            pos = q * (total - 1)  # numpy's default (linear) quantile on the sorted pixels
            lo = values[np.searchsorted(cum, np.floor(pos), side="right")]
            hi = values[np.searchsorted(cum, np.ceil(pos), side="right")]
            per[key].append(lo + (pos - np.floor(pos)) * (hi - lo))
    out = {k: np.array(v).reshape(-1, 1, 1) for k, v in per.items()}
    out["count"] = np.array([images.shape[0]])
    out["_finite"] = np.array([images.shape[0]])
    return out


def merge_stats(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Combine per-episode statistics (exact for min/max/mean/std; quantiles count-weighted)."""
    w = np.array([float(p["_finite"][0]) for p in parts])
    total = max(w.sum(), 1.0)

    def wsum(key: str, f: Callable[[np.ndarray], np.ndarray] = lambda x: x) -> np.ndarray:
        return sum(wi * f(p[key]) for wi, p in zip(w, parts, strict=True)) / total

    mean = wsum("mean")
    var = wsum("std", np.square) + wsum("mean", np.square) - np.square(mean)
    used = [p for wi, p in zip(w, parts, strict=True) if wi > 0] or parts
    out = {"min": np.min([p["min"] for p in used], axis=0),
           "max": np.max([p["max"] for p in used], axis=0),
           "mean": mean, "std": np.sqrt(np.maximum(var, 0.0)),
           "count": np.array([sum(int(p["count"][0]) for p in parts)])}
    for k in quantile_keys():
        out[k] = wsum(k)
    return out
