"""Learning: demonstration datasets, the visuomotor and state policies, training and deployment.

Contract: a deployable policy has ``act(obs) -> u`` (3,) like the expert, where ``obs`` is a
:class:`PolicyObs` (see :mod:`tubeaug.learning.inference`).

The names below are loaded on first use, so importing a light submodule (e.g. ``records``)
does not import torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "records": ("AugmentedSamples", "Demonstration"),
    "data": ("DatasetInfo", "DatasetWriter", "StorageConfig", "dataset_info",
             "read_demonstrations", "read_samples", "write_dataset"),
    "dataset": ("PolicyDataset",),
    "normalization": ("NormStats",),
    "policy": ("PolicyConfig", "PolicyNet", "StatePolicy", "VisuomotorPolicy", "load_policy",
               "save_policy"),
    "inference": ("OnnxPolicy", "PolicyObs", "TorchPolicy", "export_onnx"),
    "trainer": ("EpochRecord", "TrainConfig", "TrainResult", "train"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'tubeaug.learning' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"tubeaug.learning.{_WHERE[name]}"), name)
    globals()[name] = value
    return value
