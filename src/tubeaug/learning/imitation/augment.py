"""Tube-guided data augmentation (paper SIV-C): VSA-S (rendered images) and SA-S (states).

For each step t of a demonstration, S states are drawn uniformly in the tube section around the
nominal plan, x+ ~ U(x_bar*_t + Z), labelled by the ancillary controller,
u+ = clip(u_bar*_t + K (x+ - x_bar*_t), U) (or, with ``AugmentConfig.label = "expert"``, by
the expert's own QP from x+: :mod:`tubeaug.learning.imitation.expert_labels`), and observed
through the observation model without noise: o_other+ = S C x+ = [v+, roll+, pitch+] and, for
VSA, the camera image rendered at T_IB(x+) T_BC. The auxiliary target of each sample is x+
itself.

Everything is vectorised over the S samples of a block of steps and seeded: the same
demonstration, S and seed give the same samples (the renderer is deterministic for a pose).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from tubeaug.control.design import ExpertDesign
from tubeaug.dynamics.state import NX, OTHER_INDEX
from tubeaug.errors import require
from tubeaug.learning.data.records import AugmentedSamples, Demonstration
from tubeaug.learning.imitation.expert_labels import ExpertLabeller
from tubeaug.vision.camera.pinhole import ImageSource
from tubeaug.vision.textures.unseen import fill_unseen

#: Who labels the tube samples: the ancillary law about the demonstration's tube centre, or the
#: expert's own QP from each sample (``AugmentConfig.label``).
TUBE_LABELS = ("ancillary", "expert")


@dataclass(frozen=True)
class AugmentConfig:
    """Tube sampling.

    Attributes:
        samples_per_step: S, states drawn in the tube per demonstration step (paper: 50/100/200).
        seed: seed of the sampler.
        steps_per_block: demonstration steps per yielded block (bounds memory: a block holds
            steps_per_block * S images).
        fill_unseen: replace the pixels where the rendered world has no surface (white, 255:
            never photographed by the demonstration, for a reconstructed mesh) by smooth random
            texture of random brightness and contrast, so that the policy learns to ignore
            those regions instead of relying on white (see :func:`fill_unseen`).
        tube_scale: the sampling box is the tube section Z scaled by this factor about x_bar
            (1: Z itself). A factor > 1 covers states the closed-loop flights reach beyond Z
            (the nonlinear plant's attitude, gusts at W's bound); the labels stay the
            ancillary law's, clipped to U, unless ``label`` is "expert".
        label: who labels the samples (:data:`TUBE_LABELS`): "ancillary", the ancillary law
            u_bar + K (x+ - x_bar) about the demonstration's tube centre (outside Z an
            extrapolation: the expert would re-plan there); "expert", the expert's own command
            from x+, its QP solved with x+ as its estimate (needs ``TubeLaw.expert``).
    """

    samples_per_step: int = 100
    seed: int = 0
    steps_per_block: int = 20
    fill_unseen: bool = False
    tube_scale: float = 1.0
    label: str = "ancillary"

    def __post_init__(self) -> None:
        require(self.samples_per_step > 0, "augment.samples_per_step",
                f"S must be a positive number of samples per step, got {self.samples_per_step}")
        require(self.seed >= 0, "augment.seed", "must be a non-negative integer")
        require(self.steps_per_block > 0, "augment.steps_per_block", "must be positive")
        require(self.tube_scale > 0, "augment.tube_scale",
                f"must be a positive factor, got {self.tube_scale}")
        require(self.label in TUBE_LABELS, "augment.label",
                f"must be one of {TUBE_LABELS}, got {self.label!r}")


@dataclass(frozen=True)
class TubeLaw:
    """What the augmentation needs from the expert: the tube box Z and the ancillary law, and
    for expert labels the expert itself.

    Attributes:
        z_lower, z_upper: (8,) the tube section Z as a box around 0.
        K: (3, 8) ancillary gain, u = u_bar + K (x - x_bar).
        u_lower, u_upper: (3,) the input set U the labels are clipped to.
        expert: the labeller of ``AugmentConfig.label = "expert"`` (None: ancillary labels
            only); its ``stats`` count the labels and the QP fallbacks.
    """

    z_lower: np.ndarray
    z_upper: np.ndarray
    K: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    expert: ExpertLabeller | None = None

    @classmethod
    def of_design(cls, d: ExpertDesign, expert: ExpertLabeller | None = None) -> TubeLaw:
        """The tube law of the expert's design: its sampling tube (``ExpertConfig.sampling_tube``:
        by default the tube that tightens its constraints); ``expert`` labels the samples of
        ``AugmentConfig.label = "expert"`` (an :class:`ExpertLabeller` of an expert with this
        design, e.g. ``ExpertLabeller(task.new_expert())``)."""
        z = d.sampling_tube.z
        return cls(z_lower=z.lower.copy(), z_upper=z.upper.copy(), K=d.K.copy(),
                   u_lower=d.U.lower.copy(), u_upper=d.U.upper.copy(), expert=expert)

    def label(self, x: np.ndarray, x_bar: np.ndarray, u_bar: np.ndarray) -> np.ndarray:
        """u+ = clip(u_bar + K (x - x_bar), U) for x (..., 8), x_bar (..., 8), u_bar (..., 3)."""
        return np.clip(u_bar + (x - x_bar) @ self.K.T, self.u_lower, self.u_upper)


def sample_tube(x_bar: np.ndarray, law: TubeLaw, s: int, rng: np.random.Generator,
                scale: float = 1.0) -> np.ndarray:
    """States (T, S, 8) drawn uniformly in x_bar_t + scale Z for each of the T rows of x_bar
    (T, 8)."""
    u01 = rng.random((x_bar.shape[0], s, NX))
    lo, hi = scale * law.z_lower, scale * law.z_upper
    return x_bar[:, None, :] + lo + u01 * (hi - lo)


def iter_tube_samples(demo: Demonstration, law: TubeLaw, cfg: AugmentConfig,
                      render: ImageSource | None = None) -> Iterator[AugmentedSamples]:
    """Yield the augmented samples of ``demo`` block by block (see the module docstring).

    Args:
        demo: a demonstration with its nominal plan (x_bar, u_bar) per step.
        law: the expert's tube and ancillary law (and its labeller for expert labels).
        cfg: S, seed, block size, scale and who labels.
        render: state renderer for VSA; None gives state-only SA samples (no images).

    Raises:
        ConfigError: expert labels asked of a law without the expert's labeller.
    """
    expert = law.expert if cfg.label == "expert" else None
    require(cfg.label != "expert" or expert is not None, "augment.label",
            "expert labels need the expert: TubeLaw.of_design(design, ExpertLabeller(expert))")
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, demo.seed]))
    fill_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, demo.seed, 1]))
    s = cfg.samples_per_step
    for start in range(0, len(demo), cfg.steps_per_block):
        t = np.arange(start, min(start + cfg.steps_per_block, len(demo)))
        # rounded to the float32 of the stored samples, so that labels and images are exactly
        # those of the stored states
        x_plus = sample_tube(demo.x_bar[t], law, s, rng, cfg.tube_scale)
        x_plus = x_plus.astype(np.float32).astype(float)
        if expert is None:
            u_plus = law.label(x_plus, demo.x_bar[t][:, None], demo.u_bar[t][:, None])
        else:
            u_plus = np.stack([expert.label(demo, int(k), xk) for k, xk in zip(t, x_plus,
                                                                                strict=True)])
        flat = x_plus.reshape(-1, NX)
        image = None
        if render is not None:
            image = render(flat)[:, None]
            if cfg.fill_unseen:
                image = fill_unseen(image, fill_rng)
        yield AugmentedSamples(
            other=flat[:, OTHER_INDEX], reference=np.repeat(demo.reference[t], s, axis=0),
            u=u_plus.reshape(-1, 3), x_target=flat, source_step=np.repeat(t, s), image=image,
            seed=cfg.seed)


def tube_augment(demo: Demonstration, law: TubeLaw, cfg: AugmentConfig,
                 render: ImageSource | None = None) -> AugmentedSamples:
    """All augmented samples of ``demo`` in one record (see :func:`iter_tube_samples`)."""
    blocks = list(iter_tube_samples(demo, law, cfg, render))
    img = None if render is None else np.concatenate([b.image for b in blocks])
    return AugmentedSamples(
        other=np.concatenate([b.other for b in blocks]),
        reference=np.concatenate([b.reference for b in blocks]),
        u=np.concatenate([b.u for b in blocks]),
        x_target=np.concatenate([b.x_target for b in blocks]),
        source_step=np.concatenate([b.source_step for b in blocks]), image=img, seed=cfg.seed)
