"""Where the main job's tube samples lie, and what the expert itself would command there.

The learn job's demonstration (noise domain, method seed 0, round 0) is flown by the expert;
its tube samples are drawn as the quick main job draws them (S per step, augmentation seed 0,
``--scale`` times the sampling tube's section) and labelled twice: by the ancillary law about
the demonstration's tube centre, and by the expert's own QP from each sample
(``run.tube_label: expert``). Printed:

* the share of samples outside the tube (|x+ - x_bar| beyond the tube's half-width), per state
  component and in any component: there the ancillary label is an extrapolation;
* the gap between the two labels, and the share of samples where they differ;
* the samples whose QP failed (labelled by the expert's fallback plan);
* the cost per label of each (median over ``--timed`` single samples; the ancillary law also
  vectorised over the whole demonstration).

Run::

    python examples/tube_labels.py --samples 100 --scale 1.5
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from tubeaug.dynamics.state import INPUT_NAMES, STATE_NAMES
from tubeaug.envs.task import build_task
from tubeaug.experiments.rounds import collection_seeds
from tubeaug.learning.imitation.augment import AugmentConfig, TubeLaw, tube_augment
from tubeaug.learning.imitation.collect import collect
from tubeaug.learning.imitation.expert_labels import ExpertLabeller
from tubeaug.tables import markdown_table


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=100, help="S, tube samples per step")
    p.add_argument("--scale", type=float, default=1.5, help="run.tube_scale")
    p.add_argument("--timed", type=int, default=500, help="single samples timed per label")
    args = p.parse_args(argv)
    if args.samples < 1 or args.scale <= 0 or args.timed < 1:
        p.error("--samples and --timed must be >= 1 and --scale > 0")
    return args


def share(mask: np.ndarray) -> str:
    """The share of True in ``mask`` as a percentage ("-" when empty)."""
    return f"{100 * mask.mean():.1f} %" if mask.size else "-"


def median_time_s(fn: Callable[[int], object], n: int) -> float:
    """Median wall time of ``fn(i)`` over i = 0..n-1 [s]."""
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        times[i] = time.perf_counter() - t0
    return float(np.median(times))


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    task = build_task()
    demo = collect(task, "noise", collection_seeds(0, 0, 1))[0][0]
    labeller = ExpertLabeller(task.new_expert())
    law = TubeLaw.of_design(task.design, labeller)
    cfg = AugmentConfig(samples_per_step=args.samples, seed=0, tube_scale=args.scale)
    ancillary = tube_augment(demo, law, cfg)
    t0 = time.perf_counter()
    expert = tube_augment(demo, law, AugmentConfig(samples_per_step=args.samples, seed=0,
                                                   tube_scale=args.scale, label="expert"))
    expert_s = time.perf_counter() - t0
    x, t = ancillary.x_target.astype(float), ancillary.source_step
    out = np.abs(x - demo.x_bar[t]) > law.z_upper
    print(f"{len(x)} samples ({len(demo)} steps x {args.samples}) in {args.scale:g} Z")
    print(markdown_table(["", *STATE_NAMES, "any"],
                         [["outside Z", *(f"{100 * f:.1f} %" for f in out.mean(0)),
                           f"{100 * out.any(1).mean():.1f} %"]]))
    gap = np.abs(expert.u.astype(float) - ancillary.u)
    differ = gap.max(1) > 1e-5
    print(markdown_table(["|expert - ancillary|", *INPUT_NAMES],
                         [["median", *(f"{g:.4f}" for g in np.median(gap, 0))],
                          ["95th percentile", *(f"{g:.4f}" for g in np.percentile(gap, 95, 0))],
                          ["max", *(f"{g:.4f}" for g in gap.max(0))]]))
    print(f"labels differ (> 1e-5) for {share(differ)} of the samples "
          f"({share(differ[out.any(1)])} of those outside Z, "
          f"{share(differ[~out.any(1)])} of those inside)")
    print(labeller.stats.summary() + f"; whole demonstration {expert_s:.2f} s")
    n = min(args.timed, len(x))
    x_bar, u_bar = demo.x_bar[t], demo.u_bar[t]
    t_exp = median_time_s(lambda i: labeller.label(demo, int(t[i]), x[i:i + 1]), n)
    t_anc = median_time_s(lambda i: law.label(x[i], x_bar[i], u_bar[i]), n)
    t0 = time.perf_counter()
    law.label(x, x_bar, u_bar)
    t_vec = (time.perf_counter() - t0) / len(x)
    print(f"cost per label, median of {n}: expert {1e6 * t_exp:.1f} us, ancillary "
          f"{1e6 * t_anc:.1f} us ({1e6 * t_vec:.3f} us vectorised over {len(x)})")


if __name__ == "__main__":
    main()
