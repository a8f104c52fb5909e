"""The training hyperparameters (:class:`TrainConfig`), validated where they are defined."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from tubeaug.errors import require
from tubeaug.learning.training.consistency import Consistency
from tubeaug.learning.training.jitter import PhotometricJitter

LR_SCHEDULES = ("constant", "cosine")
PRECISIONS = ("auto", "fp32", "bf16", "fp16")


@dataclass(frozen=True)
class TrainConfig:
    """Training hyperparameters (paper: Adam, lr 1e-3, batch 32, 50 epochs).

    Attributes:
        lr: Adam learning rate.
        batch_size: samples per gradient step.
        epochs: total epochs (a resumed run continues up to this number).
        val_fraction: fraction of time steps held out for validation (0: none).
        aux_weight: weight of the auxiliary state MSE relative to the u MSE.
        weight_decay: Adam L2 penalty.
        seed: seeds the split and the sample order.
        device: "cpu" or "cuda".
        threads: torch CPU threads during training (restored afterwards).
        num_workers: DataLoader worker processes reading lazy datasets (0: read in the training
            process; unused for in-memory data).
        shuffle_window: chunks mixed together by the block shuffle of lazy datasets.
        progress: show a tqdm progress bar with the running loss.
        precision: "auto": bf16 autocast on a CPU with native bf16
            (:func:`tubeaug.machine.native_bf16`), on CUDA bf16 if the GPU supports it, else
            fp16 with a gradient scaler; fp32 otherwise. "fp32", "bf16" (forced; emulated and
            slow on CPUs without native bf16) or "fp16" (CUDA only). Weights, optimizer state
            and the loss stay float32.
        channels_last: channels-last layout of the conv weights and activations (faster with
            oneDNN on the CPU and with cuDNN under AMP; no effect on the state policy).
        fused_optimizer: the fused Adam kernel (False: torch's default implementation).
        in_memory: keep the training set in memory as tensors. None: when ``train`` opens the
            files itself, if their uncompressed size is at most half the memory available now
            (lazy otherwise); a given :class:`PolicyDataset` is used as it is. True: load it
            (also a lazily opened dataset). False: never load a lazy dataset.
        tune_runtime: CPU only: raise glibc's mmap and trim thresholds (once per process, so
            the large activation buffers are reused instead of page-faulted in at every step);
            during the run, freeze the garbage collector's existing objects and flush denormals
            to zero.
        lr_schedule: "constant" (the paper's) or "cosine": the learning rate decays from
            ``lr`` to 0 along a half cosine over all the run's steps (computed from the epoch and
            the step, so a resumed run follows the same schedule).
        photometric: photometric augmentation of each batch's images (a remedy for deployment
            cameras that differ from the renders; :mod:`tubeaug.learning.training.jitter`); None:
            off.
        consistency: a paired invariance loss to light steps on a copy of part of each batch
            (:mod:`tubeaug.learning.training.consistency`); None: none.
        prefetch: prepare the next step's batch (gather, random cameras, consistency copies,
            the policy's fixed input layers) in a background thread on one torch thread while
            the current step trains (:mod:`tubeaug.learning.training.prefetch`): for a run
            that leaves a core free (the main job: ``threads: 1`` and this on 2 cores). The
            same weights bit for bit as without it at ``threads: 1``.
        tensorboard: write each epoch's losses, learning rate and samples/s as TensorBoard
            events into ``out_dir/tensorboard`` (``tensorboard --logdir`` on a parent folder).
    """

    lr: float = 1e-3
    lr_schedule: str = "constant"
    batch_size: int = 32
    epochs: int = 50
    val_fraction: float = 0.1
    aux_weight: float = 1.0
    weight_decay: float = 0.0
    seed: int = 0
    device: str = "cpu"
    threads: int = 1
    num_workers: int = 0
    shuffle_window: int = 16
    progress: bool = True
    precision: str = "auto"
    channels_last: bool = True
    fused_optimizer: bool = True
    in_memory: bool | None = None
    tune_runtime: bool = True
    photometric: PhotometricJitter | None = None
    consistency: Consistency | None = None
    prefetch: bool = False
    tensorboard: bool = True

    def __post_init__(self) -> None:
        require(self.lr > 0, "train.lr", f"must be positive, got {self.lr}")
        require(self.lr_schedule in LR_SCHEDULES, "train.lr_schedule",
                f"must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        require(self.batch_size >= 1, "train.batch_size", f"must be >= 1, got {self.batch_size}")
        require(self.epochs >= 1, "train.epochs", f"must be >= 1, got {self.epochs}")
        require(0 <= self.val_fraction < 1, "train.val_fraction",
                f"must lie in [0, 1), got {self.val_fraction}")
        require(self.aux_weight >= 0, "train.aux_weight", "must be >= 0")
        require(self.weight_decay >= 0, "train.weight_decay", "must be >= 0")
        require(self.device in ("cpu", "cuda"), "train.device",
                f"must be 'cpu' or 'cuda', got {self.device!r}")
        require(self.device != "cuda" or torch.cuda.is_available(), "train.device",
                "cuda requested but torch sees no CUDA device")
        require(self.threads >= 1, "train.threads", f"must be >= 1, got {self.threads}")
        require(self.num_workers >= 0, "train.num_workers", "must be >= 0")
        require(self.shuffle_window >= 1, "train.shuffle_window", "must be >= 1")
        require(self.precision in PRECISIONS, "train.precision",
                f"must be one of {PRECISIONS}, got {self.precision!r}")
        require(self.precision != "fp16" or self.device == "cuda", "train.precision",
                "fp16 needs device 'cuda' (on the CPU use 'bf16' or 'fp32')")
        require(self.precision != "bf16" or self.device != "cuda"
                or torch.cuda.is_bf16_supported(), "train.precision",
                "this CUDA device does not support bf16: use 'fp16' or 'auto'")
        for name in ("channels_last", "fused_optimizer", "tune_runtime", "progress", "prefetch"):
            require(isinstance(getattr(self, name), bool), f"train.{name}",
                    f"must be true or false, got {getattr(self, name)!r}")
        require(self.in_memory is None or isinstance(self.in_memory, bool), "train.in_memory",
                f"must be true, false or null, got {self.in_memory!r}")
