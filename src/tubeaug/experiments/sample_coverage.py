"""``tubeaug sample-coverage``: how much of the flown states lie in the region VSA sampled.

Tube-guided augmentation draws its states around ONE demonstration: x+ ~ U(x_bar*_t + s Z),
with x_bar*_t the demonstration's nominal state at step t, Z the sampling tube's section and s
``RunConfig.tube_scale`` (1: the tube itself). A visuomotor network does not extrapolate beyond
the images it was trained on, so what matters for it is whether the states of the flights it
will fly lie in that region. Here the expert flies the demonstration (the learn job's: noise
domain, collection seed of method seed 0, round 0), then the envelope's evaluation flights in
noise+wind with every gust at each level L m g (as ``tubeaug envelope``'s wind family), and at
every step t the deviation x_t - x_bar*_t of the true state from the demonstration's nominal is
compared, per state component, with the box s Z for each scale s: the fraction of steps out,
its 95 % Clopper-Pearson interval, the worst ratio |deviation| / (s half-width), and the
fraction of steps with any component out.

This measures the region, not a policy: a policy trained on a region that holds the flights'
states can still fail, and one trained on a smaller region can still generalise (the state
policy of SA does; a CNN on images measurably does not, ``docs/results.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.eval.evaluate import eval_seeds
from tubeaug.eval.expert import fly_expert
from tubeaug.eval.tube_coverage import (
    BOUNDARY_TOL,
    ComponentCoverage,
    clopper_pearson,
    component_coverage,
)
from tubeaug.experiments.envelope import check_level, perturbed_task
from tubeaug.experiments.rounds import collection_seeds
from tubeaug.learning.imitation.augment import TubeLaw
from tubeaug.sim.disturbances import Domain
from tubeaug.tables import markdown_table

DEMONSTRATION_SEED = collection_seeds(0, 0, 1)[0]  # the learn job's demonstration (seed 0)


@dataclass(frozen=True)
class ScaleCoverage:
    """The flights of one wind level against the box s Z around the demonstration's nominal.

    Attributes:
        scale: s.
        components: per state component (half-widths are s times the tube's).
        steps_any_out: steps with at least one component out.
        fraction_any_out: steps_any_out / steps, with its Clopper-Pearson interval.
        episode_fraction_any_out: the same fraction per flight, in flight order (the spread
            the step-level interval does not show; flights are seeded, so each reproduces).
    """

    scale: float
    components: tuple[ComponentCoverage, ...]
    steps_any_out: int
    fraction_any_out: float
    any_ci_low: float
    any_ci_high: float
    episode_fraction_any_out: tuple[float, ...]


@dataclass(frozen=True)
class LevelCoverage:
    """The evaluation flights at one wind level.

    Attributes:
        wind: gust magnitude [fraction of m g], every gust at it.
        episodes, successes: flights, and those that reached the end.
        steps: compared steps (each flight's steps within the demonstration's length).
        scales: one entry per scale.
    """

    wind: float
    episodes: int
    successes: int
    steps: int
    scales: tuple[ScaleCoverage, ...]


@dataclass(frozen=True)
class SampleCoverageReport:
    """What ``tubeaug sample-coverage`` measures (see the module docstring).

    Attributes:
        trajectory: the reference's kind.
        sampling_tube: the tube VSA samples (``ExpertConfig.sampling_tube``'s method).
        demonstration_seed: the demonstration's collection seed (noise domain).
        episodes: evaluation flights per level (the shared evaluation seeds).
        levels: per wind level.
    """

    trajectory: str
    sampling_tube: str
    demonstration_seed: int
    episodes: int
    levels: tuple[LevelCoverage, ...]

    def get(self, wind: float, scale: float) -> ScaleCoverage:
        """The entry of one (wind level, scale)."""
        level = next(v for v in self.levels if v.wind == wind)
        return next(s for s in level.scales if s.scale == scale)


def scale_coverage(deviation: np.ndarray, half_width: np.ndarray, episode: np.ndarray,
                   scale: float) -> ScaleCoverage:
    """The coverage of deviations (T, 8) by the box scale * [-half_width, half_width]."""
    width = scale * half_width
    components = component_coverage(deviation, width, episode)
    out = (np.abs(deviation) > width + BOUNDARY_TOL).any(axis=1)
    k = int(out.sum())
    lo, hi = clopper_pearson(k, int(deviation.shape[0]))
    per_episode = tuple(float(out[episode == i].mean()) for i in np.unique(episode))
    return ScaleCoverage(scale=float(scale), components=components, steps_any_out=k,
                         fraction_any_out=k / deviation.shape[0], any_ci_low=lo, any_ci_high=hi,
                         episode_fraction_any_out=per_episode)


def measure_sample_coverage(task: Task, winds: Sequence[float], scales: Sequence[float],
                            episodes: int = 20, demonstration_seed: int = DEMONSTRATION_SEED
                            ) -> SampleCoverageReport:
    """Fly the demonstration, then ``episodes`` evaluation flights per wind level, and measure
    how much of their states lie in each scaled sampling box (see the module docstring).

    Raises:
        ConfigError: no episodes, levels or scales, a scale that is not positive, or a wind
            level the envelope refuses (named as ``levels.wind``).
    """
    require(episodes > 0, "episodes", f"must be a positive number of flights, got {episodes}")
    require(len(winds) > 0, "wind", "needs at least one level")
    require(len(scales) > 0 and all(s > 0 for s in scales), "scales",
            f"need at least one positive factor, got {list(scales)}")
    for w in winds:
        check_level(task.flight, "wind", w)
    demo = fly_expert(task, Domain.NOISE, [demonstration_seed])[0]
    x_bar = demo.record.x_bar0[:demo.episode.n_steps]
    half_width = TubeLaw.of_design(task.design).z_upper
    out = []
    for w in winds:
        flown = fly_expert(perturbed_task(task, "wind", w), Domain.NOISE_WIND,
                           eval_seeds(episodes))
        devs, index = [], []
        for i, f in enumerate(flown):
            n = min(f.episode.n_steps, len(x_bar))
            devs.append(f.episode.x[:n, :x_bar.shape[1]] - x_bar[:n])
            index.append(np.full(n, i))
        dev, episode = np.concatenate(devs), np.concatenate(index)
        out.append(LevelCoverage(
            wind=float(w), episodes=len(flown), successes=sum(f.episode.success for f in flown),
            steps=int(dev.shape[0]),
            scales=tuple(scale_coverage(dev, half_width, episode, s) for s in scales)))
    return SampleCoverageReport(
        trajectory=task.config.trajectory.kind, sampling_tube=task.design.sampling_tube.method,
        demonstration_seed=demonstration_seed, episodes=episodes, levels=tuple(out))


def markdown(report: SampleCoverageReport) -> str:
    """One Markdown table: per (wind level, scale), the percentage of steps out per component
    (Clopper-Pearson 95 % upper bound) and of steps with any component out."""
    names = [c.name for c in report.levels[0].scales[0].components]
    rows = []
    for level in report.levels:
        for s in level.scales:
            cells = [f"{100 * c.fraction_out:.1f} (≤ {100 * c.ci_high:.1f})"
                     for c in s.components]
            cells.append(f"{100 * s.fraction_any_out:.1f} (≤ {100 * s.any_ci_high:.1f})")
            rows.append([f"{level.wind:g}", f"{s.scale:g} Z", *cells])
    return markdown_table(["wind [m g]", "box", *names, "any"], rows) + "\n"


def summary_line(report: SampleCoverageReport) -> str:
    """What was flown, in one line."""
    flown = ", ".join(f"{v.wind:g} m g {v.successes}/{v.episodes}" for v in report.levels)
    return (f"sample coverage, {report.trajectory}, the {report.sampling_tube} sampling tube "
            f"around the demonstration of seed {report.demonstration_seed}; expert flights "
            f"(successes per wind level): {flown}")
