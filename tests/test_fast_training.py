"""The fast training path: it learns as well as the baseline fp32 path, bf16 trains, precision
"auto" follows the CPU's capabilities, resume stays bit-identical, and the in-memory gather
returns exactly what the lazy reader does."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from tubeaug import machine
from tubeaug.errors import ConfigError
from tubeaug.learning.data.dataset import PolicyDataset
from tubeaug.learning.data.store import StorageConfig, write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.networks.policy import (
    PolicyConfig,
    StatePolicy,
    VisuomotorPolicy,
    policies_equal,
)
from tubeaug.learning.training import step as train_step
from tubeaug.learning.training.trainer import (
    EpochRecord,
    StepEngine,
    TrainConfig,
    epoch_batches,
    resolve_precision,
    split_indices,
    train,
)
from tubeaug.machine import native_bf16

torch.set_num_threads(1)
TINY = PolicyConfig(image_size=16, conv_channels=(4, 8, 8, 4), hidden=(64, 32))
# today's path before the fast one: fp32, batch 32, contiguous layout, default Adam, no tuning
LEGACY = {"precision": "fp32", "channels_last": False, "fused_optimizer": False,
          "tune_runtime": False}


def _new(seed: int = 0) -> VisuomotorPolicy:
    torch.manual_seed(seed)
    return VisuomotorPolicy(TINY)


def _data(tmp_path: Path, n: int, seed: int, chunk_rows: int = 256) -> Path:
    return write_dataset(tmp_path / f"d{n}-{seed}.h5",
                         samples=[regression_samples(n, seed)],
                         storage=StorageConfig(chunk_rows=chunk_rows))


def _ckpt_impl(run_dir: Path) -> dict:
    state = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=True)
    return json.loads(state["fingerprint"])["impl"]


def test_fast_path_gradients_and_adam_step_equal_the_plain_paths(tmp_path: Path) -> None:
    # the shipped network (64 x 64 images) on one fixed batch: the fast path in fp32
    # (channels-last, fused Adam, runtime tuning) computes the plain path's losses, gradients
    # and first Adam step, to float rounding (other summation orders in the kernels)
    path = write_dataset(tmp_path / "d.h5", samples=[regression_samples(64, 3, image_size=64)])
    rows = np.arange(32)
    runs = []
    for overrides in ({"precision": "fp32"}, LEGACY):
        cfg = TrainConfig(batch_size=32, progress=False, **overrides)  # type: ignore[arg-type]
        torch.manual_seed(0)
        policy = VisuomotorPolicy()
        dataset = PolicyDataset(path, images=True, in_memory=True)
        policy.fit_normalization(dataset.statistics())
        engine = StepEngine(policy, dataset, cfg, "fp32")
        with train_step.runtime(cfg):
            losses = engine.forward(engine.prepare(engine.gather(rows), 0, 0))
            engine.backward(losses[0])
            grads = [p.grad.contiguous().clone() for p in policy.parameters()]
            engine.step()
        runs.append(([float(v) for v in losses], grads,
                     [p.detach().contiguous().clone() for p in policy.parameters()]))
    (fast_loss, fast_grad, fast_w), (plain_loss, plain_grad, plain_w) = runs
    assert fast_loss == pytest.approx(plain_loss, rel=1e-6)
    for f, p in zip(fast_grad, plain_grad, strict=True):
        assert torch.allclose(f, p, rtol=1e-4, atol=1e-6 * float(p.abs().max()))
    # Adam's first step moves each weight by about lr (1e-3) times sign(g): the two steps agree
    # to 1 % of it (tiny gradients, near Adam's eps, carry the largest relative rounding)
    for f, p in zip(fast_w, plain_w, strict=True):
        assert torch.allclose(f, p, rtol=0, atol=1e-5)


def test_fast_path_learns_the_regression_task_as_well_as_fp32(tmp_path: Path) -> None:
    path = _data(tmp_path, 800, seed=1)
    common = {"epochs": 20, "val_fraction": 0.2, "progress": False, "seed": 0}
    old = train(_new(), path, TrainConfig(lr=3e-3, batch_size=32, **LEGACY, **common),
                tmp_path / "old")
    fast = train(_new(), path, TrainConfig(lr=3e-3, batch_size=32, **common), tmp_path / "fast")
    v_old, v_fast = old.history[-1].val_loss, fast.history[-1].val_loss
    first = old.history[0].val_loss  # measured: 1.63 after one epoch, 0.106 after 20 (both)
    assert v_old < 0.15 * first  # the baseline itself learns the task
    assert v_fast < 0.15 * first and v_fast < 1.3 * v_old, (v_fast, v_old)
    assert _ckpt_impl(tmp_path / "fast") == {
        "precision": resolve_precision("auto", "cpu"), "channels_last": True,
        "fused_optimizer": True, "order": "uniform"}
    # the returned policy is back in the default layout, like one trained the old way
    conv = fast.policy.conv[2].weight  # (8, 4, 3, 3): the layouts differ
    assert conv.is_contiguous() and not conv.is_contiguous(memory_format=torch.channels_last)


def test_forced_bf16_gives_finite_decreasing_losses(tmp_path: Path) -> None:
    path = _data(tmp_path, 400, seed=2)
    result = train(_new(), path, TrainConfig(epochs=6, lr=3e-3, precision="bf16",
                                             progress=False), tmp_path / "bf16")
    train_losses = [r.train_loss for r in result.history]
    val_losses = [r.val_loss for r in result.history]
    assert np.isfinite(train_losses).all() and np.isfinite(val_losses).all()
    assert all(b < a for a, b in zip(train_losses, train_losses[1:], strict=False))
    assert train_losses[-1] < 0.5 * train_losses[0] and val_losses[-1] < val_losses[0]
    assert _ckpt_impl(tmp_path / "bf16")["precision"] == "bf16"
    # weights stay float32; autocast only lowers the matrix products
    assert all(p.dtype == torch.float32 for p in result.policy.parameters())


def test_auto_precision_follows_the_cpu(monkeypatch: pytest.MonkeyPatch,
                                        tmp_path: Path) -> None:
    monkeypatch.setattr(train_step, "native_bf16", lambda: False)
    assert resolve_precision("auto", "cpu") == "fp32"
    monkeypatch.setattr(train_step, "native_bf16", lambda: True)
    assert resolve_precision("auto", "cpu") == "bf16"
    for explicit in ("fp32", "bf16"):
        assert resolve_precision(explicit, "cpu") == explicit
    # train() uses what the detection says
    path = _data(tmp_path, 200, seed=3)
    train(_new(), path, TrainConfig(epochs=1, progress=False), tmp_path / "auto")
    assert _ckpt_impl(tmp_path / "auto")["precision"] == "bf16"
    # CUDA: bf16 where the GPU has it, else fp16 (with a gradient scaler)
    monkeypatch.setattr(torch.cuda, "is_bf16_supported", lambda *a, **k: True)
    assert resolve_precision("auto", "cuda") == "bf16"
    monkeypatch.setattr(torch.cuda, "is_bf16_supported", lambda *a, **k: False)
    assert resolve_precision("auto", "cuda") == "fp16"


def test_native_bf16_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    caps = {"avx512_f": True, "avx512_bf16": False, "amx_bf16": False}
    monkeypatch.setattr(torch.cpu, "get_capabilities", lambda: caps)
    assert not native_bf16()
    caps["amx_bf16"] = True
    assert native_bf16()
    caps.update(amx_bf16=False, avx512_bf16=True)
    assert native_bf16()
    # without torch's answer: the flags of /proc/cpuinfo
    monkeypatch.setattr(torch.cpu, "get_capabilities", lambda: {})
    monkeypatch.setattr(machine, "cpu_flags", lambda: frozenset({"avx512f", "avx512bw"}))
    assert not native_bf16()
    monkeypatch.setattr(machine, "cpu_flags", lambda: frozenset({"avx512f", "avx512_bf16"}))
    assert native_bf16()


def test_native_bf16_detection_agrees_with_cpuinfo() -> None:
    flags = machine.cpu_flags()
    if not flags:
        pytest.skip("no /proc/cpuinfo")
    assert native_bf16() == bool({"amx_bf16", "avx512_bf16"} & flags)


class _Interrupt(RuntimeError):
    pass


@pytest.mark.parametrize("precision", ["auto", "bf16"])
def test_resume_after_an_interrupted_epoch_is_bit_identical(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, precision: str) -> None:
    path = _data(tmp_path, 300, seed=4)
    cfg = TrainConfig(epochs=3, batch_size=64, lr=2e-3, precision=precision, progress=False,
                      seed=5)
    full = train(_new(), path, cfg, tmp_path / "full")
    steps_per_epoch = len(epoch_batches(PolicyDataset(path), split_indices(
        PolicyDataset(path), cfg.val_fraction, cfg.seed)[0], cfg, 0))
    calls = {"n": 0}
    real_step = StepEngine.step

    def failing_step(self: StepEngine) -> None:
        calls["n"] += 1
        if calls["n"] == 2 * steps_per_epoch + 2:  # in the middle of the third epoch
            raise _Interrupt
        real_step(self)

    monkeypatch.setattr(StepEngine, "step", failing_step)
    with pytest.raises(_Interrupt):
        train(_new(), path, cfg, tmp_path / "cut")
    monkeypatch.setattr(StepEngine, "step", real_step)
    seen: list[int] = []
    resumed = train(_new(seed=99), path, cfg, tmp_path / "cut", resume=True,
                    callback=lambda r: seen.append(r.epoch))
    assert seen == [3]
    assert policies_equal(resumed.policy, full.policy)  # bit for bit
    assert [r.train_loss for r in resumed.history] == [r.train_loss for r in full.history]


def test_resume_of_a_checkpoint_made_with_another_layout_continues(tmp_path: Path) -> None:
    path = _data(tmp_path, 200, seed=6)
    stop = TrainConfig(epochs=1, channels_last=False, fused_optimizer=False, progress=False)
    train(_new(), path, stop, tmp_path / "run")
    more = TrainConfig(epochs=2, progress=False)  # channels-last and fused now
    result = train(_new(), path, more, tmp_path / "run", resume=True)
    assert [r.epoch for r in result.history] == [1, 2]
    assert np.isfinite(result.history[-1].train_loss)
    assert result.history[-1].train_loss < result.history[0].train_loss


def test_in_memory_and_lazy_datasets_give_the_same_batches(tmp_path: Path) -> None:
    path = _data(tmp_path, 700, seed=7, chunk_rows=64)
    lazy = PolicyDataset(path, in_memory=False, cache_mb=0.05)
    mem = PolicyDataset(path, in_memory=True)
    assert not lazy.in_memory and lazy.to_memory().in_memory and mem.to_memory() is mem
    cfg = TrainConfig(batch_size=48, progress=False, seed=3)
    rows = split_indices(mem, cfg.val_fraction, cfg.seed)[0]
    policy = _new()
    e_mem = StepEngine(policy, mem, cfg, "fp32")
    e_lazy = StepEngine(policy, lazy, cfg, "fp32")
    assert e_mem.tensors is not None and e_lazy.tensors is None
    for epoch in (0, 1):
        batches = epoch_batches(mem, rows, cfg, epoch)
        assert np.array_equal(np.sort(np.concatenate(batches)), rows)
        for b in batches:
            a, c = e_mem.gather(b), e_lazy.gather(b)
            assert a.keys() == c.keys() == set(mem.keys)
            for k in a:
                assert a[k].dtype == c[k].dtype and torch.equal(a[k], c[k]), k
            assert a["image"].dtype == torch.uint8
    # the tensors share the dataset's memory (no copy), rows in file order
    t = mem.tensors()
    assert t["image"].data_ptr() == torch.from_numpy(mem._memory["image"]).data_ptr()
    assert torch.equal(t["u"], lazy[np.arange(len(lazy))]["u"])
    with pytest.raises(ConfigError, match="dataset.in_memory"):
        lazy.tensors()


def test_same_seed_same_run_from_a_lazy_or_an_in_memory_dataset(tmp_path: Path) -> None:
    path = _data(tmp_path, 300, seed=8, chunk_rows=32)
    cfg = TrainConfig(epochs=2, batch_size=32, in_memory=True, progress=False, seed=1)
    a = train(_new(), PolicyDataset(path, in_memory=False), cfg, tmp_path / "a")
    b = train(_new(), PolicyDataset(path, in_memory=True), cfg, tmp_path / "b")
    c = train(_new(), path, cfg, tmp_path / "c")
    assert policies_equal(a.policy, b.policy) and policies_equal(a.policy, c.policy)
    # kept lazy: block shuffle, still learns
    lazy_cfg = TrainConfig(epochs=2, batch_size=32, in_memory=False, progress=False, seed=1)
    d = train(_new(), path, lazy_cfg, tmp_path / "d")
    assert _ckpt_impl(tmp_path / "d")["order"] == "block"
    assert d.history[-1].train_loss < d.history[0].train_loss


def test_state_policy_and_dataloader_workers_on_the_fast_path(tmp_path: Path) -> None:
    path = write_dataset(tmp_path / "sa.h5", samples=[regression_samples(300, 9, images=False)])
    result = train(StatePolicy(PolicyConfig(hidden=(32, 32))), path,
                   TrainConfig(epochs=2, in_memory=False, num_workers=1, progress=False),
                   tmp_path / "sa")
    assert result.history[-1].train_loss < result.history[0].train_loss


def test_fast_path_config_validation() -> None:
    with pytest.raises(ConfigError, match="train.precision"):
        TrainConfig(precision="fp64")
    with pytest.raises(ConfigError, match="train.precision.*cuda"):
        TrainConfig(precision="fp16")
    with pytest.raises(ConfigError, match="train.channels_last"):
        TrainConfig(channels_last="yes")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="train.fused_optimizer"):
        TrainConfig(fused_optimizer=1)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="train.in_memory"):
        TrainConfig(in_memory="auto")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="train.tune_runtime"):
        TrainConfig(tune_runtime=None)  # type: ignore[arg-type]


def test_callback_records_are_epoch_records(tmp_path: Path) -> None:
    path = _data(tmp_path, 200, seed=10)
    got: list[EpochRecord] = []
    train(_new(), path, TrainConfig(epochs=1, progress=False), tmp_path / "r", callback=got.append)
    assert len(got) == 1 and got[0].samples_per_s > 0


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
@pytest.mark.parametrize("precision", ["auto", "fp16"])
def test_cuda_amp_trains(tmp_path: Path, precision: str) -> None:
    path = _data(tmp_path, 400, seed=11)
    cfg = TrainConfig(epochs=4, lr=3e-3, device="cuda", precision=precision, progress=False)
    result = train(_new(), path, cfg, tmp_path / precision)
    losses = [r.train_loss for r in result.history]
    assert np.isfinite(losses).all() and losses[-1] < 0.5 * losses[0]
    impl = _ckpt_impl(tmp_path / precision)
    want = {"auto": "bf16" if torch.cuda.is_bf16_supported() else "fp16", "fp16": "fp16"}
    assert impl["precision"] == want[precision]
    # resumable with the scaler's state
    more = train(_new(), path, dataclasses.replace(cfg, epochs=5), tmp_path / precision,
                 resume=True)
    assert len(more.history) == 5 and np.isfinite(more.history[-1].train_loss)
