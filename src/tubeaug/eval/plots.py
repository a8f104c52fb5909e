"""Figures people would rather see than read: trajectories (paper Fig. 6) and learning curves."""

from __future__ import annotations

from pathlib import Path
from typing import overload

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tubeaug.io import atomic_path  # noqa: E402


def save_figure(fig: plt.Figure, path: Path, formats: tuple[str, ...] = ("png",)) -> list[Path]:
    """Save ``fig`` as ``path`` with each suffix in ``formats`` (atomically) and close it."""
    path = Path(path)
    written = []
    for fmt in formats:
        target = path.with_suffix("." + fmt)
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=150, bbox_inches="tight")
        written.append(target)
    plt.close(fig)
    return written


@overload
def plot_trajectory(
    x: np.ndarray,
    x_des: np.ndarray,
    dt: float,
    lower: np.ndarray,
    upper: np.ndarray,
    title: str = "",
    wind: np.ndarray | None = None,
    path: None = None,
    formats: tuple[str, ...] = ("png",),
) -> plt.Figure: ...


@overload
def plot_trajectory(
    x: np.ndarray,
    x_des: np.ndarray,
    dt: float,
    lower: np.ndarray,
    upper: np.ndarray,
    title: str = "",
    wind: np.ndarray | None = None,
    *,
    path: Path,
    formats: tuple[str, ...] = ("png",),
) -> list[Path]: ...


def plot_trajectory(
    x: np.ndarray,
    x_des: np.ndarray,
    dt: float,
    lower: np.ndarray,
    upper: np.ndarray,
    title: str = "",
    wind: np.ndarray | None = None,
    path: Path | None = None,
    formats: tuple[str, ...] = ("png",),
) -> plt.Figure | list[Path]:
    """Top view (x-y with the walls) and speed over time of one episode, as the paper's Fig. 6.

    Args:
        x: flown linear states (T, 8), world frame.
        x_des: reference states (T, 8).
        dt: control period [s].
        lower, upper: position constraint box (first three entries used) [m].
        title: figure title.
        wind: optional wind force per control step (T, 3) or per state (T+1, 3) [N], drawn
            as arrows along the path.
        path: if given, the figure is saved there (suffix replaced per format) and closed.
        formats: file formats to write.

    Returns:
        The figure; with ``path``, the files written.
    """
    t = np.arange(len(x)) * dt
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1.6, 1]})
    ax0.plot(x_des[:, 0], x_des[:, 1], "k--", lw=1, label="reference")
    sc = ax0.scatter(x[:, 0], x[:, 1], c=np.linalg.norm(x[:, 3:6], axis=1), s=6, cmap="viridis",
                     label="flown")
    fig.colorbar(sc, ax=ax0, label="speed [m/s]")
    lo, hi = np.asarray(lower)[:2], np.asarray(upper)[:2]
    size = hi - lo
    ax0.add_patch(plt.Rectangle((float(lo[0]), float(lo[1])), float(size[0]), float(size[1]),
                                fill=False, ec="tab:red", lw=1.5))
    if wind is not None and len(wind) > 0:
        # wind is per control step (T) or per state (T + 1): arrows at the states they act on
        n = min(len(wind), len(x))
        k = slice(0, n, 10)
        ax0.quiver(x[k, 0], x[k, 1], wind[k, 0], wind[k, 1], color="tab:orange", alpha=0.6,
                   width=0.003, label="wind [N]")
    ax0.set_aspect("equal")
    ax0.set_xlabel("x [m]")
    ax0.set_ylabel("y [m]")
    ax0.set_title("top view (walls in red)")
    ax0.legend(loc="upper right", fontsize=7)
    for i, name in enumerate(("vx", "vy", "vz")):
        ax1.plot(t, x[:, 3 + i], lw=1, label=name)
        ax1.plot(t, x_des[:, 3 + i], "--", lw=0.8, color=f"C{i}")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("velocity [m/s] (dashed: reference)")
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    if path is not None:
        return save_figure(fig, path, formats)
    return fig
