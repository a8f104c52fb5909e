"""A toy robustifier defined and registered outside the package, in this one file: it collects
under wind (noise+wind) and adds every demonstration step once more as a sample (a replay), for
a state-input policy. Importing this module registers it as ``toy`` (``toy+bc``, ``toy+dagger``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tubeaug.learning.data.records import AugmentedSamples, Demonstration
from tubeaug.learning.imitation.augment import AugmentConfig, TubeLaw
from tubeaug.learning.imitation.methods import register_robustifier
from tubeaug.learning.imitation.robustifiers import Robustifier
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.camera.pinhole import ImageSource


@dataclass(frozen=True)
class WindReplay(Robustifier):
    """Collect under wind; each demonstration step again as a sample, labelled by the expert."""

    kind: ClassVar[str] = "toy"
    example: ClassVar[str] = "toy"
    collection_domain: ClassVar[Domain] = Domain.NOISE_WIND
    uses_images: ClassVar[bool] = False
    augments: ClassVar[bool] = True

    def augment(self, demo: Demonstration, law: TubeLaw, cfg: AugmentConfig,
                render: ImageSource | None) -> Iterator[AugmentedSamples]:
        yield AugmentedSamples(other=demo.other, reference=demo.reference, u=demo.u,
                               x_target=demo.x_hat, source_step=np.arange(len(demo)),
                               seed=cfg.seed)


register_robustifier("toy", WindReplay)
