"""Deployment of a learned policy: ONNX export and two runners of batch-1 inference.

``u = runner.predict(inputs)``: ``inputs`` maps the policy's input names (``image`` (1, H, W)
uint8, ``other`` (5,), ``reference`` (N+1, 8), ``state`` (8,)) to arrays; ``u`` is a (3,) float64
array [roll_cmd (rad), pitch_cmd (rad), thrust_cmd (m/s^2)] inside U. The agents that fly a
policy in the loop (:mod:`tubeaug.learning.agents`) build these inputs from an
:class:`~tubeaug.sim.loop.Observation`.
:class:`TorchPolicy` runs the torch module, :class:`OnnxPolicy` an ONNX Runtime session
configured for batch-1 latency (one intra-op and one inter-op thread, sequential execution, all
graph optimisations): on a CPU a session call of this small network is dominated by per-call
overhead that extra threads only add to.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_path
from tubeaug.learning.policy import PolicyNet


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


def export_onnx(policy: PolicyNet, path: str | Path, opset: int = 17) -> Path:
    """Write ``policy``'s inference graph to ONNX: named inputs, outputs u and state_estimate.

    The batch axis is dynamic; u is clipped to U inside the graph. The file's metadata records
    the architecture, input names and U. Written atomically (temporary file, then rename).
    """
    import onnx

    path = Path(path)
    require(path.parent.is_dir(), str(path), "parent folder does not exist")
    was_training = policy.training
    module = policy.to("cpu").eval()
    names = list(policy.input_keys)
    try:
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
                    "tubeaug.version": metadata.version("tubeaug")}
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
    """

    def __init__(self, path: str | Path, threads: int = 1) -> None:
        import onnxruntime as ort

        path = Path(path)
        require(path.is_file(), str(path), "ONNX file does not exist")
        require(threads >= 1, "onnx.threads", "must be >= 1")
        try:
            self.session = ort.InferenceSession(str(path), onnx_session_options(threads),
                                                providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ConfigError(str(path), f"cannot load the ONNX model ({exc})") from exc
        meta = self.session.get_modelmeta().custom_metadata_map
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

    def predict(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """(3,) float64 command clipped to U."""
        u = self.session.run(self._outputs, self._inputs.fill(inputs))[0]
        return np.minimum(np.maximum(u[0].astype(np.float64), self._lower), self._upper)

    def run(self, inputs: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Batched outputs (u (B, 3), state (B, 8)) for named input arrays (B, ...)."""
        feed = {k: np.ascontiguousarray(inputs[k], dtype=np.uint8 if k == "image" else np.float32)
                for k in self.input_keys}
        u, state = self.session.run(["u", "state_estimate"], feed)
        return u, state
