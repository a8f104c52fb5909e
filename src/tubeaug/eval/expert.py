"""``tubeaug expert``: the expert flying the task, with the paper's metrics and Fig. 6."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from tubeaug.control.expert import ExpertRecord
from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.eval.plots import plot_trajectory
from tubeaug.eval.records import EpisodeStats
from tubeaug.sim.disturbances import Domain
from tubeaug.sim.loop import EpisodeResult
from tubeaug.trajectories.config import TrajectoryConfig
from tubeaug.vision.camera.pinhole import ImageSource


@dataclass(frozen=True, eq=False)
class ExpertEpisode:
    """One episode the expert flew, with its per-step record (estimates, plans, timing)."""

    episode: EpisodeResult
    record: ExpertRecord


@dataclass(frozen=True)
class ExpertSummary:
    """What ``tubeaug expert`` reports."""

    domain: Domain
    stats: EpisodeStats
    trajectory: TrajectoryConfig
    plot: str | None = None


def fly_expert(task: Task, domain: str, seeds: Sequence[int], progress: bool = False,
               render: ImageSource | None = None, keep_images: bool = False
               ) -> list[ExpertEpisode]:
    """Fly one expert episode per seed in ``domain`` (batched environment)."""
    experts = [task.new_expert() for _ in seeds]
    bar = tqdm(total=task.episode_steps, desc=f"expert {domain}", disable=not progress,
               unit="step", leave=False)
    try:
        eps = task.fly(experts, seeds, domain, render=render, keep_images=keep_images,
                       on_step=lambda _t: bar.update(1))
    finally:
        bar.close()
    return [ExpertEpisode(e, x.record()) for e, x in zip(eps, experts, strict=True)]


def run_expert_episodes(task: Task, domain: str, episodes: int, seed: int, out: Path | None,
                        progress: bool = True, batch: int = 50) -> ExpertSummary:
    """Fly ``episodes`` seeded expert episodes in ``domain``; write Fig. 6 into ``out``."""
    require(episodes > 0, "episodes", f"must be a positive number of episodes, got {episodes}")
    require(seed >= 0, "seed", f"must be a non-negative integer, got {seed}")
    flown: list[ExpertEpisode] = []
    for start in range(seed, seed + episodes, batch):
        chunk = list(range(start, min(start + batch, seed + episodes)))
        flown += fly_expert(task, domain, chunk, progress=progress)
    results = [f.episode for f in flown]
    stats = EpisodeStats.of(results, task.cost, sum(f.record.n_fallbacks for f in flown))
    plot = None
    if out is not None:
        ep = next((e for e in results if e.success), results[0])
        lo, hi = task.flight.constraints.as_box()
        files = plot_trajectory(ep.x, ep.x_des, task.flight.dt, lo, hi, wind=ep.wind,
                                title=f"expert, {domain}, seed {ep.seed}: {ep.outcome.name}",
                                path=Path(out) / f"expert_{domain.replace('+', '_')}")
        plot = str(files[0])
    return ExpertSummary(Domain(domain), stats, task.config.trajectory, plot)
