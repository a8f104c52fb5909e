"""A toy export format in one file: the demonstration steps of a dataset as one NPZ archive.

Importing this module registers the format "toy-npz" (what a new format's module does): the
writer receives the dataset read for export and writes ``OUT/steps.npz`` with one row per
demonstration step (``image``, ``other``, ``reference``, ``action``, ``state``, ``episode``);
its one option, ``compress``, picks ``np.savez_compressed``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.errors import require
from tubeaug.export.common import Source
from tubeaug.export.registry import Exporter, register

FILE_NAME = "steps.npz"


@dataclass(frozen=True)
class ToyOptions:
    """The toy format's options."""

    compress: bool = False

    def __post_init__(self) -> None:
        require(isinstance(self.compress, bool), "compress",
                f"must be true or false, got {self.compress!r}")


def write(source: Source, root: Path, options: ToyOptions) -> dict[str, Any]:
    """Write the demonstrations' steps, concatenated, as ``root / steps.npz``."""
    demos = source.demonstrations
    arrays = {name: np.concatenate([d.columns[col] for d in demos])
              for name, col in (("other", "other"), ("reference", "reference"),
                                ("action", "action"), ("state", "x_hat"))}
    arrays["episode"] = np.concatenate([np.full(len(d), d.index) for d in demos])
    if all(d.image is not None for d in demos):
        arrays["image"] = np.concatenate([d.image for d in demos if d.image is not None])
    save: Any = np.savez_compressed if options.compress else np.savez  # arrays by name
    save(root / FILE_NAME, **arrays)
    return {"episodes": len(demos), "frames": int(arrays["action"].shape[0]),
            "file": FILE_NAME}


register(Exporter("toy-npz", write, ToyOptions, "demonstration steps in one NPZ archive"))
