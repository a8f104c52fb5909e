"""The deployment runner: the folded graph through OnnxPolicy's I/O binding equals the torch
reference within the accepted bound, rejects bad inputs like the other runners, and keeps the
exported file's metadata."""

from __future__ import annotations

import json
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import torch

from tubeaug.agent import Observation
from tubeaug.bench.inference import ERROR_BOUND
from tubeaug.dynamics.state import OTHER_INDEX
from tubeaug.errors import ConfigError
from tubeaug.learning.data.normalization import NormStats
from tubeaug.learning.deployment.agents import PolicyAgent
from tubeaug.learning.deployment.inference import (
    FoldedPolicy,
    OnnxPolicy,
    TorchPolicy,
    export_onnx,
    folded_policy,
)
from tubeaug.learning.networks.policy import PolicyConfig, PolicyNet, StatePolicy, VisuomotorPolicy

torch.set_num_threads(1)
SMALL = PolicyConfig(image_size=32, conv_channels=(4, 8, 8, 4), hidden=(32, 16))
CONFIGS = [(VisuomotorPolicy, PolicyConfig()), (VisuomotorPolicy, SMALL), (StatePolicy, SMALL)]


def _policy(cls: type[PolicyNet], config: PolicyConfig, seed: int = 0) -> PolicyNet:
    """A policy with normalisation statistics far from the identity (means and stds of every
    input and output differ from 0 and 1), so that a wrong fold shows."""
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    p = cls(config)
    p.fit_normalization(NormStats(
        image_mean=97.3, image_std=31.7, other_mean=rng.normal(size=5),
        other_std=rng.uniform(0.05, 2, 5), reference_mean=rng.normal(size=8),
        reference_std=rng.uniform(0.05, 3, 8), u_mean=0.1 * rng.normal(size=3),
        u_std=rng.uniform(0.05, 0.3, 3), state_mean=rng.normal(size=8),
        state_std=rng.uniform(0.1, 2, 8), count=100))
    return p.eval()


def _observations(p: PolicyNet, n: int, seed: int = 1) -> list[dict[str, np.ndarray]]:
    """Raw inputs as the agents pass them: float64 vectors around the statistics, uint8 images
    with structure up to their borders."""
    rng = np.random.default_rng(seed)
    c = p.config
    out = []
    for _ in range(n):
        x = {"other": rng.normal(size=5), "reference": rng.normal(size=(c.window, 8)),
             "state": rng.normal(size=8),
             "image": rng.integers(0, 256, (1, c.image_size, c.image_size), dtype=np.uint8)}
        out.append({k: x[k] for k in p.input_keys})
    return out


def _span(p: PolicyNet) -> np.ndarray:
    return np.asarray(p.config.u_upper) - np.asarray(p.config.u_lower)


@pytest.mark.parametrize(("cls", "config"), CONFIGS)
def test_default_runner_equals_torch_within_the_bound(cls: type[PolicyNet], config: PolicyConfig,
                                                       tmp_path: Path) -> None:
    p = _policy(cls, config, seed=3)
    path = export_onnx(p, tmp_path / "p.onnx")
    runner, reference = OnnxPolicy(path), TorchPolicy(p)
    assert runner.io_binding
    obs = _observations(p, 64)
    u = np.stack([runner.predict(x) for x in obs])
    u_ref = np.stack([reference.predict(x) for x in obs])
    assert u.dtype == np.float64 and u.shape == (64, 3)
    lower, upper = np.asarray(config.u_lower), np.asarray(config.u_upper)
    inside = (u_ref > lower) & (u_ref < upper)
    assert inside.mean() > 0.9  # the comparison is not hidden by the clip
    assert np.all(np.abs(u - u_ref) <= ERROR_BOUND * _span(p))
    assert np.all(u >= lower) and np.all(u <= upper)
    # the batched outputs, the state estimate included
    batch = {k: np.stack([x[k] for x in obs]) for k in p.input_keys}
    u_b, x_b = runner.run(batch)
    with torch.no_grad():
        u_t, x_t = p(*(torch.as_tensor(batch[k], dtype=torch.uint8 if k == "image"
                                       else torch.float32) for k in p.input_keys))
    np.testing.assert_allclose(u_b, u_t.numpy(), rtol=0, atol=1e-5)
    np.testing.assert_allclose(x_b, x_t.numpy(), rtol=0, atol=1e-4)


