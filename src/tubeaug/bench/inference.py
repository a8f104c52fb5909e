"""Batch-1 inference options of a policy on this CPU: latency, timed interleaved, and action error.

:func:`measure` builds every candidate runner of one trained policy (torch variants, ONNX
Runtime session and call variants, OpenVINO if installed, int8 references), checks each one's
commands against the float32 torch reference on realistic inputs, then times them interleaved:
rounds of short blocks (``block`` consecutive calls per candidate, the candidates in a new random
order every round), so that a change of the machine's load during the run reaches all of them
alike. The expert replays a recorded flight in the same rounds (its own consecutive steps, so its
hot-started QP sees what it sees in flight), which makes the policy-vs-expert ratio one of
latencies measured under the same load.

Per candidate: ``median_ms``, ``p99_ms``, ``mean_ms``, ``min_ms`` (wall time of a call,
including the copies of the inputs and the clip of u), ``max_abs_du`` (max over the inputs and
components of |u - u_torch|, in the commands' units), ``max_rel_du`` (the same, each component
divided by its range of U) and ``within_bound`` (``max_rel_du`` <= :data:`ERROR_BOUND`).
"""

from __future__ import annotations

import logging
import os
import random
import tempfile
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tubeaug.agent import Observation
from tubeaug.control.expert import RTMPCExpert
from tubeaug.learning.deployment.agents import PolicyAgent
from tubeaug.learning.deployment.inference import (
    OnnxPolicy,
    TorchPolicy,
    _Inputs,
    export_onnx,
    folded_policy,
    onnx_session_options,
)
from tubeaug.learning.networks.policy import PolicyNet

DEFAULT = "ort_folded_iobinding"
"""The deployment default: :func:`export_onnx`'s folded graph in :class:`OnnxPolicy`."""
EXPLICIT = "ort_explicit_run"
"""The reference runner: explicit normalisation nodes, ``session.run`` with a feed dict."""
ERROR_BOUND = 1e-4
"""Largest accepted |u - u_torch| of a deployment candidate, per component, as a fraction of
that component's range of U (1e-4: 1.8e-4 rad in roll and pitch, 1.7e-3 m/s^2 in thrust for the
default U)."""

Inputs = Mapping[str, np.ndarray]


@dataclass
class Candidate:
    """One way to compute u: ``call(x)`` with ``x`` an inputs dict (or an Observation)."""

    name: str
    call: Callable[[Any], np.ndarray]
    observations: bool = False  # takes Observations (an agent), not inputs dicts
    error: bool = True  # compare its u with the torch reference


class _ModuleRunner:
    """TorchPolicy's call path around another module (traced, compiled, quantised)."""

    def __init__(self, module: Callable[..., Any], policy: PolicyNet,
                 channels_last: bool = False) -> None:
        self.module = module
        shapes = {k: tuple(t.shape[1:]) for k, t in zip(policy.input_keys,
                                                         policy.example_inputs(), strict=True)}
        self._inputs = _Inputs(policy.input_keys, shapes)
        host = [torch.from_numpy(self._inputs.arrays[k]) for k in policy.input_keys]
        if channels_last:
            host = [t.contiguous(memory_format=torch.channels_last) if t.dim() == 4 else t
                    for t in host]
        self._host = tuple(host)
        self._channels_last = channels_last
        self._lower = np.asarray(policy.config.u_lower, dtype=np.float64)
        self._upper = np.asarray(policy.config.u_upper, dtype=np.float64)

    def predict(self, inputs: Inputs) -> np.ndarray:
        arrays = self._inputs.fill(inputs)
        if self._channels_last:  # the channels-last tensors do not share the buffers' memory
            for t, k in zip(self._host, arrays, strict=True):
                t.copy_(torch.from_numpy(arrays[k]))
        with torch.inference_mode():
            u, _ = self.module(*self._host)
        return np.minimum(np.maximum(u.numpy()[0].astype(np.float64), self._lower), self._upper)


