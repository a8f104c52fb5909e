"""A method of the paper (SV-C) as an object: an imitator (BC, DAgger;
:mod:`~tubeaug.learning.imitation.imitators`) composed with a robustifier (none, DR, the
state-input baseline, SA-S, VSA-S; :mod:`~tubeaug.learning.imitation.robustifiers`), and the
registry that maps method names to them.

A method name reads ``[robustifier+]imitation``: ``bc``, ``dagger``, ``dr+bc``, ``dr+dagger``,
``vsa-100+bc``, ``vsa-200+dagger``, ``sa-50+bc``, ``state+bc`` ... (S after the dash).
:meth:`Method.parse` splits it at the ``+`` and looks each part up among the registered name
patterns; :attr:`Method.name` gives the name back.

Registration lives here, beside the composition, because the registry is what turns a name
into parts: a new robustifier is one new file (a :class:`Robustifier` subclass) plus one
:func:`register_robustifier` call, below for a built-in one, in the new file itself for one
defined outside the package (it must then be imported before its names are parsed).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from tubeaug.errors import ConfigError
from tubeaug.learning.imitation.imitators import BehaviourCloning, DAgger, Imitator
from tubeaug.learning.imitation.robustifiers import (
    DomainRandomisation,
    NoRobustifier,
    Robustifier,
    StateInput,
    TubeAugmentation,
    VisualTubeAugmentation,
)
from tubeaug.sim.disturbances import Domain

EXAMPLES = ("bc, dagger, dr+bc, dr+dagger, vsa-100+bc, vsa-200+dagger, sa-100+bc, "
            "state+bc (state-input policy without augmentation, SA's baseline)")

P = TypeVar("P", Robustifier, Imitator)


@dataclass(frozen=True)
class _Entry(Generic[P]):
    pattern: re.Pattern[str]
    cls: type[P]


class _Registry(Generic[P]):
    """Name patterns of one part (robustifiers or imitators) and their classes."""

    def __init__(self, part: str) -> None:
        self.part = part
        self.entries: list[_Entry[P]] = []

    def register(self, name_pattern: str, cls: type[P]) -> type[P]:
        """Add ``cls`` for the name parts that fully match ``name_pattern``; ConfigError if
        its kind is taken, its pattern or example overlaps a registered one's, or its example
        does not parse back to itself."""
        pattern = re.compile(name_pattern)
        where = f"{self.part} {cls.__name__}"
        for e in self.entries:
            if e.cls.kind == cls.kind:
                raise ConfigError(self.part, f"{where}: kind {cls.kind!r} is registered "
                                  f"already, by {e.cls.__name__}")
            if pattern.fullmatch(e.cls.example) or e.pattern.fullmatch(cls.example):
                raise ConfigError(self.part, f"{where}: pattern {name_pattern!r} overlaps "
                                  f"{e.cls.__name__}'s {e.pattern.pattern!r}")
        match = pattern.fullmatch(cls.example)
        if "+" in cls.example or match is None:
            raise ConfigError(self.part, f"{where}: example {cls.example!r} must match "
                              f"{name_pattern!r} and hold no '+'")
        back = cls.from_match(match, cls.example).name
        if back != cls.example:
            raise ConfigError(self.part, f"{where}: example {cls.example!r} parses to a "
                              f"{self.part} named {back!r}")
        self.entries.append(_Entry(pattern, cls))
        return cls

    def lookup(self, text: str, method: str) -> tuple[type[P], re.Match[str]] | None:
        """The class and match of the one pattern that fully matches ``text`` (None if none)."""
        found = [(e.cls, m) for e in self.entries if (m := e.pattern.fullmatch(text))]
        if len(found) > 1:
            raise ConfigError("method", f"{method!r}: {text!r} is ambiguous, it names the "
                              f"{self.part}s {', '.join(c.__name__ for c, _ in found)}")
        return found[0] if found else None

    def classes(self) -> tuple[type[P], ...]:
        return tuple(e.cls for e in self.entries)


_ROBUSTIFIERS: _Registry[Robustifier] = _Registry("robustifier")
_IMITATORS: _Registry[Imitator] = _Registry("imitator")


def register_robustifier(name_pattern: str, cls: type[Robustifier]) -> type[Robustifier]:
    """Register robustifier ``cls`` for the name parts (before the ``+``) that fully match the
    regular expression ``name_pattern``; its named groups reach ``cls.from_match``.

    Returns:
        ``cls``.

    Raises:
        ConfigError: its kind is registered already, its pattern or example overlaps a
            registered one's, or its example does not round-trip.
    """
    return _ROBUSTIFIERS.register(name_pattern, cls)


def register_imitator(name_pattern: str, cls: type[Imitator]) -> type[Imitator]:
    """Register imitator ``cls`` for the name parts (after the ``+``) that fully match
    ``name_pattern``; as :func:`register_robustifier`."""
    return _IMITATORS.register(name_pattern, cls)


def registered_robustifiers() -> tuple[type[Robustifier], ...]:
    """The registered robustifier classes, in registration order."""
    return _ROBUSTIFIERS.classes()


def registered_imitators() -> tuple[type[Imitator], ...]:
    """The registered imitator classes, in registration order."""
    return _IMITATORS.classes()


def compose_name(robustifier: str, imitator: str) -> str:
    """The method name of the two name parts (``robustifier`` "" for none)."""
    return f"{robustifier}+{imitator}" if robustifier else imitator


@dataclass(frozen=True)
class Method:
    """A method: who flies the collection (the imitator) and what makes the policy robust
    (the robustifier). The rounds and the reports read its hooks, which are the parts'.

    Attributes:
        imitator: BC, DAgger or a registered one.
        robustifier: none, DR, state input, SA-S, VSA-S or a registered one.
    """

    imitator: Imitator
    robustifier: Robustifier = field(default_factory=NoRobustifier)

    @classmethod
    def parse(cls, name: str) -> Method:
        """The method of ``name`` (case and surrounding spaces ignored); ConfigError naming the
        valid forms otherwise."""
        parts = name.strip().lower().split("+")
        found = None
        if len(parts) == 1 or (len(parts) == 2 and parts[0]):
            rob_text, imi_text = ("", parts[0]) if len(parts) == 1 else (parts[0], parts[1])
            rob, imi = _ROBUSTIFIERS.lookup(rob_text, name), _IMITATORS.lookup(imi_text, name)
            found = None if rob is None or imi is None else (rob, imi)
        if found is None:
            raise ConfigError("method", f"unknown method {name!r}; use one of {_examples()}")
        (rob_cls, rob_match), (imi_cls, imi_match) = found
        return cls(imi_cls.from_match(imi_match, name), rob_cls.from_match(rob_match, name))

    @property
    def name(self) -> str:
        """The method's name, which parses back to it."""
        return compose_name(self.robustifier.name, self.imitator.name)

    @property
    def collection_domain(self) -> Domain:
        """Where demonstrations are collected: the source domain, or randomised wind for DR."""
        return self.robustifier.collection_domain

    @property
    def uses_images(self) -> bool:
        """Visuomotor policy (all built-ins but SA and its baseline, whose policy takes the
        state estimate)."""
        return self.robustifier.uses_images

    @property
    def augments(self) -> bool:
        """Whether demonstrations give extra training samples (the tube-augmented family)."""
        return self.robustifier.augments

    @property
    def samples_per_step(self) -> int:
        """S of VSA/SA (0 otherwise)."""
        return self.robustifier.samples_per_step

    @property
    def incremental(self) -> bool:
        """Train on the new round's data from the previous policy (VSA/SA), rather than from
        scratch on all data so far (baselines), as the paper does."""
        return self.robustifier.incremental

    @property
    def easy(self) -> bool:
        """Table I's "easy": collection needs no randomisable simulator (all but DR)."""
        return not self.robustifier.needs_randomisable_simulator

    @property
    def showcase_rank(self) -> int:
        """Preference for the report's showcased policy (Table II, Fig. 6), lowest first."""
        return self.robustifier.showcase_rank

    def learner_flies(self, round_index: int) -> bool:
        """DAgger's beta: the expert flies round 0, the learner every later round."""
        return self.imitator.learner_flies(round_index)


def _examples() -> str:
    """The valid forms for error messages: the built-ins', then any registered later."""
    extra = [compose_name(r.example, "bc") for r in registered_robustifiers()[_N_BUILT_IN[0]:]]
    extra += [i.example for i in registered_imitators()[_N_BUILT_IN[1]:]]
    return EXAMPLES + "".join(f", {e}" for e in extra)


# The built-in parts. A new built-in one: its file, and one line here.
register_imitator("bc", BehaviourCloning)
register_imitator("dagger", DAgger)
register_robustifier("", NoRobustifier)
register_robustifier("dr", DomainRandomisation)
register_robustifier("state", StateInput)
register_robustifier(r"sa-(?P<s>\d+)", TubeAugmentation)
register_robustifier(r"vsa-(?P<s>\d+)", VisualTubeAugmentation)
_N_BUILT_IN = (len(registered_robustifiers()), len(registered_imitators()))
