"""Supervised training of a policy on dataset files: Adam on the normalised MSE of u plus a
weighted MSE of the auxiliary state, with per-epoch atomic checkpoints and exact resume.

Determinism: the validation split and each epoch's sample order are drawn from generators seeded
by (seed, epoch), not from global state, so a run resumed from the checkpoint of epoch k ends with
the same weights, bit for bit on the CPU, as an uninterrupted run. Global RNG states (torch,
numpy, python, CUDA) are checkpointed too for code that uses them.

Sample order: in-memory datasets are shuffled uniformly; lazily read ones with a block shuffle
(random order of stored chunks, rows shuffled within windows of ``shuffle_window`` chunks), so
each chunk is decoded about once per epoch.

The hyperparameters are :class:`~tubeaug.learning.training.config.TrainConfig`; the pieces of a step
and the fast path are in :mod:`tubeaug.learning.training.step` (both re-exported here).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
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

from tubeaug.errors import require
from tubeaug.io import dumps, from_dict, write_json
from tubeaug.learning.data.dataset import PolicyDataset
from tubeaug.learning.networks.policy import (
    PolicyNet,
    atomic_torch_save,
    load_policy,
    policy_from_payload,
    policy_payload,
    save_policy,
    stored_config,
    torch_load,
)
from tubeaug.learning.training.board import Board
from tubeaug.learning.training.config import LR_SCHEDULES, PRECISIONS, TrainConfig
from tubeaug.learning.training.prefetch import ahead
from tubeaug.learning.training.step import (
    Prepared,
    StepEngine,
    evaluate_loss,
    resolve_precision,
    runtime,
)
from tubeaug.machine import available_memory

__all__ = ["CHECKPOINT_NAME", "HISTORY_NAME", "LR_SCHEDULES", "POLICY_NAME", "PRECISIONS",
           "EpochRecord", "StepEngine", "TrainConfig", "TrainResult", "epoch_batches",
           "evaluate_loss", "learning_rate", "prepare_dataset", "resolve_precision", "runtime",
           "split_indices", "train"]

CHECKPOINT_NAME = "checkpoint.pt"
POLICY_NAME = "policy.pt"
HISTORY_NAME = "history.json"
# Fields that change the result: a resumed run must use the same values.
_RESULT_FIELDS = ("lr", "lr_schedule", "batch_size", "val_fraction", "aux_weight", "seed",
                  "weight_decay", "shuffle_window", "photometric", "consistency")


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


def _short(value: Any, limit: int = 240) -> str:
    text = dumps(value, indent=None, sort_keys=False)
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


def prepare_dataset(datasets: PolicyDataset | str | Path | Sequence[str | Path],
                    policy: PolicyNet, cfg: TrainConfig) -> PolicyDataset:
    """The dataset ``train`` trains ``policy`` on: ``datasets`` opened (in memory as
    ``cfg.in_memory`` says) and checked against the policy's inputs.

    Raises:
        ConfigError: images missing or of another size, or reference windows of another length
            than the policy's (field ``train.datasets``).
    """
    if isinstance(datasets, PolicyDataset):
        ds = datasets
        if cfg.in_memory and not ds.in_memory:
            ds = ds.to_memory()
    else:
        images = "image" in policy.input_keys
        if cfg.in_memory is None:
            ds = PolicyDataset(datasets, images=images, in_memory=False)
            avail = available_memory()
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
    dataset = prepare_dataset(datasets, policy, cfg)
    train_rows, val_rows = split_indices(dataset, cfg.val_fraction, cfg.seed)
    require(len(train_rows) > 0, "train.datasets", "no training rows")
    precision = resolve_precision(cfg.precision, cfg.device)
    fingerprint = run_fingerprint(policy, dataset, cfg, precision)
    state = _load_checkpoint(out / CHECKPOINT_NAME, resume, fingerprint, policy)
    if state is None and init_from is not None:
        _init_weights(policy, init_from)
    if not policy.normalizer.is_fitted:
        policy.fit_normalization(dataset.statistics(train_rows))
    try:
        engine = StepEngine(policy, dataset, cfg, precision)
        history, start = _restore(engine, state)
        with runtime(cfg), Board(out / "tensorboard", cfg.tensorboard,
                                 purge_step=start + 1) as board:
            for epoch in range(start, cfg.epochs):
                history.append(_run_epoch(engine, train_rows, val_rows, epoch))
                _log_epoch(board, engine, history[-1])
                _save_checkpoint(out, engine, epoch + 1, fingerprint, history)
                if callback is not None:
                    callback(history[-1])
    finally:
        # Module.to takes a keyword memory_format (documented), which torch's overloads omit.
        policy.to("cpu", memory_format=torch.contiguous_format)  # type: ignore[call-overload]
    policy.eval()
    save_policy(policy, out / POLICY_NAME)
    return TrainResult(policy, tuple(history), out / POLICY_NAME, out / CHECKPOINT_NAME)


def run_fingerprint(policy: PolicyNet, dataset: PolicyDataset, cfg: TrainConfig,
                    precision: str) -> dict[str, Any]:
    """What a checkpoint must match to be resumed (data, architecture, policy config, the
    result fields of ``cfg``) and how the run computes (``impl``: resolved precision, layout,
    optimiser kernel, sample order; a resume with other values continues, not bit for bit),
    as JSON types (tuples as lists), as stored in the checkpoint."""
    impl = {"precision": precision, "channels_last": cfg.channels_last,
            "fused_optimizer": cfg.fused_optimizer,
            "order": "uniform" if dataset.in_memory else "block"}
    if cfg.prefetch:  # (absent when off: the fingerprints of runs before it stay the same)
        impl["prefetch"] = True
    fingerprint = {"data": dataset.fingerprint(), "architecture": policy.architecture,
                   "policy_config": dataclasses.asdict(policy.config),
                   "train": {k: getattr(cfg, k) for k in _RESULT_FIELDS}, "impl": impl}
    data: dict[str, Any] = json.loads(dumps(fingerprint, indent=None, sort_keys=False))
    return data


def _load_checkpoint(path: Path, resume: bool, fingerprint: dict[str, Any],
                     policy: PolicyNet) -> dict[str, Any] | None:
    """The checkpoint at ``path`` (None if there is none), checked against ``fingerprint``;
    its weights are loaded into ``policy``.

    Raises:
        ConfigError: a checkpoint exists without ``resume``, is unreadable, or was made with
            other data, hyperparameters or architecture (field: the path).
    """
    if not path.exists():
        return None
    require(resume, str(path), "a checkpoint exists: pass resume=True to continue it or "
                               "choose an empty output folder")
    state = torch_load(path, "checkpoint")
    require(isinstance(state, dict) and {"fingerprint", "policy"} <= state.keys(), str(path),
            "not a tubeaug training checkpoint")
    stored = json.loads(state["fingerprint"])
    stored["policy_config"] = json.loads(dumps(stored_config(
        stored["policy_config"], int(state["policy"].get("schema_version", 1))), indent=None))
    for key in ("architecture", "policy_config", "train", "data"):
        require(stored[key] == fingerprint[key], str(path),
                f"was made with another {key.replace('_', ' ')}: {_short(stored[key])} "
                f"vs now {_short(fingerprint[key])}")
    loaded = policy_from_payload(state["policy"], str(path), policy.architecture)
    policy.load_state_dict(loaded.state_dict())
    return state


def _init_weights(policy: PolicyNet, init_from: str | Path | PolicyNet) -> None:
    """Incremental training: ``policy`` takes the weights and normalisation of ``init_from``.

    Raises:
        ConfigError: ``init_from`` holds another architecture or config (``train.init_from``).
    """
    src = init_from if isinstance(init_from, PolicyNet) else load_policy(init_from)
    require(src.architecture == policy.architecture and src.config == policy.config,
            "train.init_from", f"holds a {src.architecture} with config {src.config}, "
                               f"training a {policy.architecture} with {policy.config}")
    policy.load_state_dict(src.state_dict())


def _restore(engine: StepEngine, state: dict[str, Any] | None
             ) -> tuple[list[EpochRecord], int]:
    """Optimiser, gradient scaler and RNG states of a checkpoint restored into ``engine`` and
    the process; returns the records of the epochs done and their number (none for a new
    run)."""
    if state is None:
        return [], 0
    engine.load_optimizer(state["optimizer"])
    if engine.scaler is not None and "scaler" in state:
        engine.scaler.load_state_dict(state["scaler"])
    history = [from_dict(EpochRecord, r, "checkpoint.history")
               for r in json.loads(state["history"])]
    _set_rng_states(state["rng"])
    return history, int(state["epoch"])


def _log_epoch(board: Board, engine: StepEngine, record: EpochRecord) -> None:
    """The epoch's losses, learning rate and throughput as TensorBoard scalars."""
    board.scalars(record.epoch, {
        "train/loss": record.train_loss, "train/u_loss": record.train_u_loss,
        "train/aux_loss": record.train_aux_loss, "val/loss": record.val_loss,
        "val/u_loss": record.val_u_loss, "val/aux_loss": record.val_aux_loss,
        "train/lr": engine.optimizer.param_groups[0]["lr"],
        "train/samples_per_s": record.samples_per_s})


