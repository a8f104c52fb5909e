"""Supervised training of a policy on dataset files: Adam on the normalised MSE of u plus a
weighted MSE of the auxiliary state, with per-epoch atomic checkpoints and exact resume.

Determinism: the validation split and each epoch's sample order are drawn from generators seeded
by (seed, epoch), not from global state, so a run resumed from the checkpoint of epoch k ends with
the same weights, bit for bit on the CPU, as an uninterrupted run. Global RNG states (torch,
numpy, python, CUDA) are checkpointed too for code that uses them.

Sample order: in-memory datasets are shuffled uniformly; lazily read ones with a block shuffle
(random order of stored chunks, rows shuffled within windows of ``shuffle_window`` chunks), so
each chunk is decoded about once per epoch.

Fast path (measured in ``tubeaug.bench.training``, described in ``docs/learning.md``): the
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
import dataclasses
import gc
import json
import math
import platform
import random
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm.auto import tqdm

from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_write_text, to_jsonable
from tubeaug.learning.board import Board
from tubeaug.learning.dataset import PolicyDataset
from tubeaug.learning.jitter import PhotometricJitter
from tubeaug.learning.policy import (
    PolicyNet,
    atomic_torch_save,
    load_policy,
    policy_from_payload,
    policy_payload,
    save_policy,
)
from tubeaug.machine import cpu_flags

LR_SCHEDULES = ("constant", "cosine")
CHECKPOINT_NAME = "checkpoint.pt"
POLICY_NAME = "policy.pt"
HISTORY_NAME = "history.json"
# Fields that change the result: a resumed run must use the same values.
_RESULT_FIELDS = ("lr", "lr_schedule", "batch_size", "val_fraction", "aux_weight", "seed",
                  "weight_decay", "shuffle_window", "photometric")
PRECISIONS = ("auto", "fp32", "bf16", "fp16")
_DTYPES = {"bf16": torch.bfloat16, "fp16": torch.float16}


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
        precision: "auto": bf16 autocast on a CPU with native bf16 (see :func:`cpu_native_bf16`),
            on CUDA bf16 if the GPU supports it, else fp16 with a gradient scaler; fp32
            otherwise. "fp32", "bf16" (forced; emulated and slow on CPUs without native bf16)
            or "fp16" (CUDA only). Weights, optimizer state and the loss stay float32.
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
            cameras that differ from the renders; :mod:`tubeaug.learning.jitter`); None: off.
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
        for name in ("channels_last", "fused_optimizer", "tune_runtime", "progress"):
            require(isinstance(getattr(self, name), bool), f"train.{name}",
                    f"must be true or false, got {getattr(self, name)!r}")
        require(self.in_memory is None or isinstance(self.in_memory, bool), "train.in_memory",
                f"must be true, false or null, got {self.in_memory!r}")


def cpu_native_bf16() -> bool:
    """Whether this CPU computes bf16 matrix products natively (x86 AMX-BF16 or AVX512-BF16).

    Asks torch's cpuinfo-based ``torch.cpu.get_capabilities()`` and falls back to the flags in
    /proc/cpuinfo. Not ``torch.ops.mkldnn._is_mkldnn_bf16_supported()``: that is true on any
    AVX-512 CPU, where oneDNN emulates bf16 (measured slower than fp32 there).
    """
    try:
        caps = torch.cpu.get_capabilities()
        if "amx_bf16" in caps or "avx512_bf16" in caps:
            return bool(caps.get("amx_bf16") or caps.get("avx512_bf16"))
    except Exception:  # older torch or a platform cpuinfo does not know
        pass
    flags = cpu_flags()
    return "amx_bf16" in flags or "avx512_bf16" in flags


def resolve_precision(precision: str, device: str) -> str:
    """The precision a run with ``precision`` uses on ``device``: "fp32", "bf16" or "fp16"."""
    if precision != "auto":
        return precision
    if device == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp16"
    return "bf16" if cpu_native_bf16() else "fp32"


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
def _runtime(cfg: TrainConfig) -> Iterator[None]:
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
class EpochRecord:
    """Losses (normalised MSE) and throughput of one finished epoch (epochs count from 1)."""

    epoch: int
    train_loss: float
    train_u_loss: float
    train_aux_loss: float
    val_loss: float  # NaN without a validation split
    val_u_loss: float
    val_aux_loss: float
    seconds: float
    samples_per_s: float  # training steps only


@dataclass(frozen=True)
class TrainResult:
    """The trained policy (on the CPU, eval mode) and where its files are."""

    policy: PolicyNet
    history: tuple[EpochRecord, ...]
    policy_path: Path
    checkpoint_path: Path


def split_indices(dataset: PolicyDataset, val_fraction: float, seed: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(train, val) row indices, sorted; whole time steps go to one side."""
    groups = dataset.group_ids()
    n_groups = int(groups.max()) + 1
    n_val = int(round(val_fraction * n_groups))
    if val_fraction > 0:
        require(n_groups >= 2, "train.val_fraction", "a validation split needs >= 2 time steps")
        n_val = min(max(n_val, 1), n_groups - 1)
    rng = np.random.default_rng([seed, 0x5EED])
    is_val = np.zeros(n_groups, dtype=bool)
    is_val[rng.permutation(n_groups)[:n_val]] = True
    rows = np.arange(len(dataset))
    return rows[~is_val[groups]], rows[is_val[groups]]


