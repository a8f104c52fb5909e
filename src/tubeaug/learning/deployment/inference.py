"""Deployment of a learned policy: ONNX export and two runners of batch-1 inference.

``u = runner.predict(inputs)``: ``inputs`` maps the policy's input names (``image`` (1, H, W)
uint8, ``other`` (5,), ``reference`` (N+1, 8), ``state`` (8,)) to arrays; ``u`` is a (3,) float64
array [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2)] inside U. The agents that fly a
policy in the loop (:mod:`tubeaug.learning.deployment.agents`) build these inputs from an
:class:`~tubeaug.agent.Observation`.
:class:`TorchPolicy` runs the torch module, :class:`OnnxPolicy` an ONNX Runtime session
configured for batch-1 latency (one intra-op and one inter-op thread, sequential execution, all
graph optimisations): on a CPU a session call of this small network is dominated by per-call
overhead that extra threads only add to.

The deployment default (measured in ``docs/learning.md``, "Deployment"): :func:`export_onnx`
folds the input normalisation into the first conv and linear layers and the output
denormalisation into the heads (:class:`FoldedPolicy`: the same function up to float32
rounding, a few elementwise nodes fewer), and :class:`OnnxPolicy` runs it through an I/O
binding whose input and output OrtValues share memory with preallocated numpy buffers, so a
call allocates and converts nothing. ``export_onnx(..., fold_normalization=False)`` and
``OnnxPolicy(path, io_binding=False)`` keep the earlier graph and call path.
"""

from __future__ import annotations

import copy
import json
import warnings
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torch.nn.utils import skip_init

from tubeaug.errors import ConfigError, one_line, require
from tubeaug.io import atomic_path
from tubeaug.learning.data.normalization import _Affine
from tubeaug.learning.networks.policy import PolicyNet, StatePolicy, VisuomotorPolicy


