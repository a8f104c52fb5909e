"""``tubeaug expert``: the expert flying the figure-eight, with the paper's metrics and Fig. 6."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from tqdm import tqdm

from tubeaug.control.expert import RTMPCExpert
from tubeaug.errors import require
from tubeaug.eval.metrics import TimingSummary, stage_cost, tracking_mse
from tubeaug.eval.plots import plot_trajectory
from tubeaug.eval.rollout import EpisodeResult, ExpertAgent, rollout
from tubeaug.eval.setup import Setup, default_setup


def summarize(episodes: list[EpisodeResult], q: np.ndarray, r: np.ndarray) -> dict:
    """Success rate, tracking MSE and stage cost (successful episodes), time per action."""
    ok = [e for e in episodes if e.success]
    mse = np.array([tracking_mse(e.x[:-1], e.x_des[:-1]) for e in ok]).reshape(-1, 2)
    cost = [stage_cost(e.x[:-1], e.x_des[:-1], e.u, q, r) for e in ok]
    timing = TimingSummary.of(np.concatenate([e.action_ms for e in episodes]))
    outcomes: dict[str, int] = {}
    for e in episodes:
        outcomes[e.outcome.name.lower()] = outcomes.get(e.outcome.name.lower(), 0) + 1
    return {
        "episodes": len(episodes),
        "success_rate": len(ok) / max(len(episodes), 1),
        "pos_mse": float(mse[:, 0].mean()) if len(ok) else float("nan"),
        "vel_mse": float(mse[:, 1].mean()) if len(ok) else float("nan"),
        "stage_cost": float(np.mean(cost)) if cost else float("nan"),
        "ms_per_action_mean": timing.mean,
        "ms_per_action_std": timing.std,
        "ms_per_action_min": timing.min,
        "ms_per_action_max": timing.max,
        "ms_per_action_median": timing.median,
        "qp_failures": int(sum(e.fallbacks for e in episodes)),
        **{f"outcome_{k}": v for k, v in sorted(outcomes.items())},
    }


def fly_expert(setup: Setup, domain: str, seeds: list[int], progress: bool = False,
               ) -> list[EpisodeResult]:
    """Fly one expert episode per seed in ``domain`` (batched environment)."""
    flight = dataclasses.replace(setup.flight, domain=domain)
    agents = [ExpertAgent(RTMPCExpert(setup.expert, setup.windows)) for _ in seeds]
    bar = tqdm(total=flight.episode_steps, desc=f"expert {domain}", disable=not progress,
               unit="step", leave=False)
    try:
        return rollout(agents, seeds, setup.trajectory, flight, setup.expert.horizon,
                       on_step=lambda _t: bar.update(1))
    finally:
        bar.close()


def run_expert_episodes(domain: str, episodes: int, seed: int, out: Path | None,
                        progress: bool = True, batch: int = 50) -> dict:
    """Run ``episodes`` seeded expert episodes in ``domain``; write Fig. 6 into ``out``."""
    require(episodes > 0, "episodes", f"must be a positive number of episodes, got {episodes}")
    require(seed >= 0, "seed", f"must be a non-negative integer, got {seed}")
    setup = default_setup()
    results: list[EpisodeResult] = []
    for start in range(seed, seed + episodes, batch):
        chunk = list(range(start, min(start + batch, seed + episodes)))
        results += fly_expert(setup, domain, chunk, progress=progress)
    q, r = np.array(setup.expert.q_diag), np.array(setup.expert.r_diag)
    summary = summarize(results, q, r)
    summary["domain"] = domain
    if out is not None:
        ep = next((e for e in results if e.success), results[0])
        lo, hi = setup.flight.constraints.as_box()
        files = plot_trajectory(ep.x, ep.x_des, setup.flight.dt, lo, hi, wind=ep.wind,
                                title=f"expert, {domain}, seed {ep.seed}: {ep.outcome.name}",
                                path=Path(out) / f"expert_{domain.replace('+', '_')}")
        summary["plot"] = str(files[0])
    return summary
