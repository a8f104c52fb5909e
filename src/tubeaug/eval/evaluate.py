"""The paper's evaluation of a policy: episodes in each deployment domain on seeds shared with
the expert; success rate, expert gap, tracking MSE and time per action (:class:`PolicyEvaluation`).

Seed blocks (:data:`SEED_BLOCKS`): every evaluation flies the first n seeds of one named block.
The validation block (1000000, 1000001, ...; the evaluation seeds from before the blocks were
named) is the one every design choice is made on; the test block (3000000, ...) is the one no
design choice ever sees. Each block is :data:`SEED_BLOCK_SIZE` seeds wide, so the two are
disjoint from each other, from the collection seeds (below 1000000,
:func:`tubeaug.experiments.rounds.collection_seeds`), from the tube-coverage's held-out flights
(2000000, ...) and from the empirical tube's calibration flights (5000000, ...).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

from tubeaug.agent import Agent
from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.eval.expert import ExpertEpisode, fly_expert
from tubeaug.eval.records import DomainMetrics, PolicyEvaluation
from tubeaug.sim.disturbances import DEPLOYMENT_DOMAINS, Domain
from tubeaug.sim.loop import EpisodeResult
from tubeaug.vision.camera.pinhole import ImageSource

SeedBlock = Literal["validation", "test"]
#: The first seed of each named block of evaluation seeds.
SEED_BLOCKS: dict[str, int] = {"validation": 1_000_000, "test": 3_000_000}
SEED_BLOCK_SIZE = 1_000_000  # seeds per block


def check_seed_block(block: str, field_name: str = "seed_block") -> str:
    """``block`` if it names a seed block.

    Raises:
        ConfigError: an unknown block, naming ``field_name``.
    """
    require(block in SEED_BLOCKS, field_name,
            f"unknown seed block {block!r}; valid: {', '.join(SEED_BLOCKS)}")
    return block


def eval_seeds(n: int, block: str = "validation") -> list[int]:
    """The first n seeds of the seed block ``block``, which every method and the expert share.

    Raises:
        ConfigError: an unknown block, or n outside 0..SEED_BLOCK_SIZE.
    """
    base = SEED_BLOCKS[check_seed_block(block)]
    require(0 <= n <= SEED_BLOCK_SIZE, "episodes",
            f"a seed block holds 0..{SEED_BLOCK_SIZE} episodes, got {n}")
    return list(range(base, base + n))


def seed_block_text(block: str, n: int) -> str:
    """How a report names the seeds of n episodes of ``block``, e.g. "the test seed block
    (seeds 3000000-3000099)"."""
    seeds = eval_seeds(n, block)
    span = f"seeds {seeds[0]}–{seeds[-1]}" if seeds else "no seeds"
    return f"the {block} seed block ({span})"


def records_block_text(blocks: Iterable[str | None], n: int, unnamed: str) -> str:
    """How a report names the seeds of records flown with n episodes each on ``blocks`` (one per
    record): :func:`seed_block_text` of each block named, or ``unnamed`` when no record names
    one (records written before the blocks were named, whose reports keep their words)."""
    named = sorted({b for b in blocks if b is not None})
    return " and ".join(seed_block_text(b, n) for b in named) if named else unnamed


@dataclass
class ExpertBaseline:
    """The expert's episodes on the first ``n_episodes`` seeds of a seed block, flown once per
    domain and reused by every policy evaluated against it (which flies the same seeds).

    Attributes:
        task: the task.
        n_episodes: evaluation episodes per domain.
        block: the seed block (see :data:`SEED_BLOCKS`).
        flown: the episodes flown so far, per domain.
    """

    task: Task
    n_episodes: int
    block: str = "validation"
    flown: dict[Domain, list[ExpertEpisode]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_seed_block(self.block)

    @property
    def seeds(self) -> list[int]:
        """The seeds the expert and every policy evaluated against it fly."""
        return eval_seeds(self.n_episodes, self.block)

    def episodes(self, domain: str) -> list[ExpertEpisode]:
        """The expert's episodes in ``domain`` (flown on first use)."""
        d = Domain(domain)
        if d not in self.flown:
            self.flown[d] = fly_expert(self.task, d, self.seeds)
        return self.flown[d]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A policy's metrics and the episodes they were computed from (per domain)."""

    metrics: PolicyEvaluation
    episodes: dict[Domain, list[EpisodeResult]]


def evaluate_policy(task: Task, make_agent: Callable[[], Agent], baseline: ExpertBaseline,
                    render: ImageSource | None,
                    domains: Sequence[Domain] = DEPLOYMENT_DOMAINS) -> Evaluation:
    """Fly the policy on the seeds of ``baseline`` (its block) in each domain and compare it with
    the expert on the same seeds; the metrics name the block."""
    seeds = baseline.seeds
    metrics: dict[Domain, DomainMetrics] = {}
    flown: dict[Domain, list[EpisodeResult]] = {}
    for domain in domains:
        eps = task.fly([make_agent() for _ in seeds], seeds, domain, render=render)
        expert = [e.episode for e in baseline.episodes(domain)]
        metrics[Domain(domain)] = DomainMetrics.of(eps, expert, task.cost)
        flown[Domain(domain)] = eps
    return Evaluation(PolicyEvaluation(metrics, baseline.block), flown)
