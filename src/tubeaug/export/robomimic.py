"""Write a tubeaug dataset as a robomimic HDF5 file (``DIR/dataset.hdf5``).

Layout::

    data                         attrs: total (samples in all groups), env_args (JSON),
                                        tubeaug (JSON: source file, config, seeds, versions)
      demo_0 .. demo_{D-1}       the demonstrations, in source order
      demo_D ..                  the tube-augmented sample blocks, in source order
        attrs: num_samples, kind ("demonstration" | "tube"), tubeaug_index, seed, domain,
               source_demo (name of the demonstration it belongs to, "" if none),
               is_tube_sample (0/1), time_split ("train"/"valid" for the two groups of a
               demonstration split by time, else "")
        obs/image    (n, H, W, C) uint8    camera image (robomimic's channel-last layout), C = 3
                                           (grey replicated, the "rgb" modality) or 1
        obs/other    (n, 5)               o_other = [vx, vy, vz, roll, pitch]
        obs/reference (n, N+1, 8)         reference window
        next_obs/*                        demonstrations: obs of the next step (the last step
                                          repeated); tube blocks: links to obs (no successor)
        actions      (n, 3)               expert command u / ancillary label u⁺, U scaled to
                                          [-0.95, 0.95] (tubeaug.export.actions)
                                          unless exported raw
        rewards      (n,)                 zeros (imitation data)
        dones        (n,)                 1 at a demonstration's last step only (0 at the end of
                                          the first group of a time split); 1 for every sample
        states       (n, 8)               true state x / sampled state x⁺
        x_hat, x_bar (n, 8); u_bar (n, 3); source_step (n,); timing_ms (n,)
    mask/train, mask/valid               split by demonstration (two or more: a validation
                                         demonstration takes its tube blocks with it, no
                                         leakage) or, for a single demonstration, by time
                                         (its last 10 % of steps); never empty by default
    mask/demonstrations, mask/tube       demo names of each kind
    mask/demonstrations_train, mask/demonstrations_valid   the demonstration groups of train
                                         and valid (robomimic's "{key}_train"/"{key}_valid"
                                         naming): the sequence-safe keys (for seq_length > 1,
                                         frame stacks, RNNs), since a tube block's rows are not
                                         a time series

Every mask is a (k,) array of group names as bytes (``dtype "S"``), in group order, as
robomimic's ``create_hdf5_filter_key`` writes them. A time split of a single demonstration is
two groups (robomimic's masks name whole groups), so robomimic counts it as two trajectories;
the first one's last step is no terminal: its ``dones`` is 0 and its ``next_obs`` is the
second group's first obs.

All float arrays are float32 (what robomimic's networks consume; tubeaug keeps demonstrations
in float64, so their values are rounded to float32). With ``channels=1`` the image does not fit
robomimic's built-in "rgb" modality (it checks for 3 channels): load it as raw obs.
A training config for robomimic's BC is shipped as ``docs/robomimic_bc.json``
(``docs/data.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from tubeaug.errors import require
from tubeaug.export.common import DEMO, TUBE, Episode, Source, check_channels, with_channels
from tubeaug.export.registry import Exporter, register
from tubeaug.io import dumps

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


def _split(source: Source, valid_fraction: float) -> tuple[set[int], dict[int, int]]:
    """Which source demonstrations go to mask/valid whole, and where single ones are cut.

    Returns:
        (indices of the validation demonstrations, {demonstration index: first step of its
        validation tail}); see :func:`write`.
    """
    demos = source.demonstrations
    if valid_fraction == 0 or not demos:
        return set(), {}
    if len(demos) >= 2:
        n_valid = min(len(demos) - 1, max(1, round(valid_fraction * len(demos))))
        return {d.index for d in demos[len(demos) - n_valid:]}, {}
    (d,) = demos
    n = len(d)
    require(n >= 2, str(source.path),
            "a single demonstration of one step cannot be split into train and valid "
            "(pass valid_fraction=0)")
    tail = min(n - 1, max(1, round(valid_fraction * n)))
    return set(), {d.index: n - tail}


def _rows(ep: Episode, cut: dict[int, int]) -> list[tuple[slice, str]]:
    """The groups an episode becomes: (rows, split), split "train" or "valid"."""
    n = len(ep)
    if ep.kind == DEMO and ep.index in cut:
        return [(slice(0, cut[ep.index]), "train"), (slice(cut[ep.index], n), "valid")]
    return [(slice(0, n), "train")]


#: the mask/ filter keys, in the order they are written: robomimic's own train/valid split,
#: the kinds, and the demonstrations' split under robomimic's "{key}_train"/"{key}_valid"
#: naming (its scripts/split_train_val.py)
MASKS = ("train", "valid", "demonstrations", "tube", "demonstrations_train",
         "demonstrations_valid")


def _write_group(g: h5py.Group, ep: Episode, rows: slice, channels: int, last: bool) -> None:
    """One group ``g`` of rows ``rows`` of ``ep``; ``last``: the group ends the episode."""
    n = rows.stop - rows.start
    obs, nxt = g.create_group("obs"), g.create_group("next_obs")
    c = {name: np.asarray(a, dtype=np.float32) if a.dtype.kind == "f" else a
         for name, a in ep.columns.items()}
    arrays = {"other": c["other"], "reference": c["reference"]}
    if ep.image is not None:
        image = with_channels(ep.image, channels)
        arrays = {"image": np.ascontiguousarray(np.moveaxis(image, 1, -1)), **arrays}
    for name, arr in arrays.items():
        ds = _put(obs, name, arr[rows])
        if ep.kind == DEMO:  # the next step, also across a time split; the last one repeated
            _put(nxt, name, np.concatenate([arr[1:], arr[-1:]])[rows])
        else:
            nxt[name] = ds  # hard link: the same data, no extra storage
    _put(g, "actions", c["action"][rows])
    _put(g, "rewards", np.zeros(n, np.float32))
    dones = np.full(n, int(ep.kind == TUBE), np.int64)  # a sample has no successor
    dones[-1] = int(last or ep.kind == TUBE)  # a demonstration ends once, at its last step
    _put(g, "dones", dones)
    _put(g, "states", c["x"][rows])
    for name in EXTRA:
        _put(g, name, c[name][rows])
    _put(g, "source_step", c["source_step"][rows])


def write(source: Source, root: Path, valid_fraction: float = 0.1,
          channels: int = 3) -> dict[str, Any]:
    """Write ``source`` as ``root / dataset.hdf5`` in robomimic's layout.

    Args:
        valid_fraction: share held out in mask/valid. With two or more demonstrations: the
            last round(fraction * D) demonstrations (at least one, never all), each with the
            tube blocks drawn around it (no leakage). With a single demonstration: its last
            round(fraction * n) steps (at least one) by time, written as a group of their own
            (``time_split`` attribute); its tube blocks stay in train. 0: mask/valid empty.
        channels: 3 (grey replicated, robomimic's "rgb" modality) or 1.

    Returns:
        A summary: episodes, frames, groups, the split, and the groups of every mask (counted
        from the masks written).
    """
    require(0.0 <= valid_fraction < 1.0, "valid_fraction",
            f"must be in [0, 1), got {valid_fraction}")
    check_channels(channels)
    valid_demos, cut = _split(source, valid_fraction)
    masks: dict[str, list[int]] = {k: [] for k in MASKS}
    total = 0
    k = 0
    group_of_demo: dict[int, int] = {}  # source demonstration -> its (first) group
    path = root / FILE_NAME
    # libver "latest": robomimic opens files with swmr=True, which needs the newest superblock
    with h5py.File(path, "w", libver="latest") as f:
        data = f.create_group("data")
        for ep in source.episodes:
            groups = _rows(ep, cut)
            for rows, split in groups:
                n = rows.stop - rows.start
                g = data.create_group(f"demo_{k}")
                if ep.kind == DEMO:
                    group_of_demo.setdefault(ep.index, k)
                _write_group(g, ep, rows, channels, last=rows.stop == len(ep))
                src = (f"demo_{group_of_demo[ep.source_demo]}"
                       if ep.source_demo in group_of_demo else "")
                g.attrs.update({"num_samples": n, "kind": ep.kind, "tubeaug_index": ep.index,
                                "seed": ep.seed, "domain": ep.domain, "source_demo": src,
                                "is_tube_sample": int(ep.kind == TUBE),
                                "time_split": split if len(groups) > 1 else ""})
                if ep.source_demo in valid_demos:
                    split = "valid"
                masks["demonstrations" if ep.kind == DEMO else "tube"].append(k)
                masks[split].append(k)
                if ep.kind == DEMO:
                    masks[f"demonstrations_{split}"].append(k)
                total += n
                k += 1
        domains = sorted({d.domain for d in source.demonstrations})
        data.attrs["total"] = total
        data.attrs["env_args"] = dumps({
            "env_name": ENV_ID, "type": GYM_ENV_TYPE,
            "env_kwargs": {"domain": domains[0] if len(domains) == 1 else domains}},
            indent=None, sort_keys=False)
        data.attrs["tubeaug"] = dumps({**source.metadata(), "channels": channels,
                                       "split": "time" if cut else "demonstrations"},
                                      indent=None)
        mask = f.create_group("mask")
        for name, idx in masks.items():
            mask.create_dataset(name, data=_names(idx))
    return {"episodes": len(source.episodes), "frames": total, "file": FILE_NAME,
            "groups": k, "split": "time" if cut else "demonstrations",
            **{f"mask/{name}": len(idx) for name, idx in masks.items()}}


@dataclass(frozen=True)
class RobomimicOptions:
    """The options of ``export_dataset(..., "robomimic")`` (see :func:`write`), checked on
    construction."""

    valid_fraction: float = 0.1
    channels: int = 3

    def __post_init__(self) -> None:
        require(0.0 <= self.valid_fraction < 1.0, "valid_fraction",
                f"must be in [0, 1), got {self.valid_fraction}")
        check_channels(self.channels)


def _export(source: Source, root: Path, options: RobomimicOptions) -> dict[str, Any]:
    return write(source, root, valid_fraction=options.valid_fraction, channels=options.channels)


register(Exporter("robomimic", _export, RobomimicOptions, f"robomimic's HDF5 layout in "
                                                         f"OUT/{FILE_NAME}"))
