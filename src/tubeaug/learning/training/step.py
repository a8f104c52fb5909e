"""One training step's machinery: the precision a run computes in, the CPU runtime tuning of a run
(:func:`runtime`), and :class:`StepEngine`, the pieces of one step (gather, prepare, forward,
backward, optimiser step) used by :func:`tubeaug.learning.training.trainer.train` and by the
training benchmark.

Fast path (measured by ``tubeaug.bench.training``, described in ``docs/learning.md``): the
training set is kept in memory as uint8/float32 tensors when it fits and a batch is gathered with
one ``index_select`` per array; the conv input and weights use the channels-last layout; Adam is
the fused kernel; ``precision="auto"`` autocasts to bf16 on a CPU that computes bf16 natively
(AMX-BF16 or AVX512-BF16; emulated bf16 is slower than fp32) and uses AMP on CUDA (bf16, or fp16
with a gradient scaler), fp32 otherwise; glibc's allocator is kept from returning the large
activation buffers to the OS after every step (otherwise each step page-faults them in again).
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import platform
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from tubeaug.learning.data.dataset import PolicyDataset
from tubeaug.learning.networks.policy import PolicyNet
from tubeaug.learning.training.config import TrainConfig
from tubeaug.machine import native_bf16

_DTYPES = {"bf16": torch.bfloat16, "fp16": torch.float16}


def resolve_precision(precision: str, device: str) -> str:
    """The precision a run with ``precision`` uses on ``device``: "fp32", "bf16" or "fp16"."""
    if precision != "auto":
        return precision
    if device == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp16"
    return "bf16" if native_bf16() else "fp32"


_MALLOC_TUNED = False


def _tune_malloc() -> bool:
    """Raise glibc's mmap and trim thresholds to 1 GiB, once per process (a no-op elsewhere).

    With the defaults, buffers of a few MB to tens of MB (the conv activations and their
    gradients) are returned to the OS when freed and page-faulted in again at the next step.
    """
    global _MALLOC_TUNED
    if not _MALLOC_TUNED and platform.system() == "Linux" and platform.libc_ver()[0] == "glibc":
        try:
            libc = ctypes.CDLL("libc.so.6")
            m_trim_threshold, m_mmap_threshold = -1, -3  # from malloc.h
            _MALLOC_TUNED = bool(libc.mallopt(m_mmap_threshold, 1 << 30)
                                 and libc.mallopt(m_trim_threshold, 1 << 30))
        except (OSError, AttributeError):
            pass
    return _MALLOC_TUNED


@contextlib.contextmanager
def runtime(cfg: TrainConfig) -> Iterator[None]:
    """Threads for the run, and the CPU runtime tuning of ``cfg.tune_runtime``: glibc's
    thresholds (see :func:`_tune_malloc`), the objects that exist now frozen out of the garbage
    collector's traversals (unless the caller froze some already), and denormals flushed to zero
    (Adam's second moments of rarely active weights decay into the denormal range in long runs,
    where every operation on them is many times slower)."""
    old_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    tune = cfg.tune_runtime and cfg.device == "cpu"
    frozen = tune and gc.get_freeze_count() == 0
    flushed = False
    if tune:
        _tune_malloc()
        flushed = torch.set_flush_denormal(True)
    if frozen:
        gc.collect()
        gc.freeze()
    try:
        yield
    finally:
        if frozen:
            gc.unfreeze()
        if flushed:
            torch.set_flush_denormal(False)
        torch.set_num_threads(old_threads)


@dataclass(frozen=True)
class Prepared:
    """A training step's batch as :meth:`StepEngine.prepare` makes it: the inputs and labels
    (the images jittered, the fixed input layers computed), the consistency copies' rows
    (``copies``) after the batch's own in every input."""

    batch: dict[str, torch.Tensor]
    copies: int = 0


