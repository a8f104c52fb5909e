"""The imitation methods of the paper (SV-C): BC, DAgger, domain randomisation, and each with
tube-guided augmentation, VSA-S (images) or SA-S (state input).

A method name reads ``[robustifier+]imitation``: ``bc``, ``dagger``, ``dr+bc``, ``dr+dagger``,
``vsa-100+bc``, ``vsa-200+dagger``, ``sa-50+bc`` ... (S after the dash).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from tubeaug.errors import ConfigError
from tubeaug.sim.disturbances import Domain

_NAME = re.compile(r"^(?:(dr|state|vsa-(\d+)|sa-(\d+))\+)?(bc|dagger)$")
EXAMPLES = ("bc, dagger, dr+bc, dr+dagger, vsa-100+bc, vsa-200+dagger, sa-100+bc, "
            "state+bc (state-input policy without augmentation, SA's baseline)")


@dataclass(frozen=True)
class MethodSpec:
    """A parsed method name.

    Attributes:
        imitation: "bc" (the expert flies every collection) or "dagger" (beta = 1 in the first
            round, 0 after: the learner flies and the expert labels every visited step).
        robustifier: "none", "dr" (wind during collection), "vsa" or "sa" (tube augmentation),
            or "state" (the state-input policy of SA without augmentation: SA's own baseline).
        samples_per_step: S of VSA/SA (0 otherwise).
    """

    imitation: str
    robustifier: str = "none"
    samples_per_step: int = 0

    @classmethod
    def parse(cls, name: str) -> MethodSpec:
        """The spec of ``name``; ConfigError naming the valid forms otherwise."""
        m = _NAME.match(name.strip().lower())
        if m is None:
            raise ConfigError("method", f"unknown method {name!r}; use one of {EXAMPLES}")
        rob, s_vsa, s_sa, imitation = m.groups()
        if rob is None:
            return cls(imitation)
        if rob in ("dr", "state"):
            return cls(imitation, rob)
        s = int(s_vsa or s_sa)
        if s <= 0:
            raise ConfigError("method", f"{name!r}: S must be a positive number of samples")
        return cls(imitation, "vsa" if s_vsa else "sa", s)

    @property
    def name(self) -> str:
        if self.robustifier == "none":
            return self.imitation
        if self.robustifier in ("dr", "state"):
            return f"{self.robustifier}+{self.imitation}"
        return f"{self.robustifier}-{self.samples_per_step}+{self.imitation}"

    @property
    def collection_domain(self) -> Domain:
        """Where demonstrations are collected: the source domain, or randomised wind for DR."""
        return Domain.DR if self.robustifier == "dr" else Domain.NOISE

    @property
    def uses_images(self) -> bool:
        """Visuomotor policy (all but SA and its baseline, whose policy takes the estimate)."""
        return self.robustifier not in ("sa", "state")

    @property
    def augments(self) -> bool:
        return self.robustifier in ("vsa", "sa")

    @property
    def incremental(self) -> bool:
        """Train on the new round's data from the previous policy (VSA/SA), rather than from
        scratch on all data so far (baselines), as the paper does."""
        return self.augments

    def learner_flies(self, round_index: int) -> bool:
        """DAgger's beta: the expert flies round 0, the learner every later round."""
        return self.imitation == "dagger" and round_index > 0