class _OpenVinoRunner:
    """An exported policy in OpenVINO's CPU plugin: static batch 1, float32, latency hint, one
    thread and one stream, an infer request whose input tensors share the buffers' memory."""

    def __init__(self, path: Path, lower: np.ndarray, upper: np.ndarray) -> None:
        import openvino as ov

        core = ov.Core()
        model = core.read_model(str(path))
        model.reshape({i.get_any_name(): [1, *[d.get_length() for d in
                                               list(i.get_partial_shape())[1:]]]
                       for i in model.inputs})
        compiled = core.compile_model(model, "CPU", {
            "PERFORMANCE_HINT": "LATENCY", "INFERENCE_NUM_THREADS": 1, "NUM_STREAMS": 1,
            "INFERENCE_PRECISION_HINT": "f32"})
        self._request = compiled.create_infer_request()
        keys = tuple(i.get_any_name() for i in compiled.inputs)
        shapes = {i.get_any_name(): tuple(int(d) for d in i.get_shape()[1:])
                  for i in compiled.inputs}
        self._inputs = _Inputs(keys, shapes)
        for key, array in self._inputs.arrays.items():
            self._request.set_tensor(key, ov.Tensor(array, shared_memory=True))
        self._u = self._request.get_tensor(compiled.output("u"))
        self._lower, self._upper = lower, upper

    def predict(self, inputs: Inputs) -> np.ndarray:
        self._inputs.fill(inputs)
        self._request.infer()
        return np.minimum(np.maximum(self._u.data[0].astype(np.float64), self._lower),
                          self._upper)


def _session_options(level: str = "ALL", threads: int = 1, spinning: bool | None = None,
                     arena: bool = True, parallel: bool = False,
                     optimized_path: Path | None = None) -> Any:
    import onnxruntime as ort

    so = onnx_session_options(threads)
    so.graph_optimization_level = getattr(ort.GraphOptimizationLevel, f"ORT_ENABLE_{level}"
                                          if level != "DISABLE" else "ORT_DISABLE_ALL")
    so.enable_cpu_mem_arena = arena
    if parallel:
        so.execution_mode = ort.ExecutionMode.ORT_PARALLEL
    if spinning is not None:
        so.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
    if optimized_path is not None:
        so.optimized_model_filepath = str(optimized_path)
    return so


def _no_copy(runner: OnnxPolicy, lower: np.ndarray, upper: np.ndarray
             ) -> Callable[[Inputs], np.ndarray]:
    """``session.run`` on the caller's arrays (batch-axis views, a dtype conversion only where
    the dtype differs) instead of copies into preallocated buffers."""
    session, keys = runner.session, runner.input_keys

    def predict(inputs: Inputs) -> np.ndarray:
        feed = {k: np.asarray(inputs[k], dtype=np.uint8 if k == "image" else np.float32)[None]
                for k in keys}
        u = session.run(["u"], feed)[0]
        return np.minimum(np.maximum(u[0].astype(np.float64), lower), upper)

    return predict


