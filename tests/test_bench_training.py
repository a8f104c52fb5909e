"""The training benchmark runs end to end (tiny sizes) and reports what it promises."""

from __future__ import annotations

import numpy as np
import pytest

from tubeaug.bench import training
from tubeaug.errors import ConfigError
from tubeaug.learning.training.config import TrainConfig


@pytest.mark.slow  # worker processes import torch: ~20-50 s
def test_run_reports_both_paths_and_the_profile() -> None:
    out = training.run(samples=128, repeats=1, batch_size=64, extra=(), profile_steps=4)
    for key in ("train_samples_per_s", "train_samples_per_s_fp32_b32"):
        assert out[key] > 0, key
    assert out["train_speedup"] == pytest.approx(
        out["train_samples_per_s"] / out["train_samples_per_s_fp32_b32"])
    assert out["train_speedup_paired"] > 0
    for name in ("fast", "fp32_b32"):  # per core: samples/s over the CPU share, block by block
        rates, shares = out[f"{name}_samples_per_s_all"], [out[f"{name}_cpu_share"]]
        assert out[f"{name}_samples_per_s_per_core"] == pytest.approx(
            rates[0] / shares[0], rel=1e-2)
    assert out["fp32_b32_speedup_per_core"] == 1.0
    assert out["train_speedup_per_core"] == pytest.approx(
        out["fast_samples_per_s_per_core"] / out["fp32_b32_samples_per_s_per_core"])
    assert out["precision"] in ("fp32", "bf16") and out["batch_size"] == 64
    fracs = [out[f"profile_{k}_frac"] for k in ("data", "forward", "backward", "optimizer")]
    assert all(0 <= f <= 1 for f in fracs) and sum(fracs) == pytest.approx(1.0)
    assert "convolution" in out["profile_top_ops"]
    assert out["cpu_model"] and isinstance(out["cpu_native_bf16"], bool)
    with pytest.raises(ConfigError, match="bench.extra"):
        training.run(samples=256, extra=("nope",))


def test_tube_like_samples_and_learning_quality() -> None:
    s = training.tube_like_samples(20, 5, seed=0)
    assert len(s) == 100 and s.image.shape == (100, 1, 64, 64)
    assert np.array_equal(s.source_step, np.repeat(np.arange(20), 5))
    assert training.scaled_lr(128, "sqrt") == pytest.approx(2e-3)
    assert training.scaled_lr(128, "linear") == pytest.approx(4e-3)
    recs = training.learning_quality(batch_sizes=(32,), datasets=("tube",), epochs=2,
                                     samples=300)
    assert len(recs) == 1 and recs[0]["batch_size"] == 32
    assert np.isfinite(recs[0]["val_loss"]) and len(recs[0]["val_curve"]) == 2


def test_every_extra_configuration_is_a_valid_train_config() -> None:
    configs = training._configs(128, 2, 1, tuple(training.EXTRA))
    assert set(configs) == {"fast", "fp32_b32", *training.EXTRA}
    # the main job's batch in fp32, beside the default (bf16 where the CPU has it)
    assert configs["fast_fp32_b32"] == {"batch_size": 32, "threads": 2, "precision": "fp32"}
    assert configs["fast_fp32"]["precision"] == "fp32" and configs["fast_fp32"]["batch_size"] == 128
    main = configs["main_job"]  # the former main job's training: fp32, batch 32, random cameras
    assert (main["precision"], main["batch_size"]) == ("fp32", 32) and main["photometric"]


def test_the_preset_jobs_train_what_their_presets_train() -> None:
    """learn_quick is the main job's run.train and network exactly; _serial differs in the
    prefetch and threads alone; learn_fast is --preset fast's."""
    from tubeaug.configs import load_preset
    from tubeaug.experiments.learn import LearnConfig

    configs = training._configs(128, 1, 1, ("learn_quick", "learn_quick_serial", "learn_fast"))
    for name, preset in (("learn_quick", "quick"), ("learn_fast", "fast")):
        run = load_preset(LearnConfig, "learn", preset).run
        cfg = TrainConfig(**configs[name])
        fields = ("precision", "batch_size", "threads", "photometric", "consistency",
                  "prefetch")
        assert all(getattr(cfg, f) == getattr(run.train, f) for f in fields), name
        assert training.preset_training(preset, {})[1] == run.policy
    quick, serial = configs["learn_quick"], configs["learn_quick_serial"]
    assert quick["prefetch"] and quick["threads"] == 1 and quick["consistency"] is not None
    assert {k: v for k, v in serial.items() if k not in ("prefetch", "threads")} == {
        k: v for k, v in quick.items() if k not in ("prefetch", "threads")}
    assert (serial["prefetch"], serial["threads"]) == (False, 2)
