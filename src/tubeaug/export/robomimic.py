"""Write a tubeaug dataset as a robomimic HDF5 file (``DIR/dataset.hdf5``).

Layout::

    data                         attrs: total (samples in all groups), env_args (JSON),
                                        tubeaug (JSON: source file, config, seeds, versions)
      demo_0 .. demo_{D-1}       the demonstrations, in source order
      demo_D ..                  the tube-augmented sample blocks, in source order
        attrs: num_samples, kind ("demonstration" | "tube"), tubeaug_index, seed, domain,
               source_demo (name of the demonstration it belongs to, "" if none)
        obs/image    (n, H, W, 1) uint8    camera image (robomimic's channel-last layout)
        obs/other    (n, 5)               o_other = [vx, vy, vz, roll, pitch]
        obs/reference (n, N+1, 8)         reference window
        next_obs/*                        demonstrations: obs of the next step (the last step
                                          repeated); tube blocks: links to obs (no successor)
        actions      (n, 3)               expert command u / ancillary label u⁺
        rewards      (n,)                 zeros (imitation data)
        dones        (n,)                 1 at a demonstration's last step; 1 for every sample
        states       (n, 8)               true state x / sampled state x⁺
        x_hat, x_bar (n, 8); u_bar (n, 3); source_step (n,); timing_ms (n,)
    mask/demonstrations, mask/tube       demo names of each kind
    mask/train, mask/valid               split by demonstration: a validation demonstration
                                         takes its tube blocks with it (no leakage)
    mask/train_demonstrations, mask/valid_demonstrations   the same, without tube blocks

All float arrays are float32 (what robomimic's networks consume; tubeaug keeps demonstrations
in float64, so their values are rounded to float32). The 1-channel image does not fit robomimic's
built-in "rgb" modality (it checks for 3 channels): load it as raw obs, or register a
processor for a 1-channel modality.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from tubeaug.errors import require
from tubeaug.export.common import DEMO, TUBE, Source

FILE_NAME = "dataset.hdf5"
ENV_ID = "tubeaug/QuadrotorFigureEight-v0"  # tubeaug.envs.gym_env.ENV_ID (a slow import)
GYM_ENV_TYPE = 2  # robomimic's EnvType.GYM_TYPE
EXTRA = ("x_hat", "x_bar", "u_bar", "timing_ms")


def _put(g: h5py.Group, name: str, arr: np.ndarray) -> h5py.Dataset:
    rows = max(1, min(256, arr.shape[0]))
    opts: dict[str, Any] = {"compression": "lzf", "shuffle": arr.dtype.itemsize > 1}
    return g.create_dataset(name, data=arr, chunks=(rows, *arr.shape[1:]), **opts)


def _names(indices: list[int]) -> np.ndarray:
    return np.array([f"demo_{i}".encode() for i in indices], dtype="S")


def write(source: Source, root: Path, valid_fraction: float = 0.1) -> dict[str, Any]:
    """Write ``source`` as ``root / dataset.hdf5`` in robomimic's layout.

    Args:
        valid_fraction: share of demonstrations (with their tube blocks) in mask/valid:
            the last round(fraction * D) ones, at least one when there are two or more
            demonstrations, none with a single demonstration.
    """
    require(0.0 <= valid_fraction < 1.0, "valid_fraction",
            f"must be in [0, 1), got {valid_fraction}")
    demos = source.demonstrations
    n_valid = 0
    if len(demos) >= 2 and valid_fraction > 0:
        n_valid = min(len(demos) - 1, max(1, round(valid_fraction * len(demos))))
    valid_demos = {d.index for d in demos[len(demos) - n_valid:]}
    name_of_demo = {d.index: i for i, d in enumerate(demos)}
    masks: dict[str, list[int]] = {k: [] for k in (
        "demonstrations", "tube", "train", "valid", "train_demonstrations",
        "valid_demonstrations")}
    total = 0
    path = root / FILE_NAME
    # libver "latest": robomimic opens files with swmr=True, which needs the newest superblock
    with h5py.File(path, "w", libver="latest") as f:
        data = f.create_group("data")
        for k, ep in enumerate(source.episodes):
            n = len(ep)
            g = data.create_group(f"demo_{k}")
            obs = g.create_group("obs")
            c = {name: np.asarray(a, dtype=np.float32) if a.dtype.kind == "f" else a
                 for name, a in ep.columns.items()}
            obs_arrays = {"other": c["other"], "reference": c["reference"]}
            if ep.image is not None:
                obs_arrays = {"image": np.ascontiguousarray(np.moveaxis(ep.image, 1, -1)),
                              **obs_arrays}
            nxt = g.create_group("next_obs")
            for name, arr in obs_arrays.items():
                ds = _put(obs, name, arr)
                if ep.kind == DEMO:
                    _put(nxt, name, np.concatenate([arr[1:], arr[-1:]]))
                else:
                    nxt[name] = ds  # hard link: the same data, no extra storage
            _put(g, "actions", c["action"])
            _put(g, "rewards", np.zeros(n, np.float32))
            dones = np.ones(n, np.int64) if ep.kind == TUBE else np.zeros(n, np.int64)
            dones[-1] = 1
            _put(g, "dones", dones)
            _put(g, "states", c["x"])
            for name in EXTRA:
                _put(g, name, c[name])
            _put(g, "source_step", c["source_step"])
            src = f"demo_{name_of_demo[ep.source_demo]}" if ep.source_demo >= 0 else ""
            g.attrs.update({"num_samples": n, "kind": ep.kind, "tubeaug_index": ep.index,
                            "seed": ep.seed, "domain": ep.domain, "source_demo": src})
            split = "valid" if ep.source_demo in valid_demos else "train"
            masks["demonstrations" if ep.kind == DEMO else "tube"].append(k)
            masks[split].append(k)
            if ep.kind == DEMO:
                masks[f"{split}_demonstrations"].append(k)
            total += n
        domains = sorted({d.domain for d in demos})
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps({
            "env_name": ENV_ID, "type": GYM_ENV_TYPE,
            "env_kwargs": {"domain": domains[0] if len(domains) == 1 else domains}})
        data.attrs["tubeaug"] = json.dumps(source.metadata(), sort_keys=True)
        mask = f.create_group("mask")
        for name, idx in masks.items():
            mask.create_dataset(name, data=_names(idx))
    return {"episodes": len(source.episodes), "frames": total, "file": FILE_NAME,
            "valid_demonstrations": n_valid}