def candidates(policy: PolicyNet, workdir: Path, threads: int = 1, openvino: bool = True,
               torch_compile: bool = False) -> list[Candidate]:
    """Every runner of ``policy`` to compare (the files they need are written to ``workdir``).

    The ONNX Runtime variants change one thing at a time against :data:`EXPLICIT` (explicit
    normalisation, ``session.run``), then :data:`DEFAULT` combines the folded graph and the I/O
    binding. int8 dynamic quantisation is there as a reference only.
    """
    policy = policy.to("cpu").eval()
    explicit = export_onnx(policy, workdir / "explicit.onnx", fold_normalization=False)
    folded = export_onnx(policy, workdir / "folded.onnx")
    lower = np.asarray(policy.config.u_lower, dtype=np.float64)
    upper = np.asarray(policy.config.u_upper, dtype=np.float64)
    out: list[Candidate] = []

    def onnx(name: str, path: Path, **kw: Any) -> OnnxPolicy:
        runner = OnnxPolicy(path, **kw)
        out.append(Candidate(name, runner.predict))
        return runner

    onnx(DEFAULT, folded)
    reference = onnx(EXPLICIT, explicit, io_binding=False)
    out.append(Candidate("ort_explicit_run_no_copy", _no_copy(reference, lower, upper)))
    onnx("ort_explicit_iobinding", explicit)
    onnx("ort_folded_run", folded, io_binding=False)
    onnx("ort_explicit_extended", explicit, io_binding=False,
         session_options=_session_options("EXTENDED"))
    onnx("ort_explicit_no_arena", explicit, io_binding=False,
         session_options=_session_options(arena=False))
    onnx("ort_explicit_no_spinning", explicit, io_binding=False,
         session_options=_session_options(spinning=False))
    onnx("ort_explicit_parallel_mode", explicit, io_binding=False,
         session_options=_session_options(parallel=True))
    onnx("ort_explicit_threads2", explicit, io_binding=False, threads=2)
    onnx("ort_explicit_threads2_no_spinning", explicit, io_binding=False,
         session_options=_session_options(threads=2, spinning=False))
    optimized = workdir / "explicit.optimized.onnx"
    onnx("ort_folded_threads2_iobinding", folded, threads=2)
    import onnxruntime as ort

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ort.InferenceSession(str(explicit), _session_options(optimized_path=optimized),
                             providers=["CPUExecutionProvider"])
    onnx("ort_explicit_saved_optimized", optimized, io_binding=False,
         session_options=_session_options("DISABLE"))
    if openvino:
        try:
            out.append(Candidate("openvino_folded",
                                 _OpenVinoRunner(folded, lower, upper).predict))
        except ImportError:
            pass
    out.append(Candidate("torch_eager", TorchPolicy(policy).predict))
    out.append(Candidate("torch_channels_last", _ModuleRunner(
        _channels_last_copy(policy), policy, channels_last=True).predict))
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # TorchScript is deprecated
        traced = torch.jit.optimize_for_inference(torch.jit.freeze(torch.jit.trace(
            folded_policy(policy), policy.example_inputs())))
    out.append(Candidate("torch_jit_folded_frozen", _ModuleRunner(traced, policy).predict))
    if torch_compile:
        compiled = _ModuleRunner(torch.compile(folded_policy(policy), dynamic=False), policy)
        out.append(Candidate("torch_compile_folded", compiled.predict))
    from onnxruntime.quantization import QuantType, quantize_dynamic

    root = logging.getLogger()
    level = root.level
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        root.setLevel(logging.ERROR)  # the quantiser logs advice on the root logger
        try:
            quantize_dynamic(str(explicit), str(workdir / "int8.onnx"),
                             weight_type=QuantType.QInt8)
        finally:
            root.setLevel(level)
        int8 = torch.ao.quantization.quantize_dynamic(_copy(policy), {torch.nn.Linear},
                                                       dtype=torch.qint8)
    onnx("ort_int8_dynamic", workdir / "int8.onnx", io_binding=False)
    out.append(Candidate("torch_int8_dynamic_linear", _ModuleRunner(int8, policy).predict))
    return out


def _copy(policy: PolicyNet) -> PolicyNet:
    clone: PolicyNet = type(policy)(policy.config)  # type: ignore[call-arg]
    clone.load_state_dict(policy.state_dict())
    return clone.eval()


def _channels_last_copy(policy: PolicyNet) -> PolicyNet:
    return _copy(policy).to(memory_format=torch.channels_last)  # type: ignore[call-overload]


def _errors(call: Callable[[Inputs], np.ndarray], inputs: Sequence[Inputs], reference: np.ndarray,
            span: np.ndarray) -> dict[str, Any]:
    u = np.stack([call(x) for x in inputs])
    du = np.abs(u - reference)
    rel = float((du / span).max())
    return {"max_abs_du": float(du.max()), "max_rel_du": rel,
            "within_bound": bool(rel <= ERROR_BOUND)}


class _ExpertReplay:
    """The expert acting on a recorded flight's observations in order, from the start again
    (after a reset) at its end."""

    def __init__(self, new_expert: Callable[[], RTMPCExpert],
                 observations: Sequence[Observation]) -> None:
        self.new_expert = new_expert
        self.observations = observations
        self._i = len(observations)
        self.expert = new_expert()

    def step(self, _: Any) -> np.ndarray:
        if self._i >= len(self.observations):
            self.expert = self.new_expert()
            self.expert.reset(self.observations[0])
            self._i = 0
        obs = self.observations[self._i]
        self._i += 1
        return self.expert.act(obs)