class PolicyRunner(Protocol):
    """Batch-1 inference of a policy: named inputs in, the command (3,) out."""

    input_keys: tuple[str, ...]

    def predict(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray: ...


def _get(inputs: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    value = inputs.get(key)
    if value is None:
        raise ConfigError(f"inputs.{key}", "this policy needs it but the inputs lack it")
    return np.asarray(value)


class _Inputs:
    """Preallocated batch-1 input buffers, filled in place from observations (shape-checked)."""

    def __init__(self, keys: tuple[str, ...], shapes: dict[str, tuple[int, ...]]) -> None:
        self.keys = keys
        self.arrays = {k: np.zeros((1, *shapes[k]), dtype=np.uint8 if k == "image" else np.float32)
                       for k in keys}

    def fill(self, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        for k in self.keys:
            value = _get(inputs, k)
            buf = self.arrays[k]
            if value.shape != buf.shape[1:]:
                raise ConfigError(f"inputs.{k}",
                                  f"must have shape {buf.shape[1:]}, got {value.shape}")
            if k == "image" and value.dtype != np.uint8:
                raise ConfigError("inputs.image", f"must be uint8, got {value.dtype}")
            buf[0] = value
        return self.arrays


def _input_shapes(policy: PolicyNet) -> dict[str, tuple[int, ...]]:
    return {k: tuple(t.shape[1:]) for k, t in zip(policy.input_keys, policy.example_inputs(),
                                                    strict=True)}


class TorchPolicy:
    """``predict(inputs) -> u`` with the torch module (eval mode, no autograd)."""

    def __init__(self, policy: PolicyNet) -> None:
        self.policy = policy.eval()
        self.input_keys = policy.input_keys
        self._inputs = _Inputs(policy.input_keys, _input_shapes(policy))
        device = next(policy.parameters()).device
        self._host = tuple(torch.from_numpy(self._inputs.arrays[k]) for k in policy.input_keys)
        self._on_cpu = device.type == "cpu"
        self._device = device
        self._lower = np.asarray(policy.config.u_lower, dtype=np.float64)
        self._upper = np.asarray(policy.config.u_upper, dtype=np.float64)

    def predict(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """(3,) float64 command clipped to U."""
        self._inputs.fill(inputs)  # the tensors share memory with the filled buffers
        with torch.inference_mode():
            if self._on_cpu:
                u, _ = self.policy(*self._host)
            else:
                u, _ = self.policy(*(t.to(self._device) for t in self._host))
        # the graph clips in float32; re-clip in float64 so that u lies in U exactly
        return np.minimum(np.maximum(u.to("cpu").numpy()[0].astype(np.float64), self._lower),
                          self._upper)


def _as_f32(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))


def _f64(t: Any) -> np.ndarray:
    """A tensor (a buffer or parameter) as a float64 numpy array."""
    return t.detach().to("cpu", torch.float64).numpy()


def _folded_linear(layer: nn.Linear, weight: np.ndarray, bias: np.ndarray) -> nn.Linear:
    # skip_init: no random initialisation, which would advance the global torch generator
    out = skip_init(nn.Linear, layer.in_features, layer.out_features)
    with torch.no_grad():
        out.weight.copy_(_as_f32(weight))
        out.bias.copy_(_as_f32(bias))
    return out


def _input_affine(lin: nn.Linear, segments: list[tuple[int, _Affine | None, int]]) -> nn.Linear:
    """``lin`` applied to raw inputs: lin(cat((x_i - m_i) / s_i)) = W' cat(x_i) + b'.

    ``segments``: (width, affine or None for features that are not normalised, repeats of the
    affine's vector along the segment: the reference window's statistics are per state component,
    shared by the window's positions).
    """
    scale, offset = [], []
    for width, affine, repeats in segments:
        if affine is None:
            scale.append(np.ones(width))
            offset.append(np.zeros(width))
        else:
            s, m = _f64(affine.std).reshape(-1), _f64(affine.mean).reshape(-1)
            scale.append(np.tile(1.0 / s, repeats))
            offset.append(np.tile(m / s, repeats))
    sc, off = np.concatenate(scale), np.concatenate(offset)
    require(sc.size == lin.in_features, "policy.trunk",
            f"the folded segments have {sc.size} features, the first layer {lin.in_features}")
    w, b = _f64(lin.weight), _f64(lin.bias)
    return _folded_linear(lin, w * sc[None, :], b - w @ off)


def _output_affine(head: nn.Linear, affine: _Affine) -> nn.Linear:
    """``head`` followed by the denormalisation y * s + m, as one linear layer."""
    s, m = _f64(affine.std), _f64(affine.mean)
    return _folded_linear(head, s[:, None] * _f64(head.weight), s * _f64(head.bias) + m)


class FoldedPolicy(nn.Module):
    """A policy's inference function with its normalisation folded into the weights.

    A snapshot: it copies the layers it keeps, so later training of the policy leaves it as it
    is. Same inputs and outputs as ``policy.forward`` (u clipped to U, the state estimate), equal up
    to float32 rounding; folding is done in float64. The image normalisation (x - m) / s goes
    into the first conv layer (weights / s, bias - m / s * sum(weights)); since that layer
    zero-pads the *normalised* image, the folded graph pads the raw image with m instead, which
    is exact at the borders too. The normalisation of the vector inputs goes into the first
    linear layer, the denormalisation of u and of the state into the heads.
    """

    u_lower: torch.Tensor
    u_upper: torch.Tensor

    def __init__(self, policy: PolicyNet) -> None:
        super().__init__()
        require(isinstance(policy, VisuomotorPolicy | StatePolicy), "policy",
                f"cannot fold the normalisation of a {type(policy).__name__}")
        n = policy.normalizer
        window = policy.config.window
        linears = list(policy.mlp)
        first_linear = linears[0]
        assert isinstance(first_linear, nn.Linear)
        self.input_keys = policy.input_keys
        self.visual = isinstance(policy, VisuomotorPolicy)
        self.pad = (0, 0, 0, 0)
        self.pad_value = 0.0
        self.standardize: nn.Module | None = None
        if isinstance(policy, VisuomotorPolicy):
            convs = [m for m in policy.conv if isinstance(m, nn.Conv2d)]
            tail = [copy.deepcopy(m) for m in policy.conv
                    if not isinstance(m, nn.Conv2d | nn.ReLU)]
            first = convs[0]
            if policy.standardize is None:
                # dataset statistics: folded into the first conv layer
                mean, std = float(_f64(n.image.mean)), float(_f64(n.image.std))
                ph, pw = (int(p) for p in first.padding)
                self.pad = (pw, pw, ph, ph)
                self.pad_value = mean
                conv = skip_init(nn.Conv2d, first.in_channels, first.out_channels,
                                 first.kernel_size, first.stride, 0)
                w, b = _f64(first.weight), _f64(first.bias)
                with torch.no_grad():
                    conv.weight.copy_(_as_f32(w / std))
                    conv.bias.copy_(_as_f32(b - (mean / std) * w.sum(axis=(1, 2, 3))))
            else:
                # each image by its own statistics: the standardisation stays in the graph,
                # the log image's centring left out (the same numbers up to rounding, two
                # nodes fewer: ImageStandardize)
                standardize = copy.deepcopy(policy.standardize)
                standardize.centre = False
                self.standardize = standardize
                conv = copy.deepcopy(first)
            layers: list[nn.Module] = [conv, nn.ReLU()]
            for c in convs[1:]:
                layers += [copy.deepcopy(c), nn.ReLU()]
            self.conv = nn.Sequential(*layers, *tail)
            self.blur = copy.deepcopy(policy.deploy_blur)  # the deployed low-pass
            n_conv = (first_linear.in_features - _f64(n.other.mean).size
                      - window * _f64(n.reference.mean).size)
            segments = [(n_conv, None, 1), (_f64(n.other.mean).size, n.other, 1)]
        else:
            segments = [(_f64(n.state.mean).size, n.state, 1)]
        segments.append((window * _f64(n.reference.mean).size, n.reference, window))
        self.mlp = nn.Sequential(_input_affine(first_linear, segments),
                                 *copy.deepcopy(linears[1:]))
        self.head_u = _output_affine(policy.head_u, n.u)
        self.head_state = _output_affine(policy.head_state, n.state)
        self.register_buffer("u_lower", _as_f32(_f64(policy.u_lower)))
        self.register_buffer("u_upper", _as_f32(_f64(policy.u_upper)))
        self.eval()

    def forward_unclipped(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """u (B, 3) before the clip to U and the state estimate (B, 8), from raw inputs."""
        if self.visual:
            image, other, reference = inputs
            x = self.blur(image.to(torch.float32))
            if self.standardize is not None:
                x = self.standardize(x)
            else:
                x = F.pad(x, self.pad, value=self.pad_value)
            z = torch.cat([self.conv(x), other, reference.flatten(1)], dim=1)
        else:
            state, reference = inputs
            z = torch.cat([state, reference.flatten(1)], dim=1)
        h = self.mlp(z)
        return self.head_u(h), self.head_state(h)

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """u (B, 3) clipped to U and the state estimate (B, 8), from raw inputs."""
        u, state = self.forward_unclipped(*inputs)
        return torch.minimum(torch.maximum(u, self.u_lower), self.u_upper), state


def _random_inputs(policy: PolicyNet, batch: int, seed: int) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    return tuple(torch.randint(0, 256, t.shape, generator=g, dtype=torch.uint8)
                 if t.dtype == torch.uint8 else torch.randn(t.shape, generator=g)
                 for t in policy.example_inputs(batch))


def folded_policy(policy: PolicyNet, rtol: float = 1e-4) -> FoldedPolicy:
    """:class:`FoldedPolicy` of ``policy`` (on the CPU, eval mode), checked against it.

    The check runs both on random inputs and compares the unclipped outputs (u before the clip,
    so a saturated output cannot hide a difference, and the state estimate); it guards against
    a trunk whose layout the folding does not know.

    Raises:
        ConfigError: the folded function differs by more than ``rtol`` of the outputs' scale.
    """
    was_training = policy.training
    policy = policy.to("cpu").eval()
    try:
        folded = FoldedPolicy(policy)
        inputs = _random_inputs(policy, 16, seed=0)
        with torch.no_grad():
            batch = dict(zip(policy.input_keys, inputs, strict=True))
            u_n, x_n = policy.forward_normalized(batch)
            want = (policy.normalizer.u.denormalize(u_n),
                    policy.normalizer.state.denormalize(x_n))
            got = folded.forward_unclipped(*inputs)
    finally:
        policy.train(was_training)
    for name, a, b in zip(("u", "state_estimate"), want, got, strict=True):
        scale = float(a.abs().max()) + 1.0
        err = float((a - b).abs().max())
        require(err <= rtol * scale, "export.fold_normalization",
                f"the folded {name} differs from the policy's by {err:.3g} (scale {scale:.3g})")
    return folded


def export_onnx(policy: PolicyNet, path: str | Path, opset: int = 17,
                fold_normalization: bool = True) -> Path:
    """Write ``policy``'s inference graph to ONNX: named inputs, outputs u and state_estimate.

    The batch axis is dynamic; u is clipped to U inside the graph. By default the normalisation
    is folded into the weights (:class:`FoldedPolicy`; equal within float32 rounding);
    ``fold_normalization=False`` traces ``policy.forward`` with its explicit normalisation nodes.
    The file's metadata records the architecture, input names, U, the normalisation layout
    (``folded`` or ``explicit``) and the tubeaug version. Written atomically (temporary file,
    then rename).
    """
    import onnx

    path = Path(path)
    require(path.parent.is_dir(), str(path), "parent folder does not exist")
    was_training = policy.training
    module: nn.Module = policy.to("cpu").eval()
    names = list(policy.input_keys)
    try:
        if fold_normalization:
            module = folded_policy(policy)
        with atomic_path(path) as tmp:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                torch.onnx.export(
                    module, policy.example_inputs(), str(tmp), dynamo=False,
                    opset_version=opset, input_names=names,
                    output_names=["u", "state_estimate"],
                    dynamic_axes={k: {0: "batch"} for k in [*names, "u", "state_estimate"]},
                )
            model = onnx.load(str(tmp))
            meta = {"tubeaug.architecture": policy.architecture,
                    "tubeaug.inputs": json.dumps(names),
                    "tubeaug.u_lower": json.dumps(list(policy.config.u_lower)),
                    "tubeaug.u_upper": json.dumps(list(policy.config.u_upper)),
                    "tubeaug.normalization": "folded" if fold_normalization else "explicit",
                    "tubeaug.version": metadata.version("tubeaug")}
            if policy.camera is not None:
                meta["tubeaug.camera"] = json.dumps(policy.camera)
            for key, value in meta.items():
                entry = model.metadata_props.add()
                entry.key, entry.value = key, value
            onnx.save(model, str(tmp))
    finally:
        policy.train(was_training)
    return path


def onnx_session_options(threads: int = 1) -> Any:
    """ONNX Runtime options for batch-1 latency on a CPU."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return so


class OnnxPolicy:
    """``predict(inputs) -> u`` with an exported policy in ONNX Runtime (CPU).

    Args:
        path: file written by :func:`export_onnx`.
        threads: intra-op threads (1 is fastest for batch 1 on a shared CPU).
        io_binding: run through an I/O binding whose OrtValues share memory with preallocated
            input and output buffers (the default, fastest); False: ``session.run`` with a feed
            dict, which converts the inputs and allocates the output at every call.
        session_options: ONNX Runtime ``SessionOptions`` to use instead of
            :func:`onnx_session_options` (``threads``); for benchmarks of other settings.

    Attributes:
        architecture: the policy class the file was exported from.
        metadata: the file's metadata (``tubeaug.*`` keys, see :func:`export_onnx`).
    """

    def __init__(self, path: str | Path, threads: int = 1, io_binding: bool = True,
                 session_options: Any = None) -> None:
        import onnxruntime as ort

        path = Path(path)
        require(path.is_file(), str(path), "ONNX file does not exist")
        require(threads >= 1, "onnx.threads", "must be >= 1")
        options = session_options if session_options is not None else onnx_session_options(threads)
        try:
            self.session = ort.InferenceSession(str(path), options,
                                                providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ConfigError(str(path), f"cannot load the ONNX model ({one_line(exc)})"
                              ) from exc
        meta = self.session.get_modelmeta().custom_metadata_map
        self.metadata: dict[str, str] = dict(meta)
        self.architecture = meta.get("tubeaug.architecture", "unknown")
        shapes = {i.name: tuple(int(d) for d in i.shape[1:]) for i in self.session.get_inputs()}
        self.input_keys = tuple(i.name for i in self.session.get_inputs())
        self._inputs = _Inputs(self.input_keys, shapes)
        self._outputs = ["u"]
        try:
            self._lower = np.asarray(json.loads(meta["tubeaug.u_lower"]), dtype=np.float64)
            self._upper = np.asarray(json.loads(meta["tubeaug.u_upper"]), dtype=np.float64)
        except (KeyError, ValueError) as exc:
            raise ConfigError(str(path), "not exported by tubeaug (no U in its metadata)") from exc
        self.io_binding = io_binding
        if io_binding:
            # OrtValues over the numpy buffers: _Inputs.fill writes the inputs in place, the
            # session writes u into self._u; only u is bound, so nothing else is fetched.
            self._u = np.zeros((1, len(self._lower)), dtype=np.float32)
            self._bound = [ort.OrtValue.ortvalue_from_numpy(a)
                           for a in self._inputs.arrays.values()]
            self._binding = self.session.io_binding()
            for key, value in zip(self._inputs.arrays, self._bound, strict=True):
                self._binding.bind_ortvalue_input(key, value)
            self._bound.append(ort.OrtValue.ortvalue_from_numpy(self._u))
            self._binding.bind_ortvalue_output("u", self._bound[-1])

    def predict(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """(3,) float64 command clipped to U."""
        if not self.io_binding:
            u = self.session.run(self._outputs, self._inputs.fill(inputs))[0]
            return np.minimum(np.maximum(u[0].astype(np.float64), self._lower), self._upper)
        self._inputs.fill(inputs)
        # no RunOptions argument: the wrapper looks an unset option up in it, which raises and
        # catches an exception at every call (tens of microseconds)
        self.session.run_with_iobinding(self._binding)
        u = self._u[0].astype(np.float64)
        return np.minimum(np.maximum(u, self._lower, out=u), self._upper, out=u)

    def run(self, inputs: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Batched outputs (u (B, 3), state (B, 8)) for named input arrays (B, ...)."""
        feed = {k: np.ascontiguousarray(inputs[k], dtype=np.uint8 if k == "image" else np.float32)
                for k in self.input_keys}
        u, state = self.session.run(["u", "state_estimate"], feed)
        return u, state
