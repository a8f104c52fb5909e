"""The imitation part of a method (paper SV-C): who flies the collection episodes, and the two
built-in imitators, behaviour cloning (BC) and DAgger.

The expert always labels every collected step; an imitator only decides, per round, whether
the expert or the current learner flies (DAgger's beta). Its hooks are the class attributes and
methods of :class:`Imitator`. The built-in ones are registered in
:mod:`tubeaug.learning.imitation.methods`, which composes an imitator with a robustifier.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import ClassVar, Self


@dataclass(frozen=True)
class Imitator:
    """The hooks of an imitator; the defaults are those of behaviour cloning.

    Attributes:
        kind: what it is, one word ("dagger"); unique among the registered imitators.
        example: a valid name part ("dagger"), for the round-trip test.
    """

    kind: ClassVar[str] = "bc"
    example: ClassVar[str] = "bc"

    @classmethod
    def from_match(cls, match: re.Match[str], method: str) -> Self:
        """The imitator of the name part ``match`` (its registered pattern matched) of method
        name ``method``."""
        return cls()

    @property
    def name(self) -> str:
        """Its part of the method name, which parses back to it."""
        return self.kind

    def learner_flies(self, round_index: int) -> bool:
        """Whether the learner (rather than the expert) flies round ``round_index``'s
        collection episodes, the expert labelling every visited step."""
        return False


@dataclass(frozen=True)
class BehaviourCloning(Imitator):
    """BC: the expert flies every collection (``bc``)."""


@dataclass(frozen=True)
class DAgger(Imitator):
    """DAgger with beta = 1 in the first round and 0 after: the expert flies round 0, the
    learner every later round (``dagger``)."""

    kind: ClassVar[str] = "dagger"
    example: ClassVar[str] = "dagger"

    def learner_flies(self, round_index: int) -> bool:
        return round_index > 0