def _interleaved(cands: Sequence[Candidate], inputs: Sequence[Inputs],
                 observations: Sequence[Observation], repeats: int, warmup: int, block: int,
                 seed: int) -> dict[str, np.ndarray]:
    rounds = _timed_calls(repeats, block) // block
    for c in cands:  # warm up (first calls allocate, JIT-compile, fault pages in)
        xs = observations if c.observations else inputs
        for i in range(warmup):
            c.call(xs[i % len(xs)])
    times = {c.name: np.empty(rounds * block) for c in cands}
    cursor = {c.name: 0 for c in cands}
    order = list(cands)
    rng = random.Random(seed)
    clock = time.perf_counter
    for r in range(rounds):
        rng.shuffle(order)
        for c in order:
            xs = observations if c.observations else inputs
            out, k, call = times[c.name], cursor[c.name], c.call
            for j in range(block):
                x = xs[(k + j) % len(xs)]
                t0 = clock()
                call(x)
                out[r * block + j] = clock() - t0
            cursor[c.name] = k + block
    return times


def _summary(seconds: np.ndarray) -> dict[str, float]:
    ms = seconds * 1e3
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)),
            "mean_ms": float(ms.mean()), "min_ms": float(ms.min())}


def measure(policy: PolicyNet, error_inputs: Sequence[Inputs], observations: Sequence[Observation],
            new_expert: Callable[[], RTMPCExpert] | None = None, repeats: int = 3000,
            warmup: int = 300, block: int = 20, threads: int = 1, seed: int = 0,
            openvino: bool = True, torch_compile: bool = False) -> dict[str, Any]:
    """Latency and action error of every candidate; see the module's docstring.

    Args:
        policy: the trained policy (a visuomotor one: the agent candidate flies it on images).
        error_inputs: inputs dicts on which each candidate's u is compared with torch's.
        observations: a recorded flight (consecutive steps): timed calls cycle through its
            inputs; the agent and the expert act on the observations themselves.
        new_expert: a fresh expert of the flight's task, replayed interleaved (None: no expert).
        repeats: timed calls per candidate, in blocks of ``block`` consecutive calls.
        warmup: untimed calls per candidate first.

    Returns:
        ``candidates`` {name: summary and errors}, ``default`` and ``explicit`` (names),
        ``fastest_within_bound`` and ``fastest_single_thread_within_bound`` (names; the
        default runs one thread), ``error_bound``, ``reference_clipped_fraction`` (the
        fraction of the reference's commands at a bound of U, where differences cannot show),
        the expert's interleaved ``expert_replay_ms_*``, ``policy_speedup_vs_expert`` (expert
        median / default median), ``agent_speedup_vs_expert`` (expert median / median of the
        default runner's whole agent step), ``agent_overhead_ms`` (that step minus the runner's
        call, medians: building the inputs from an Observation) and ``load_avg_1min`` at the
        start and the end.
    """
    load0 = os.getloadavg()[0]
    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with tempfile.TemporaryDirectory(prefix="tubeaug-infer-") as tmp:
            cands = candidates(policy, Path(tmp), threads, openvino, torch_compile)
            lower = np.asarray(policy.config.u_lower, dtype=np.float64)
            upper = np.asarray(policy.config.u_upper, dtype=np.float64)
            reference = np.stack([TorchPolicy(policy).predict(x) for x in error_inputs])
            errors = {c.name: _errors(c.call, error_inputs, reference, upper - lower)
                      for c in cands}
            agent = PolicyAgent(OnnxPolicy(Path(tmp) / "folded.onnx"))
            agent.reset(observations[0])
            cands.append(Candidate("agent_default", agent.act, observations=True, error=False))
            if new_expert is not None:
                replay = _ExpertReplay(new_expert, observations)
                cands.append(Candidate("expert_replay", replay.step, observations=True,
                                       error=False))
            flight_inputs = [_inputs_of(o) for o in observations]
            times = _interleaved(cands, flight_inputs, observations, repeats, warmup, block,
                                 seed)
    finally:
        torch.set_num_threads(old_threads)
    table: dict[str, dict[str, Any]] = {}
    for c in cands:
        table[c.name] = {**_summary(times[c.name]), **errors.get(c.name, {})}
    ok = [n for n, v in table.items() if v.get("within_bound")]
    at_bound = (np.isclose(reference, lower) | np.isclose(reference, upper)).mean()
    out: dict[str, Any] = {
        "candidates": table, "default": DEFAULT, "explicit": EXPLICIT,
        "fastest_within_bound": min(ok, key=lambda n: table[n]["median_ms"]),
        "fastest_single_thread_within_bound": min(
            (n for n in ok if "threads2" not in n), key=lambda n: table[n]["median_ms"]),
        "error_bound": ERROR_BOUND, "error_inputs": len(error_inputs),
        "reference_clipped_fraction": float(at_bound),
        "default_speedup_vs_explicit": (table[EXPLICIT]["median_ms"]
                                        / table[DEFAULT]["median_ms"]),
        "agent_overhead_ms": table["agent_default"]["median_ms"] - table[DEFAULT]["median_ms"],
        "repeats": _timed_calls(repeats, block), "block": block, "threads": threads,
        "load_avg_1min_start": float(load0), "load_avg_1min_end": float(os.getloadavg()[0]),
    }
    if new_expert is not None:
        expert = table["expert_replay"]
        out.update({f"expert_replay_ms_{k[:-3]}": v for k, v in expert.items()})
        out["policy_speedup_vs_expert"] = expert["median_ms"] / table[DEFAULT]["median_ms"]
        out["agent_speedup_vs_expert"] = (expert["median_ms"]
                                          / table["agent_default"]["median_ms"])
    return out