@pytest.mark.parametrize(("cls", "config"), CONFIGS)
def test_folded_module_equals_the_policy(cls: type[PolicyNet], config: PolicyConfig) -> None:
    p = _policy(cls, config, seed=5)
    f = folded_policy(p)
    assert isinstance(f, FoldedPolicy)
    obs = _observations(p, 16)
    inputs = [torch.as_tensor(np.stack([x[k] for x in obs]),
                              dtype=torch.uint8 if k == "image" else torch.float32)
              for k in p.input_keys]
    if cls is VisuomotorPolicy:  # bright borders: a zero-padded fold would differ there
        inputs[0][:, :, :3, :] = 255
        inputs[0][:, :, :, -3:] = 0
    with torch.no_grad():
        for a, b in zip(p(*inputs), f(*inputs), strict=True):
            torch.testing.assert_close(b, a, rtol=1e-5, atol=2e-5)


def test_fold_is_a_snapshot_and_draws_no_random_numbers() -> None:
    p = _policy(VisuomotorPolicy, SMALL)
    torch.manual_seed(11)
    state = torch.get_rng_state()
    p.train()
    f = folded_policy(p)
    assert torch.equal(state, torch.get_rng_state())
    assert p.training  # the policy's mode is restored
    before = [t.clone() for t in f.state_dict().values()]
    with torch.no_grad():
        for q in p.parameters():
            q.add_(1.0)
    assert all(torch.equal(a, b) for a, b in zip(before, f.state_dict().values(), strict=True))


