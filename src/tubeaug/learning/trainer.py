"""Supervised training of a policy on dataset files: Adam on the normalised MSE of u plus a
weighted MSE of the auxiliary state, with per-epoch atomic checkpoints and exact resume.

Determinism: the validation split and each epoch's sample order are drawn from generators seeded
by (seed, epoch), not from global state, so a run resumed from the checkpoint of epoch k ends with
the same weights, bit for bit on the CPU, as an uninterrupted run. Global RNG states (torch,
numpy, python, CUDA) are checkpointed too for code that uses them.

Sample order: in-memory datasets are shuffled uniformly; lazily read ones with a block shuffle
(random order of stored chunks, rows shuffled within windows of ``shuffle_window`` chunks), so
each chunk is decoded about once per epoch.
"""

from __future__ import annotations

import dataclasses
import json
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm.auto import tqdm

from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_write_text
from tubeaug.learning.dataset import PolicyDataset
from tubeaug.learning.policy import (
    PolicyNet,
    atomic_torch_save,
    load_policy,
    policy_from_payload,
    policy_payload,
    save_policy,
)

CHECKPOINT_NAME = "checkpoint.pt"
POLICY_NAME = "policy.pt"
HISTORY_NAME = "history.json"
# Fields that change the result: a resumed run must use the same values.
_RESULT_FIELDS = ("lr", "batch_size", "val_fraction", "aux_weight", "seed", "weight_decay",
                  "shuffle_window")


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
        num_workers: DataLoader worker processes (0: read in the training process).
        shuffle_window: chunks mixed together by the block shuffle of lazy datasets.
        progress: show a tqdm progress bar with the running loss.
    """

    lr: float = 1e-3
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

    def __post_init__(self) -> None:
        require(self.lr > 0, "train.lr", f"must be positive, got {self.lr}")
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
    np_state = np.random.get_state()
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


def _as_dataset(datasets: PolicyDataset | str | Path | Sequence[str | Path],
                policy: PolicyNet) -> PolicyDataset:
    if isinstance(datasets, PolicyDataset):
        ds = datasets
    else:
        ds = PolicyDataset(datasets, images="image" in policy.input_keys)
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
    dataset = _as_dataset(datasets, policy)
    train_rows, val_rows = split_indices(dataset, cfg.val_fraction, cfg.seed)
    require(len(train_rows) > 0, "train.datasets", "no training rows")
    fingerprint = {"data": dataset.fingerprint(), "architecture": policy.architecture,
                   "policy_config": dataclasses.asdict(policy.config),
                   "train": {k: getattr(cfg, k) for k in _RESULT_FIELDS}}
    fingerprint = json.loads(json.dumps(fingerprint))  # tuples -> lists, as stored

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

    device = torch.device(cfg.device)
    policy.to(device)
    optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    history: list[EpochRecord] = []
    start = 0
    if state is not None:
        optimizer.load_state_dict(state["optimizer"])
        history = [EpochRecord(**r) for r in json.loads(state["history"])]
        start = int(state["epoch"])
        _set_rng_states(state["rng"])

    old_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    try:
        for epoch in range(start, cfg.epochs):
            record = _run_epoch(policy, dataset, train_rows, val_rows, optimizer, cfg, epoch,
                                device)
            history.append(record)
            ckpt = {"policy": policy_payload(policy), "optimizer": optimizer.state_dict(),
                    "epoch": epoch + 1, "rng": _rng_states(),
                    "fingerprint": json.dumps(fingerprint),
                    "history": json.dumps([dataclasses.asdict(r) for r in history])}
            atomic_torch_save(ckpt, ckpt_path)
            atomic_write_text(out / HISTORY_NAME, ckpt["history"])
            if callback is not None:
                callback(record)
    finally:
        torch.set_num_threads(old_threads)
        policy.to("cpu")
    policy.eval()
    save_policy(policy, policy_path)
    return TrainResult(policy, tuple(history), policy_path, ckpt_path)


def _run_epoch(policy: PolicyNet, dataset: PolicyDataset, train_rows: np.ndarray,
               val_rows: np.ndarray, optimizer: torch.optim.Optimizer, cfg: TrainConfig,
               epoch: int, device: torch.device) -> EpochRecord:
    t0 = time.perf_counter()
    policy.train()
    batches = epoch_batches(dataset, train_rows, cfg, epoch)
    sums = torch.zeros(3, dtype=torch.float64, device=device)
    bar = tqdm(_loader(dataset, batches, cfg), total=len(batches), disable=not cfg.progress,
               desc=f"epoch {epoch + 1}/{cfg.epochs}", leave=False)
    for i, batch in enumerate(bar):
        batch = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
        total, lu, lx = policy.loss(batch, cfg.aux_weight)
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        optimizer.step()
        sums += torch.stack([total, lu, lx]).detach().double() * len(batch["u"])
        if cfg.progress and i % 20 == 0:
            bar.set_postfix(loss=f"{total.item():.4f}")
    bar.close()
    train_loss = (sums / len(train_rows)).cpu().numpy()
    t_train = time.perf_counter() - t0
    val = evaluate_loss(policy, dataset, val_rows, cfg.aux_weight, device=str(device))
    if cfg.progress:
        tqdm.write(f"epoch {epoch + 1}/{cfg.epochs}: train {train_loss[0]:.4f} "
                   f"(u {train_loss[1]:.4f}, aux {train_loss[2]:.4f}), val {val[0]:.4f}")
    return EpochRecord(epoch + 1, *map(float, train_loss), *val,
                       seconds=time.perf_counter() - t0, samples_per_s=len(train_rows) / t_train)
