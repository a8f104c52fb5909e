"""A file that cannot be read is refused in one line that names the file and says why: a garbage
or cut-short policy file, weights that do not fit their network (which tensors, which shapes),
a training checkpoint, an ONNX model, an episode-pair file."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tubeaug.cli import main
from tubeaug.errors import ConfigError, one_line
from tubeaug.eval.pair import EpisodePair
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.networks.policy import (
    PolicyConfig,
    VisuomotorPolicy,
    load_policy,
    save_policy,
    state_dict_mismatch,
)
from tubeaug.learning.training.trainer import CHECKPOINT_NAME, TrainConfig, train

TINY = PolicyConfig(image_size=16, conv_channels=(4, 8, 8, 4), hidden=(32, 16))


def refusal(path: Path, call: object) -> str:
    """The ConfigError message of ``call()``, checked to be one line naming ``path``."""
    with pytest.raises(ConfigError) as info:
        call()  # type: ignore[operator]
    message = str(info.value)
    assert "\n" not in message and str(path) in message, message
    return message


def cli_refusal(argv: list[str], path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """stderr of ``tubeaug ARGV``: exit 2, exactly one line, naming ``path``."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tubeaug: error: ") and str(path) in err, err
    return err


def garbage(path: Path) -> Path:
    path.write_bytes(b"not a policy at all\n" * 20)
    return path


def test_a_garbage_policy_file_is_one_line_in_the_replay_command(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = garbage(tmp_path / "policy.pt")
    err = cli_refusal(["replay", "--out", str(tmp_path / "x.mp4"), "--policy", str(bad)], bad,
                      capsys)
    assert "cannot read the policy file: not PyTorch weights (Unsupported operand" in err
    onnx = garbage(tmp_path / "policy.onnx")
    err = cli_refusal(["replay", "--out", str(tmp_path / "x.mp4"), "--policy", str(onnx)], onnx,
                      capsys)
    assert "cannot load the ONNX model" in err and "INVALID_PROTOBUF" in err


def test_a_cut_short_or_empty_policy_file_says_so(tmp_path: Path) -> None:
    good = save_policy(VisuomotorPolicy(TINY), tmp_path / "good.pt")
    cut = tmp_path / "cut.pt"
    for size in (200, good.stat().st_size // 2):
        cut.write_bytes(good.read_bytes()[:size])
        reason = refusal(cut, lambda: load_policy(cut)).split(f"{cut}: ", 1)[1]
        assert reason.startswith("cannot read the policy file: ") and len(reason) < 200
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    assert refusal(empty, lambda: load_policy(empty)).endswith("the policy file is empty")


def test_weights_that_do_not_fit_name_the_tensors_and_shapes_on_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = save_policy(VisuomotorPolicy(TINY), tmp_path / "policy.pt")
    blob = torch.load(path, weights_only=True)
    blob["config"]["conv_channels"] = (8, 16, 8, 4)  # the file's weights: (4, 8, 8, 4)
    torch.save(blob, path)
    stored = blob["state_dict"]
    expected = VisuomotorPolicy(PolicyConfig(image_size=16, conv_channels=(8, 16, 8, 4),
                                             hidden=(32, 16))).state_dict()
    differ = [k for k in expected if stored[k].shape != expected[k].shape]
    assert len(differ) > 3
    first = differ[0]
    message = refusal(path, lambda: load_policy(path))
    assert (f"weights do not fit a VisuomotorPolicy with its stored config: {first}: "
            f"{tuple(stored[first].shape)} in the file, {tuple(expected[first].shape)} expected"
            ) in message
    assert message.endswith(f"; and {len(differ) - 3} more") and message.count(" expected") == 3
    err = cli_refusal(["replay", "--out", str(tmp_path / "x.mp4"), "--policy", str(path)], path,
                      capsys)
    assert f"{first}: {tuple(stored[first].shape)} in the file" in err


def test_missing_and_unexpected_weights_are_named() -> None:
    expected = {"a": torch.zeros(2), "b": torch.zeros(3), "c": torch.zeros(1)}
    stored = {"a": torch.zeros(2, 1), "c": torch.zeros(1), "z": torch.zeros(1)}
    assert state_dict_mismatch(expected, stored) == (
        "a: (2, 1) in the file, (2,) expected; missing b; unexpected z")
    assert state_dict_mismatch(expected, dict(expected)) == ""


def test_a_garbage_or_foreign_training_checkpoint_is_one_line(tmp_path: Path) -> None:
    data = write_dataset(tmp_path / "d.h5", samples=[regression_samples(64, 0)])
    cfg = TrainConfig(epochs=1, batch_size=32, progress=False, seed=0)
    out = tmp_path / "run"
    out.mkdir()
    ckpt = garbage(out / CHECKPOINT_NAME)
    message = refusal(ckpt, lambda: train(VisuomotorPolicy(TINY), data, cfg, out, resume=True))
    assert "cannot read the checkpoint: not PyTorch weights" in message
    torch.save({"weights": torch.zeros(1)}, ckpt)
    message = refusal(ckpt, lambda: train(VisuomotorPolicy(TINY), data, cfg, out, resume=True))
    assert message.endswith("not a tubeaug training checkpoint")


def test_an_episode_pair_file_that_is_no_archive_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "pair.npz"
    bad.write_bytes(b"PK\x03\x04 this is no zip archive")
    assert "is not an episode-pair file (BadZipFile" in refusal(bad, lambda: EpisodePair.load(bad))


def test_one_line_flattens_and_cuts_a_third_party_message() -> None:
    assert one_line(RuntimeError("first\n  second\n\nthird")) == "RuntimeError: first second third"
    assert one_line(EOFError()) == "EOFError"
    assert len(one_line(ValueError("x" * 500), limit=50)) == len("ValueError: ") + 50