def test_fold_checks_the_trunk_it_assumes() -> None:
    class RawState(StatePolicy):  # feeds the state unnormalised: folding it would be wrong
        def trunk(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
            ref = self.normalizer.reference.normalize(batch["reference"]).flatten(1)
            return torch.cat([batch["state"], ref], dim=1)

    with pytest.raises(ConfigError, match="export.fold_normalization"):
        folded_policy(_policy(RawState, SMALL))

    class Unknown(PolicyNet):
        architecture = "Unknown"
        input_keys = ("state",)

        def trunk(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
            return batch["state"]

    with pytest.raises(ConfigError, match="cannot fold"):
        folded_policy(Unknown(SMALL, 8))


@pytest.mark.parametrize("cls", [VisuomotorPolicy, StatePolicy])
def test_default_runner_rejects_bad_inputs(cls: type[PolicyNet], tmp_path: Path) -> None:
    p = _policy(cls, SMALL)
    runner = OnnxPolicy(export_onnx(p, tmp_path / "p.onnx"))
    good = _observations(p, 1)[0]
    assert runner.predict(good).shape == (3,)
    for key in p.input_keys:
        with pytest.raises(ConfigError, match=f"inputs.{key}"):
            runner.predict({k: v for k, v in good.items() if k != key})
        with pytest.raises(ConfigError, match=f"inputs.{key}"):
            runner.predict({**good, key: np.zeros((2, *good[key].shape[1:]),
                                                  dtype=good[key].dtype)})
    if cls is VisuomotorPolicy:
        with pytest.raises(ConfigError, match="inputs.image.*uint8"):
            runner.predict({**good, "image": good["image"].astype(np.float32)})
    # a rejected call leaves the runner usable, and results are fresh arrays, not its buffer
    a = runner.predict(good)
    b = runner.predict(_observations(p, 1, seed=9)[0])
    np.testing.assert_array_equal(a, runner.predict(good))
    assert not np.shares_memory(a, b)


@pytest.mark.parametrize("fold", [True, False])
def test_exported_metadata_round_trips(fold: bool, tmp_path: Path) -> None:
    config = PolicyConfig(image_size=32, conv_channels=(4, 8, 8, 4), hidden=(32, 16),
                          u_lower=(-0.5, -0.4, -3.0), u_upper=(0.5, 0.6, 7.0))
    p = _policy(VisuomotorPolicy, config)
    runner = OnnxPolicy(export_onnx(p, tmp_path / "p.onnx", fold_normalization=fold))
    meta = runner.metadata
    assert runner.architecture == meta["tubeaug.architecture"] == "VisuomotorPolicy"
    assert json.loads(meta["tubeaug.inputs"]) == list(p.input_keys) == list(runner.input_keys)
    assert tuple(json.loads(meta["tubeaug.u_lower"])) == config.u_lower
    assert tuple(json.loads(meta["tubeaug.u_upper"])) == config.u_upper
    assert meta["tubeaug.normalization"] == ("folded" if fold else "explicit")
    assert meta["tubeaug.version"] == metadata.version("tubeaug")


def test_per_image_standardisation_is_one_instance_norm_node(tmp_path: Path) -> None:
    """The shipped per-image standardisation reaches ONNX as one InstanceNormalization node
    (not the seven elementwise and reduction nodes of its formula), and equals the formula."""
    import onnx

    p = _policy(VisuomotorPolicy, SMALL, seed=3)
    ops = [n.op_type for n in onnx.load(str(export_onnx(p, tmp_path / "p.onnx"))).graph.node]
    assert ops.count("InstanceNormalization") == 1
    assert not {"ReduceMean", "Sqrt", "Pow", "Div"} & set(ops)
    x = torch.rand(4, 1, 32, 32) * 255
    mean = x.mean(dim=(2, 3), keepdim=True)
    var = ((x - mean) ** 2).mean(dim=(2, 3), keepdim=True)
    assert p.standardize is not None
    torch.testing.assert_close(p.standardize(x), (x - mean) / torch.sqrt(var + 1.0),
                               rtol=1e-5, atol=1e-5)


def test_explicit_path_still_available_and_equal(tmp_path: Path) -> None:
    p = _policy(VisuomotorPolicy, SMALL, seed=2)
    new = OnnxPolicy(export_onnx(p, tmp_path / "new.onnx"))
    old = OnnxPolicy(export_onnx(p, tmp_path / "old.onnx", fold_normalization=False),
                     io_binding=False)
    assert not old.io_binding
    for x in _observations(p, 16):
        np.testing.assert_allclose(new.predict(x), old.predict(x), rtol=0,
                                   atol=ERROR_BOUND * _span(p).min())


def test_agent_flies_the_default_runner(tmp_path: Path) -> None:
    p = _policy(VisuomotorPolicy, SMALL)
    runner = OnnxPolicy(export_onnx(p, tmp_path / "p.onnx"))
    agent = PolicyAgent(runner)
    x = _observations(p, 1)[0]
    o = np.zeros(8)
    o[OTHER_INDEX] = x["other"]
    obs = Observation(t_index=0, o=o, reference=x["reference"], image=x["image"])
    agent.reset(obs)
    u = agent.act(obs)
    np.testing.assert_array_equal(u, runner.predict(x))
    np.testing.assert_allclose(u, TorchPolicy(p).predict(x), rtol=0,
                               atol=ERROR_BOUND * _span(p).min())


def test_bench_reports_every_candidate_with_its_error() -> None:
    from tubeaug.bench.inference import DEFAULT, EXPLICIT, measure

    p = _policy(VisuomotorPolicy, SMALL)
    xs = _observations(p, 12)
    obs = []
    for i, x in enumerate(xs):
        o = np.zeros(8)
        o[OTHER_INDEX] = x["other"]
        obs.append(Observation(t_index=i, o=o, reference=x["reference"], image=x["image"]))
    out = measure(p, xs, obs, None, repeats=10, warmup=2, block=5, openvino=False)
    table = out["candidates"]
    assert out["default"] == DEFAULT and out["explicit"] == EXPLICIT
    assert {DEFAULT, EXPLICIT, "torch_eager", "ort_int8_dynamic", "agent_default"} <= set(table)
    for name, row in table.items():
        assert row["median_ms"] > 0 and row["p99_ms"] >= row["median_ms"] >= row["min_ms"], name
    assert table[DEFAULT]["within_bound"] and table["torch_eager"]["max_abs_du"] == 0.0
    assert out["fastest_within_bound"] in table and out["repeats"] == 10
    assert "policy_speedup_vs_expert" not in out  # no expert given


def test_policy_files_carry_their_camera_and_run_on_raw_frames(tmp_path: Path) -> None:
    from tubeaug.learning.deployment.frames import FramePolicy, policy_camera
    from tubeaug.learning.networks.policy import camera_text, load_policy, save_policy
    from tubeaug.vision.camera.model import CameraModel
    from tubeaug.vision.camera.pinhole import CameraConfig
    from tubeaug.vision.camera.rectify import PolicyView

    old = _policy(VisuomotorPolicy, PolicyConfig())
    save_policy(old, tmp_path / "old.pt")
    assert policy_camera(tmp_path / "old.pt") is None  # a file from before real cameras
    assert "ideal pinhole" in camera_text(None, 64)
    with pytest.raises(ConfigError, match="ideal pinhole images"):
        FramePolicy(TorchPolicy(old), None)
    p = _policy(VisuomotorPolicy, PolicyConfig())
    model = CameraModel()
    p.camera = {"model": model.to_mapping(),
                "policy_view": {"fov_deg": 100.0, "width": 64, "height": 64}}
    save_policy(p, tmp_path / "p.pt")
    onnx = export_onnx(load_policy(tmp_path / "p.pt"), tmp_path / "p.onnx")
    assert policy_camera(tmp_path / "p.pt") == p.camera == policy_camera(onnx)
    assert "raw 320 x 240 frames" in camera_text(p.camera, 64)
    frame = np.random.default_rng(0).integers(0, 256, (240, 320), dtype=np.uint8)
    rest = {k: v for k, v in _observations(p, 1)[0].items() if k != "image"}
    on_frames = FramePolicy(OnnxPolicy(onnx), policy_camera(onnx))
    assert on_frames.input_keys[0] == "frame"
    image = PolicyView(model.lens, CameraConfig())(frame[None])
    np.testing.assert_array_equal(on_frames.predict({**rest, "frame": frame}),
                                  OnnxPolicy(onnx).predict({**rest, "image": image}))