def epoch_batches(dataset: PolicyDataset, rows: np.ndarray, cfg: TrainConfig, epoch: int
                  ) -> list[np.ndarray]:
    """Index batches of one epoch (deterministic in seed and epoch)."""
    rng = np.random.default_rng([cfg.seed, epoch])
    if dataset.in_memory:
        order = rows[rng.permutation(len(rows))]
    else:
        blocks = dataset.block_ids()[rows]
        starts = np.flatnonzero(np.r_[True, blocks[1:] != blocks[:-1]])
        pieces = np.split(rows, starts[1:])
        pieces = [pieces[i] for i in rng.permutation(len(pieces))]
        w = cfg.shuffle_window
        order = np.concatenate([rng.permutation(np.concatenate(pieces[i:i + w]))
                                for i in range(0, len(pieces), w)])
    return [order[i:i + cfg.batch_size] for i in range(0, len(order), cfg.batch_size)]


def _loader(dataset: PolicyDataset, batches: list[np.ndarray], cfg: TrainConfig) -> DataLoader:
    return DataLoader(dataset, batch_size=None, sampler=batches, num_workers=cfg.num_workers,
                      pin_memory=cfg.device == "cuda")


class StepEngine:
    """The pieces of one training step, used by :func:`train` and by the training benchmark's
    profile: :meth:`gather` (a batch of rows on the device), :meth:`forward` (the losses, under
    autocast), :meth:`backward` and :meth:`step` (Adam, through the gradient scaler for fp16).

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

    def forward(self, batch: dict[str, torch.Tensor]
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(total, u, aux) training losses of ``batch`` (float32)."""
        with self.autocast():
            return self.policy.loss(batch, self.cfg.aux_weight)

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


def _short(value: Any, limit: int = 240) -> str:
    text = json.dumps(value)
    return text if len(text) <= limit else text[:limit] + " ..."


def _rng_states() -> dict[str, Any]:
    np_state = np.random.get_state(legacy=True)
    if not isinstance(np_state, tuple):  # the global generator is always the legacy MT19937
        raise TypeError(f"unexpected numpy global RNG state {type(np_state).__name__}")
    states: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": [np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *np_state[2:]],
        "python": random.getstate(),
    }
    if torch.cuda.is_available():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def _set_rng_states(states: dict[str, Any]) -> None:
    torch.set_rng_state(states["torch"])
    name, keys, *rest = states["numpy"]
    np.random.set_state((name, keys.numpy().astype(np.uint32), *rest))
    version, internal, gauss = states["python"]
    random.setstate((version, tuple(internal), gauss))
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


