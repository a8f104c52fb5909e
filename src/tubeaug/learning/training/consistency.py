"""Paired invariance to light steps in training: a consistency loss (``train.consistency``).

Augmenting images with shadows under the same labels teaches invariance only through
independent samples; a policy trained so still moves its thrust command by ~1 m/s^2 when half
of a frame is darker behind a hard edge (``docs/results/shadow-sensitivity/``). The paired
form (the consistency regularisation of semi-supervised learning and of augmented RL, e.g.
Laine & Aila 2017, Hansen et al. 2021's SVEA) shows the network the same sample with and
without the change in the same step and penalises the difference of its outputs directly:
for a fraction of each batch, a copy of the (already jittered) image is laid under a light
step (:class:`~tubeaug.learning.training.jitter.LightPatches`: a half-plane darker behind an
edge of random direction, position and penumbra) and

    loss = BC loss of the batch + weight * mean((y(changed) - stop_gradient(y(original)))^2)

with y both heads' normalised outputs (u and the state, the state weighted by
``train.aux_weight`` as in the BC loss), or one head alone (``state: false``: u, only what
flies held invariant; ``u: false``: the auxiliary state head, u left free). The copies
carry no label of their own: what they teach is that the step changes nothing. The changes are
drawn from their own stream, so the batch's other draws are those of a run without it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from tubeaug.errors import require
from tubeaug.learning.training.jitter import LightPatches

#: the random stream of the consistency copies' light steps (with the seed, epoch and step)
STREAM_CONSISTENCY = 0xC0C5


def _steps_only() -> LightPatches:
    """A hard-edged shadow on every image, no pools, no fall-off (a factor of 1 at the
    corners)."""
    return LightPatches(p_shadow=1.0, shadow=(0.25, 0.8), penumbra_px=(0.5, 4.0), pools=0,
                        falloff=(1.0, 1.0))


@dataclass(frozen=True)
class Consistency:
    """The consistency loss of the module docstring.

    Attributes:
        weight: its weight against the BC loss (> 0).
        fraction: the share of each batch copied under a change (0 < fraction <= 1).
        patches: the change (default: a shadow edge on every copy, factor 0.25-0.8 behind it,
            a penumbra of 0.5-4 px, no pools or fall-off).
        u: whether u's difference is penalised.
        state: whether the state head's difference is penalised (weighted by aux_weight); at
            least one of the two.
    """

    weight: float = 1.0
    fraction: float = 0.5
    patches: LightPatches = field(default_factory=_steps_only)
    u: bool = True
    state: bool = True

    def __post_init__(self) -> None:
        require(math.isfinite(self.weight) and self.weight > 0, "train.consistency.weight",
                f"must be a positive number, got {self.weight}")
        require(0 < self.fraction <= 1, "train.consistency.fraction",
                f"must lie in (0, 1], got {self.fraction}")
        require(self.u or self.state, "train.consistency.state",
                "u and state are both false: the loss would hold no output invariant")

    def copies(self, images: torch.Tensor, seed: int, epoch: int, step: int) -> torch.Tensor:
        """The changed copies (k, 1, H, W) uint8 of the first k = ceil(fraction B) images of a
        batch (B, 1, H, W) uint8, drawn from the stream of (seed, epoch, step)."""
        k = self.rows(images.shape[0])
        state = np.random.SeedSequence([seed, epoch, step, STREAM_CONSISTENCY]).generate_state(1)
        gen = torch.Generator().manual_seed(int(state[0]))
        first = images[:k].cpu()
        on = torch.ones((k, 1, 1, 1))
        log_field = self.patches.log_field(on, (first.shape[-2], first.shape[-1]), gen)
        changed = (first.to(torch.float32) * torch.exp(log_field)).round().clamp(0, 255)
        return changed.to(torch.uint8).to(images.device)

    def rows(self, batch: int) -> int:
        """Copies made of a batch of ``batch`` samples."""
        return max(1, math.ceil(self.fraction * batch))

    def penalty(self, u_n: torch.Tensor, x_n: torch.Tensor, k: int, aux_weight: float
                ) -> torch.Tensor:
        """weight * the mean squared difference of the last k outputs (the copies) from the
        first k (the originals, no gradient), u and aux_weight * state (each only where
        ``u`` / ``state``); ``u_n`` (B + k, 3), ``x_n`` (B + k, 8) normalised."""
        b = u_n.shape[0] - k
        total = u_n.new_zeros(())
        if self.u:
            total = total + torch.mean((u_n[b:] - u_n[:k].detach()) ** 2)
        if self.state:
            total = total + aux_weight * torch.mean((x_n[b:] - x_n[:k].detach()) ** 2)
        return self.weight * total
