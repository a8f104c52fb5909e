"""``tubeaug replay``: a playable MP4 of an episode (decoded here), by the expert or a policy."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import torch
from helpers import short_task

from tubeaug.cli import main
from tubeaug.experiments.replay import replay
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.deployment.inference import export_onnx
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy
from tubeaug.learning.training.trainer import TrainConfig, train
from tubeaug.vision.render.renderer import Renderer


def _decode(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]


def test_the_cli_writes_a_playable_video_of_the_expert(capsys, tmp_path: Path) -> None:
    out = tmp_path / "x.mp4"
    assert main(["replay", "--out", str(out), "--domain", "noise+wind"]) == 0
    assert "300 steps, SUCCESS" in capsys.readouterr().out
    frames = _decode(out)
    # one frame per state (301) and the last one held for one second (10 frames at 10 fps)
    assert len(frames) == 311 and frames[0].shape[0] % 2 == 0
    assert np.abs(frames[100].astype(int) - frames[200].astype(int)).mean() > 1.0  # it moves


def test_a_policy_flies_shadowed_by_the_expert(tmp_path: Path) -> None:
    task = short_task(3.0)
    torch.manual_seed(0)
    cfg = PolicyConfig(u_lower=task.plant.input_lower, u_upper=task.plant.input_upper)
    policy = VisuomotorPolicy(cfg)  # an untrained policy: it flies badly, the video says so
    data = write_dataset(tmp_path / "d.h5", samples=[regression_samples(64, 0, image_size=64)])
    trained = train(policy, data, TrainConfig(epochs=1, progress=False, val_fraction=0.0),
                    tmp_path / "run").policy
    onnx = export_onnx(trained, tmp_path / "p.onnx")
    with Renderer() as renderer:
        path, episode = replay(task, renderer.render_states, tmp_path / "p.mp4", "noise",
                               1_000_000, onnx)
    frames = _decode(path)
    assert len(frames) == episode.n_steps + 1 + 10