def _save_checkpoint(out: Path, engine: StepEngine, epochs_done: int,
                     fingerprint: dict[str, Any], history: list[EpochRecord]) -> None:
    """The checkpoint after ``epochs_done`` epochs (weights, optimiser, RNG states,
    fingerprint, history) and ``history.json``, each written atomically."""
    ckpt = {"policy": policy_payload(engine.policy), "optimizer": engine.optimizer.state_dict(),
            "epoch": epochs_done, "rng": _rng_states(),
            "fingerprint": dumps(fingerprint, indent=None, sort_keys=False),
            "history": dumps(history, indent=None, sort_keys=False)}
    if engine.scaler is not None:
        ckpt["scaler"] = engine.scaler.state_dict()
    atomic_torch_save(ckpt, out / CHECKPOINT_NAME)
    write_json(out / HISTORY_NAME, history, indent=None, sort_keys=False)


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
    prepared = contextlib.closing(ahead((engine.prepare(batch, epoch, i)
                                         for i, batch in enumerate(_batches(engine, batches))),
                                        cfg.prefetch))
    with prepared as ready_batches:
        _train_steps(engine, ready_batches, len(batches), epoch, sums)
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


def _train_steps(engine: StepEngine, ready_batches: Iterator[Prepared], steps: int, epoch: int,
                 sums: torch.Tensor) -> None:
    """Train on an epoch's prepared batches; add each step's (total, u, aux) losses times its
    samples to ``sums``."""
    cfg = engine.cfg
    bar = tqdm(ready_batches, total=steps, disable=not cfg.progress,
               desc=f"epoch {epoch + 1}/{cfg.epochs}", leave=False)
    for i, ready in enumerate(bar):
        lr = learning_rate(cfg, epoch, i, steps)
        for group in engine.optimizer.param_groups:
            group["lr"] = lr
        total, lu, lx = engine.forward(ready)
        engine.backward(total)
        engine.step()
        samples = len(ready.batch["u"]) - ready.copies
        sums += torch.stack([total, lu, lx]).detach().double() * samples
        if cfg.progress and i % 50 == 0:
            bar.set_postfix(loss=f"{total.item():.4f}")  # a device sync only with progress on
    bar.close()