def _available_memory() -> int | None:
    """Bytes of memory available to new allocations (Linux MemAvailable; None elsewhere)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _as_dataset(datasets: PolicyDataset | str | Path | Sequence[str | Path],
                policy: PolicyNet, cfg: TrainConfig) -> PolicyDataset:
    if isinstance(datasets, PolicyDataset):
        ds = datasets
        if cfg.in_memory and not ds.in_memory:
            ds = ds.to_memory()
    else:
        images = "image" in policy.input_keys
        if cfg.in_memory is None:
            ds = PolicyDataset(datasets, images=images, in_memory=False)
            avail = _available_memory()
            fits = ds.nbytes <= avail / 2 if avail is not None else ds.nbytes <= 2**31
            if fits:
                ds = ds.to_memory()
        else:
            ds = PolicyDataset(datasets, images=images, in_memory=cfg.in_memory)
    if "image" in policy.input_keys:
        require(ds.has_image, "train.datasets", f"a {policy.architecture} needs images; the "
                                                "dataset holds state-only samples")
        side = policy.config.image_size
        require(ds.image_shape == (1, side, side), "train.datasets",
                f"images {ds.image_shape} do not match the policy's (1, {side}, {side})")
    require(ds.window == policy.config.window, "train.datasets",
            f"reference windows of {ds.window} states, the policy expects {policy.config.window}")
    return ds


def train(policy: PolicyNet, datasets: PolicyDataset | str | Path | Sequence[str | Path],
          cfg: TrainConfig, out_dir: str | Path, *, resume: bool = False,
          init_from: str | Path | PolicyNet | None = None,
          callback: Callable[[EpochRecord], None] | None = None) -> TrainResult:
    """Train ``policy`` in place and write ``out_dir``/{checkpoint.pt, policy.pt, history.json}.

    Args:
        policy: the network to train (its architecture and config define the run).
        datasets: a :class:`PolicyDataset` or dataset file path(s).
        cfg: hyperparameters.
        out_dir: created if missing; a checkpoint is written atomically after every epoch.
        resume: continue from ``out_dir``'s checkpoint if there is one (otherwise start anew).
        init_from: incremental training: start from this policy's weights and normalisation
            (a policy, a policy file or a checkpoint) instead of the given initialisation.
        callback: called with each finished epoch's record after its checkpoint is written.

    Normalisation statistics are computed from the training rows unless the policy already has
    them (from ``init_from`` or a loaded policy), which are then kept.

    Raises:
        ConfigError: bad config or data, an existing checkpoint without ``resume``, or a
            checkpoint made with other data, hyperparameters or architecture.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path, policy_path = out / CHECKPOINT_NAME, out / POLICY_NAME
    dataset = _as_dataset(datasets, policy, cfg)
    train_rows, val_rows = split_indices(dataset, cfg.val_fraction, cfg.seed)
    require(len(train_rows) > 0, "train.datasets", "no training rows")
    precision = resolve_precision(cfg.precision, cfg.device)
    # How the run computes (resolved): changes the rounding or the sample order, not what is
    # learned. Recorded in the checkpoint; a resume with other values continues, not bit for bit.
    impl = {"precision": precision, "channels_last": cfg.channels_last,
            "fused_optimizer": cfg.fused_optimizer,
            "order": "uniform" if dataset.in_memory else "block"}
    fingerprint = {"data": dataset.fingerprint(), "architecture": policy.architecture,
                   "policy_config": dataclasses.asdict(policy.config),
                   "train": {k: getattr(cfg, k) for k in _RESULT_FIELDS}, "impl": impl}
    fingerprint = json.loads(json.dumps(to_jsonable(fingerprint)))  # tuples -> lists, as stored

    state = None
    if ckpt_path.exists():
        require(resume, str(ckpt_path), "a checkpoint exists: pass resume=True to continue it or "
                                        "choose an empty output folder")
        try:
            state = torch.load(ckpt_path, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise ConfigError(str(ckpt_path), f"cannot read the checkpoint ({exc})") from exc
        stored = json.loads(state["fingerprint"])
        for key in ("architecture", "policy_config", "train", "data"):
            require(stored[key] == fingerprint[key], str(ckpt_path),
                    f"was made with another {key.replace('_', ' ')}: {_short(stored[key])} "
                    f"vs now {_short(fingerprint[key])}")
        loaded = policy_from_payload(state["policy"], str(ckpt_path), policy.architecture)
        policy.load_state_dict(loaded.state_dict())
    elif init_from is not None:
        src = init_from if isinstance(init_from, PolicyNet) else load_policy(init_from)
        require(src.architecture == policy.architecture and src.config == policy.config,
                "train.init_from", f"holds a {src.architecture} with config {src.config}, "
                                   f"training a {policy.architecture} with {policy.config}")
        policy.load_state_dict(src.state_dict())

    if not policy.normalizer.is_fitted:
        policy.fit_normalization(dataset.statistics(train_rows))

    history: list[EpochRecord] = []
    start = 0
    try:
        engine = StepEngine(policy, dataset, cfg, precision)
        if state is not None:
            engine.load_optimizer(state["optimizer"])
            if engine.scaler is not None and "scaler" in state:
                engine.scaler.load_state_dict(state["scaler"])
            history = [EpochRecord(**r) for r in json.loads(state["history"])]
            start = int(state["epoch"])
            _set_rng_states(state["rng"])
        with _runtime(cfg), Board(out / "tensorboard", cfg.tensorboard, purge_step=start + 1
                                  ) as board:
            for epoch in range(start, cfg.epochs):
                record = _run_epoch(engine, train_rows, val_rows, epoch)
                history.append(record)
                board.scalars(record.epoch, {
                    "train/loss": record.train_loss, "train/u_loss": record.train_u_loss,
                    "train/aux_loss": record.train_aux_loss, "val/loss": record.val_loss,
                    "val/u_loss": record.val_u_loss, "val/aux_loss": record.val_aux_loss,
                    "train/lr": engine.optimizer.param_groups[0]["lr"],
                    "train/samples_per_s": record.samples_per_s})
                ckpt = {"policy": policy_payload(policy),
                        "optimizer": engine.optimizer.state_dict(),
                        "epoch": epoch + 1, "rng": _rng_states(),
                        "fingerprint": json.dumps(fingerprint),
                        "history": json.dumps([dataclasses.asdict(r) for r in history])}
                if engine.scaler is not None:
                    ckpt["scaler"] = engine.scaler.state_dict()
                atomic_torch_save(ckpt, ckpt_path)
                atomic_write_text(out / HISTORY_NAME, json.dumps(
                    [dataclasses.asdict(r) for r in history]))
                if callback is not None:
                    callback(record)
    finally:
        # Module.to takes a keyword memory_format (documented), which torch's overloads omit.
        policy.to("cpu", memory_format=torch.contiguous_format)  # type: ignore[call-overload]
    policy.eval()
    save_policy(policy, policy_path)
    return TrainResult(policy, tuple(history), policy_path, ckpt_path)


def _batches(engine: StepEngine, batches: list[np.ndarray]) -> Iterator[dict[str, torch.Tensor]]:
    """The epoch's batches on the device: gathered in this process, or read by DataLoader
    workers for a lazy dataset with ``num_workers`` > 0."""
    if engine.tensors is None and engine.cfg.num_workers > 0:
        for batch in _loader(engine.dataset, batches, engine.cfg):
            yield engine.to_device(batch)
    else:
        for rows in batches:
            yield engine.gather(rows)


def learning_rate(cfg: TrainConfig, epoch: int, step: int, steps_per_epoch: int) -> float:
    """The learning rate of ``step`` of ``epoch`` (both from 0) under ``cfg.lr_schedule``."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    done = (epoch * steps_per_epoch + step) / max(cfg.epochs * steps_per_epoch, 1)
    return 0.5 * cfg.lr * (1.0 + math.cos(math.pi * done))


def _run_epoch(engine: StepEngine, train_rows: np.ndarray, val_rows: np.ndarray, epoch: int
               ) -> EpochRecord:
    cfg, policy, device = engine.cfg, engine.policy, engine.device
    t0 = time.perf_counter()
    policy.train()
    batches = epoch_batches(engine.dataset, train_rows, cfg, epoch)
    sums = torch.zeros(3, dtype=torch.float64, device=device)
    bar = tqdm(_batches(engine, batches), total=len(batches), disable=not cfg.progress,
               desc=f"epoch {epoch + 1}/{cfg.epochs}", leave=False)
    for i, batch in enumerate(bar):
        lr = learning_rate(cfg, epoch, i, len(batches))
        for group in engine.optimizer.param_groups:
            group["lr"] = lr
        if cfg.photometric is not None and "image" in batch:
            seed = np.random.SeedSequence([cfg.seed, epoch, i]).generate_state(1)[0]
            gen = torch.Generator().manual_seed(int(seed))
            batch["image"] = cfg.photometric.apply(batch["image"].cpu(), gen).to(
                batch["image"].device)
        total, lu, lx = engine.forward(batch)
        engine.backward(total)
        engine.step()
        sums += torch.stack([total, lu, lx]).detach().double() * len(batch["u"])
        if cfg.progress and i % 50 == 0:
            bar.set_postfix(loss=f"{total.item():.4f}")  # a device sync only with progress on
    bar.close()
    train_loss = (sums / len(train_rows)).cpu().numpy()
    t_train = time.perf_counter() - t0
    val = evaluate_loss(policy, engine.dataset, val_rows, cfg.aux_weight, device=str(device))
    if cfg.progress:
        tqdm.write(f"epoch {epoch + 1}/{cfg.epochs}: train {train_loss[0]:.4f} "
                   f"(u {train_loss[1]:.4f}, aux {train_loss[2]:.4f}), val {val[0]:.4f}")
    return EpochRecord(epoch + 1,
                       train_loss=float(train_loss[0]), train_u_loss=float(train_loss[1]),
                       train_aux_loss=float(train_loss[2]),
                       val_loss=val[0], val_u_loss=val[1], val_aux_loss=val[2],
                       seconds=time.perf_counter() - t0, samples_per_s=len(train_rows) / t_train)