class StepEngine:
    """The pieces of one training step, used by :func:`tubeaug.learning.training.trainer.train`
    and by the training benchmark's profile: :meth:`gather` (a batch of rows on the device),
    :meth:`prepare` (its random cameras, consistency copies and fixed input layers: what may run
    ahead in another thread), :meth:`forward` (the losses, under autocast), :meth:`backward` and
    :meth:`step` (Adam, through the gradient scaler for fp16).

    Construction moves ``policy`` to the device (channels-last where configured) and, for an
    in-memory dataset, shares its arrays as tensors (on a CUDA device when they fit in a quarter
    of its free memory), so that a batch costs one ``index_select`` per array.
    """

    def __init__(self, policy: PolicyNet, dataset: PolicyDataset, cfg: TrainConfig,
                 precision: str) -> None:
        self.policy, self.dataset, self.cfg, self.precision = policy, dataset, cfg, precision
        self.device = torch.device(cfg.device)
        images = "image" in policy.input_keys
        self.memory_format = (torch.channels_last if cfg.channels_last and images
                              else torch.contiguous_format)
        # Module.to takes a keyword memory_format (documented), which torch's overloads omit.
        policy.to(device=self.device,
                  memory_format=self.memory_format)  # type: ignore[call-overload]
        self.tensors: dict[str, torch.Tensor] | None = None
        if dataset.in_memory:
            self.tensors = dataset.tensors()
            if self.device.type == "cuda":
                need = sum(t.nbytes for t in self.tensors.values())
                if need < torch.cuda.mem_get_info(self.device)[0] / 4:
                    self.tensors = {k: t.to(self.device) for k, t in self.tensors.items()}
        self.optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr,
                                          weight_decay=cfg.weight_decay,
                                          fused=True if cfg.fused_optimizer else None)
        self.scaler = torch.amp.GradScaler("cuda") if precision == "fp16" else None

    def load_optimizer(self, state: dict[str, Any]) -> None:
        """Restore a checkpoint's optimiser state, in the layout of the parameters."""
        self.optimizer.load_state_dict(state)
        for p in self.policy.parameters():
            st = self.optimizer.state.get(p, {})
            for k, v in st.items():
                if isinstance(v, torch.Tensor) and v.shape == p.shape and v.dim() == 4:
                    st[k] = v.contiguous(memory_format=self.memory_format)

    def autocast(self) -> contextlib.AbstractContextManager[Any]:
        """Autocast to the run's low precision (a no-op context for fp32)."""
        if self.precision == "fp32":
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=_DTYPES[self.precision])

    def to_device(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``batch`` on the device, the image in the conv layout."""
        out = {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}
        if "image" in out:
            out["image"] = out["image"].contiguous(memory_format=self.memory_format)
        return out

    def gather(self, rows: np.ndarray) -> dict[str, torch.Tensor]:
        """Rows ``rows`` of the dataset as a batch on the device."""
        if self.tensors is None:
            return self.to_device({k: torch.from_numpy(v)
                                   for k, v in self.dataset.read(rows).items()})
        idx = torch.from_numpy(np.asarray(rows, dtype=np.int64))
        first = next(iter(self.tensors.values()))
        idx = idx.to(first.device, non_blocking=True)
        return self.to_device({k: t.index_select(0, idx) for k, t in self.tensors.items()})

    def prepare(self, batch: dict[str, torch.Tensor], epoch: int, step: int) -> Prepared:
        """Step ``step`` of ``epoch``'s gathered ``batch`` made ready for :meth:`forward`: its
        images through the run's random cameras (``train.photometric``, drawn from the stream
        of (seed, epoch, step)), the consistency copies of its first samples appended
        (``train.consistency``: every other input of those samples repeated with them), and
        the policy's fixed input layers computed (:meth:`PolicyNet.fixed_inputs
        <tubeaug.learning.networks.policy.PolicyNet.fixed_inputs>`, under the run's
        autocast). Reads nothing that a training step changes, so it may run in another
        thread while the previous step trains (``train.prefetch``)."""
        cfg = self.cfg
        k = 0
        if "image" in batch:
            if cfg.photometric is not None:
                seed = np.random.SeedSequence([cfg.seed, epoch, step]).generate_state(1)[0]
                gen = torch.Generator().manual_seed(int(seed))
                batch["image"] = cfg.photometric.apply(batch["image"].cpu(), gen).to(
                    batch["image"].device)
            if cfg.consistency is not None:
                copies = cfg.consistency.copies(batch["image"], cfg.seed, epoch, step)
                k = copies.shape[0]
                batch = {key: torch.cat([v, copies if key == "image" else v[:k]])
                         for key, v in batch.items()}
                batch["image"] = batch["image"].contiguous(memory_format=self.memory_format)
        with self.autocast():
            return Prepared(self.policy.fixed_inputs(batch), k)

    def forward(self, prepared: Prepared) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(total, u, aux) training losses of a prepared batch (float32); with consistency
        copies, the total adds ``train.consistency``'s penalty on them (one forward pass over
        the batch and the copies; the BC losses over the batch alone)."""
        aux = self.cfg.aux_weight
        batch, k = prepared.batch, prepared.copies
        with self.autocast():
            if k == 0:
                return self.policy.loss(batch, aux)
            assert self.cfg.consistency is not None
            u_n, x_n = self.policy.forward_normalized(batch)
            b = u_n.shape[0] - k
            labels = {"u": batch["u"][:b], "state": batch["state"][:b]}
            total, lu, lx = self.policy.bc_loss(u_n[:b], x_n[:b], labels, aux)
            return total + self.cfg.consistency.penalty(u_n, x_n, k, aux), lu, lx

    def backward(self, total: torch.Tensor) -> None:
        """Fresh gradients of ``total``."""
        self.optimizer.zero_grad(set_to_none=True)
        (total if self.scaler is None else self.scaler.scale(total)).backward()

    def step(self) -> None:
        """One optimiser step on the current gradients."""
        if self.scaler is None:
            self.optimizer.step()
        else:
            self.scaler.step(self.optimizer)
            self.scaler.update()


def evaluate_loss(policy: PolicyNet, dataset: PolicyDataset, rows: np.ndarray, aux_weight: float,
                  batch_size: int = 256, device: str = "cpu") -> tuple[float, float, float]:
    """Mean (total, u, aux) normalised MSE of ``policy`` over ``rows`` (NaN if there are none)."""
    if len(rows) == 0:
        return float("nan"), float("nan"), float("nan")
    was_training = policy.training
    policy.eval()
    sums = np.zeros(3)
    with torch.no_grad():
        for lo in range(0, len(rows), batch_size):
            batch = {k: v.to(device) for k, v in dataset[rows[lo:lo + batch_size]].items()}
            parts = policy.loss(batch, aux_weight)
            sums += np.array([float(p) for p in parts]) * len(batch["u"])
    policy.train(was_training)
    total, lu, lx = sums / len(rows)
    return float(total), float(lu), float(lx)