def _timed_calls(repeats: int, block: int) -> int:
    """Timed calls per candidate: ``repeats`` rounded up to whole blocks."""
    return max(1, -(-repeats // block)) * block


def _inputs_of(obs: Observation) -> dict[str, np.ndarray]:
    """The inputs dict a visuomotor PolicyAgent builds from ``obs``."""
    assert obs.image is not None
    return {"other": obs.other, "reference": obs.reference, "image": obs.image}


class _Shadow:
    """Flies the expert; other agents act on the same observations, their commands unused. The
    order of the calls rotates step by step (the first call after the simulator and the renderer
    meets the coldest caches)."""

    def __init__(self, expert: RTMPCExpert, others: Mapping[str, PolicyAgent]) -> None:
        self.agents: dict[str, Any] = {"expert": expert, **others}
        self.seconds: dict[str, list[float]] = {name: [] for name in self.agents}

    def reset(self, obs: Observation) -> None:
        for agent in self.agents.values():
            agent.reset(obs)

    def act(self, obs: Observation) -> np.ndarray:
        names = list(self.agents)
        k = obs.t_index % len(names)
        u = None
        for name in names[k:] + names[:k]:
            t0 = time.perf_counter()
            out = self.agents[name].act(obs)
            self.seconds[name].append(time.perf_counter() - t0)
            if name == "expert":
                u = out
        assert u is not None
        return u


def in_loop(fly: Callable[[list[Any], list[int]], Any],
            new_expert: Callable[[], RTMPCExpert], runners: Mapping[str, Any],
            seeds: Sequence[int] = (0, 1, 2)) -> dict[str, float]:
    """Time per step of the expert and of policy agents acting in shadow in the closed loop.

    The expert flies one episode per seed (one at a time, ``fly(agents, seeds)`` with rendered
    images); at every step each runner's :class:`PolicyAgent` acts on the same observation
    (its command is not applied), so the simulator and the renderer run between the calls as in
    flight. Returns ``loop_<name>_ms_{median,p99}`` for ``expert`` and every runner.
    """
    seconds: dict[str, list[float]] = {}
    for seed in seeds:
        agent = _Shadow(new_expert(), {n: PolicyAgent(r) for n, r in runners.items()})
        fly([agent], [seed])
        for name, values in agent.seconds.items():
            seconds.setdefault(name, []).extend(values[1:])  # the first step warms up
    out: dict[str, float] = {}
    for name, values in seconds.items():
        ms = 1e3 * np.asarray(values)
        out[f"loop_{name}_ms_median"] = float(np.median(ms))
        out[f"loop_{name}_ms_p99"] = float(np.percentile(ms, 99))
    out["loop_steps"] = float(len(seconds["expert"]))
    return out
