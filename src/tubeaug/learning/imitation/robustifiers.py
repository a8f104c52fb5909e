"""The robustifier part of a method (paper SV-C): what is done to the imitation to make the
policy robust, and the five built-in ones: none, domain randomisation (DR), the state-input
baseline, tube-guided augmentation with state input (SA-S) and with images (VSA-S).

A robustifier decides where demonstrations are collected, what the policy sees, which extra
training samples each demonstration gives, how each round's training starts, and what a report
says about it. Its hooks are the class attributes and methods of :class:`Robustifier`; the
rounds (:mod:`tubeaug.experiments.rounds`) and the reports read only these, never the name.
The built-in ones are registered in :mod:`tubeaug.learning.imitation.methods`, which composes
a robustifier with an imitator into a method.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar, Self

from tubeaug.errors import ConfigError
from tubeaug.learning.data.records import AugmentedSamples, Demonstration
from tubeaug.learning.imitation.augment import AugmentConfig, TubeLaw, iter_tube_samples
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.camera.pinhole import ImageSource


@dataclass(frozen=True)
class Robustifier:
    """The hooks of a robustifier; the defaults are those of plain imitation (no robustifier).

    A subclass is a frozen dataclass whose fields are the numbers its name carries (S of
    VSA-S); it overrides the class attributes and methods that differ from the defaults.

    Attributes:
        kind: what it is, one word ("vsa"); unique among the registered robustifiers.
        example: a valid name part ("vsa-100"), for error messages and the round-trip test.
        collection_domain: where demonstrations are collected (the source domain by default).
        uses_images: whether the policy flies from camera images (else from the state
            estimate of the expert's observer).
        augments: whether :meth:`augment` adds samples (the tube-augmented family: its
            schedule in a sweep, the study's requirement).
        incremental: each round trains from the previous round's policy on the new round's
            data only, rather than from scratch on all data so far.
        needs_randomisable_simulator: collection needs a simulator whose disturbances can be
            randomised (DR does; the report's "easy" column says "No").
        showcase_rank: preference for the policy a report shows in Table II and Fig. 6, lowest
            first among the finished methods (VSA 0, SA 1, the rest 2).
    """

    kind: ClassVar[str] = "none"
    example: ClassVar[str] = ""
    collection_domain: ClassVar[Domain] = Domain.NOISE
    uses_images: ClassVar[bool] = True
    augments: ClassVar[bool] = False
    incremental: ClassVar[bool] = False
    needs_randomisable_simulator: ClassVar[bool] = False
    showcase_rank: ClassVar[int] = 2

    @classmethod
    def from_match(cls, match: re.Match[str], method: str) -> Self:
        """The robustifier of the name part ``match`` (its registered pattern matched) of
        method name ``method``; ConfigError naming the method if a number is out of range."""
        return cls()

    @property
    def name(self) -> str:
        """Its part of the method name, which parses back to it ("" for none)."""
        return self.kind

    @property
    def samples_per_step(self) -> int:
        """S, the augmented samples per demonstration step (0 without tube augmentation)."""
        return 0

    def augment(self, demo: Demonstration, law: TubeLaw, cfg: AugmentConfig,
                render: ImageSource | None) -> Iterator[AugmentedSamples]:
        """The extra training samples of ``demo``, block by block (none by default).

        Args:
            demo: a demonstration of this round.
            law: the expert's tube and ancillary law.
            cfg: S, the round's seed, block size, fill and scale of the samples.
            render: the tube samples' renderer (None for state-input policies).
        """
        return iter(())


@dataclass(frozen=True)
class NoRobustifier(Robustifier):
    """Plain imitation: the name is the imitator's alone (``bc``, ``dagger``)."""

    @property
    def name(self) -> str:
        return ""


@dataclass(frozen=True)
class DomainRandomisation(Robustifier):
    """DR: demonstrations collected under randomised wind (``dr+bc``)."""

    kind: ClassVar[str] = "dr"
    example: ClassVar[str] = "dr"
    collection_domain: ClassVar[Domain] = Domain.DR
    needs_randomisable_simulator: ClassVar[bool] = True


@dataclass(frozen=True)
class StateInput(Robustifier):
    """The state-input policy of SA without augmentation: SA's own baseline (``state+bc``)."""

    kind: ClassVar[str] = "state"
    example: ClassVar[str] = "state"
    uses_images: ClassVar[bool] = False


@dataclass(frozen=True)
class TubeAugmentation(Robustifier):
    """SA-S: S states drawn in the tube around each demonstration step, labelled by the
    ancillary law (or the expert's own QP, ``AugmentConfig.label``), state input
    (``sa-50+bc``); trained incrementally, as the paper does.

    Attributes:
        s: S, samples per demonstration step (> 0).
    """

    s: int
    kind: ClassVar[str] = "sa"
    example: ClassVar[str] = "sa-50"
    uses_images: ClassVar[bool] = False
    augments: ClassVar[bool] = True
    incremental: ClassVar[bool] = True
    showcase_rank: ClassVar[int] = 1

    @classmethod
    def from_match(cls, match: re.Match[str], method: str) -> Self:
        s = int(match["s"])
        if s <= 0:
            raise ConfigError("method", f"{method!r}: S must be a positive number of samples")
        return cls(s)

    @property
    def name(self) -> str:
        return f"{self.kind}-{self.s}"

    @property
    def samples_per_step(self) -> int:
        return self.s

    def augment(self, demo: Demonstration, law: TubeLaw, cfg: AugmentConfig,
                render: ImageSource | None) -> Iterator[AugmentedSamples]:
        return iter_tube_samples(demo, law, cfg, render)


@dataclass(frozen=True)
class VisualTubeAugmentation(TubeAugmentation):
    """VSA-S: tube augmentation with each sample's camera image rendered (``vsa-100+dagger``);
    the paper's method."""

    kind: ClassVar[str] = "vsa"
    example: ClassVar[str] = "vsa-100"
    uses_images: ClassVar[bool] = True
    showcase_rank: ClassVar[int] = 0
