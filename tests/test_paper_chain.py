"""``examples/paper_chain.py``, the paper's chain from library calls, run end to end with tiny
settings (slow: about 1.5 minutes): what it wrote is checked with other tools' loaders."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "paper_chain.py"
S = 2  # tube samples per demonstration step


@pytest.mark.slow
def test_the_paper_chain_writes_a_mesh_a_dataset_an_onnx_policy_and_success_rates(
        tmp_path: Path) -> None:
    import onnxruntime as ort

    from tubeaug.learning.data.store import read_demonstrations, read_samples
    from tubeaug.learning.deployment.inference import TorchPolicy
    from tubeaug.learning.networks.policy import load_policy
    from tubeaug.vision.worlds.meshfile import load_mesh_world
    from tubeaug.vision.worlds.world import WorldConfig

    out = tmp_path / "chain"
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(out), "--epochs", "1", "--samples", str(S),
         "--episodes", "2"], capture_output=True, text=True, timeout=900,
        env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert run.returncode == 0, run.stderr[-3000:]
    for header in ("task", "demonstration", "reconstruction", "augmentation", "training",
                   "export", "evaluation", "success rates"):
        assert f"== {header}" in run.stdout

    # the reconstruction: a textured mesh that the mesh loader reads, as its report says
    report = json.loads((out / "reconstruction" / "report.json").read_text())
    mesh = Path(report["mesh"])
    assert mesh.is_file() and mesh.suffix == ".obj"
    assert load_mesh_world(WorldConfig(source=str(mesh))).n_triangles == report["triangles"] > 0

    # the dataset: one demonstration with its images, S tube samples per step around it
    demos = read_demonstrations(out / "data.h5")
    blocks = read_samples(out / "data.h5")
    assert len(demos) == 1 and demos[0].image is not None
    steps = len(demos[0])
    assert steps == 300  # the whole figure-eight, 30 s at 10 Hz
    source_step = np.concatenate([b.source_step for b in blocks])
    assert len(source_step) == S * steps
    assert np.array_equal(np.bincount(source_step, minlength=steps), np.full(steps, S))
    assert all(b.image is not None and b.image.shape[1:] == demos[0].image.shape[1:]
               for b in blocks)

    # the ONNX file: ONNX Runtime loads it, and its command equals the torch policy's
    session = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    d = demos[0]
    inputs = {"image": d.image[120], "other": d.other[120], "reference": d.reference[120]}
    assert [i.name for i in session.get_inputs()] == list(inputs)
    feed = {k: np.ascontiguousarray(v[None], np.uint8 if k == "image" else np.float32)
            for k, v in inputs.items()}
    u_onnx = session.run(["u"], feed)[0][0]
    u_torch = TorchPolicy(load_policy(out / "train" / "policy.pt")).predict(inputs)
    np.testing.assert_allclose(u_onnx, u_torch, rtol=1e-4, atol=1e-5)

    # the evaluation in the true room: rates in [0, 1]; the expert never fails without wind
    results = json.loads((out / "results.json").read_text())
    assert results["tube_samples"] == S * steps
    success = results["success"]
    assert set(success) == {"noise", "noise+wind"}
    for rates in success.values():
        assert 0.0 <= rates["policy"] <= 1.0 and 0.0 <= rates["expert"] <= 1.0
    assert success["noise"]["expert"] == 1.0
    for domain, rates in success.items():
        assert f"{domain:<11} policy {rates['policy']:.2f}  expert {rates['expert']:.2f}" \
            in run.stdout
