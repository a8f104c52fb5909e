"""The report's figures: success rate against demonstrations (paper Fig. 4) and against training
time (Fig. 5), with 95 % confidence bands over seeds, and one trajectory with wind (Fig. 6)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.eval.pair import EpisodePair
from tubeaug.eval.plots import save_figure
from tubeaug.experiments.records import TRAJECTORY_FILE
from tubeaug.experiments.results import MethodResults
from tubeaug.learning.imitation.methods import Method

FORMATS = ("png", "svg")
PANELS = (("noise", "noise (sensing noise, model mismatch)"),
          ("wind", "noise+wind (also wind gusts)"))


def figure_curves(rows: list[dict[str, Any]], x_key: str, x_label: str, path: Path
                  ) -> list[Path]:
    """One panel per deployment domain: mean success [%] per method against ``x_key``, shaded
    95 % confidence band over seeds; logarithmic x (demonstrations range over two decades)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    methods = list(dict.fromkeys(r["method"] for r in rows))
    for ax, (key, title) in zip(axes, PANELS, strict=True):
        for i, name in enumerate(methods):
            mine = [r for r in rows if r["method"] == name]
            x = np.array([r[x_key] for r in mine], dtype=float)
            y = 100 * np.array([r[f"success_{key}"] for r in mine], dtype=float)
            lo = 100 * np.array([r[f"success_{key}_lo"] for r in mine], dtype=float)
            hi = 100 * np.array([r[f"success_{key}_hi"] for r in mine], dtype=float)
            style = "-" if Method.parse(name).augments else "--"
            ax.plot(x, y, style, marker="o", ms=3, color=f"C{i % 10}", label=name)
            ax.fill_between(x, np.clip(lo, 0, 100), np.clip(hi, 0, 100), color=f"C{i % 10}",
                            alpha=0.15, lw=0)
        ax.set_xscale("log")
        xs = sorted({float(r[x_key]) for r in rows if np.isfinite(float(r[x_key]))})
        if 0 < len(xs) <= 8 and x_key == "demonstrations":
            ax.set_xticks(xs)
        else:
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(title)
        ax.set_xlabel(x_label)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("success rate [%]")
    if methods:
        axes[1].legend(fontsize=7, loc="lower right")
    return save_figure(fig, path, FORMATS)


def figure_trajectory(results_dir: Path, best: MethodResults, out: Path, draw: bool = True
                      ) -> dict[str, Any] | None:
    """Fig. 6: the best method's policy on the first wind evaluation episode of its first
    finished seed (and the expert on the same episode). Returns what was plotted (with
    ``draw=False`` what would be, without drawing), or None."""
    for seed in sorted(best.finished):
        path = Path(results_dir) / best.name / f"seed_{seed}" / TRAJECTORY_FILE
        if not path.is_file():
            continue
        pair = EpisodePair.load(path)
        if draw:
            pair.plot(out / "figure_6", f"{best.name} (seed {seed})", FORMATS)
        return {"method": best.name, "seed": seed, "episode": pair.seed,
                "outcome": pair.outcome, "expert_outcome": pair.expert_outcome}
    return None
