"""A torch ``Dataset`` of training samples over one or more dataset files, read lazily.

Every stored group (demonstration steps and augmented sample blocks) contributes rows. A row is a
dict of tensors with the training names::

    image (1, H, W) uint8 [if images], other (5,), reference (N+1, 8), u (3,), state (8,)

``state`` is the demonstration's x_hat or the sample's x_target: the auxiliary target of the
visuomotor policy and the input of the state policy.

Lazy mode decodes whole HDF5 chunks on demand into a per-process LRU cache (so datasets larger
than memory work and a batch of neighbouring rows costs one decode); file handles are opened per
process on first use, so ``DataLoader`` workers each get their own. In-memory mode loads every
array once into one array per key, all groups concatenated (for datasets that fit;
``in_memory=None`` decides from the uncompressed size); :meth:`PolicyDataset.tensors` shares
them with torch without a copy, so a trainer gathers a batch with one index per array.
``dataset[i]`` gives one row, ``dataset[index_array]`` a batch (rows in the given order).
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from tubeaug.errors import ConfigError, require
from tubeaug.learning.data.normalization import NormStats
from tubeaug.learning.data.store import group_arrays, guard, open_checked

KEYS = ("image", "other", "reference", "u", "state")


class _Options(TypedDict):
    """The constructor options an in-memory copy (:meth:`PolicyDataset.to_memory`) inherits."""

    demonstrations: bool
    samples: bool
    cache_mb: float


@dataclass(frozen=True)
class _Source:
    file: int  # index into paths
    group: str  # "demos/000000"
    length: int
    demo: int  # demonstration index in its file this group belongs to, -1 none
    index: int  # group index within its kind
    is_demo: bool
    chunk_rows: int


class PolicyDataset(Dataset):
    """Rows of every demonstration and sample group in ``paths``.

    Args:
        paths: one dataset file or several.
        demonstrations: include the demonstrations' own steps.
        samples: include augmented sample blocks.
        images: True: require images; False: never read them; None: use them if every group
            has them.
        in_memory: load everything up front; None: when the uncompressed size is below
            ``memory_limit_mb``.
        cache_mb: size of the per-process chunk cache in lazy mode.
        memory_limit_mb: threshold of ``in_memory=None``.

    Raises:
        ConfigError: unreadable files, no rows, or groups whose layouts disagree.
    """

    def __init__(self, paths: str | Path | Sequence[str | Path], *, demonstrations: bool = True,
                 samples: bool = True, images: bool | None = None, in_memory: bool | None = None,
                 cache_mb: float = 256.0, memory_limit_mb: float = 2048.0) -> None:
        if isinstance(paths, str | Path):
            paths = [paths]
        self.paths = tuple(Path(p) for p in paths)
        self._options: _Options = {"demonstrations": demonstrations, "samples": samples,
                                   "cache_mb": cache_mb}
        require(len(self.paths) > 0, "dataset.paths", "no dataset file given")
        require(cache_mb > 0, "dataset.cache_mb", "must be positive")
        self._cache_limit = int(cache_mb * 2**20)
        sources: list[_Source] = []
        layouts: set[tuple[Any, ...]] = set()
        with_image: list[bool] = []
        nbytes = 0
        for i, path in enumerate(self.paths):
            with open_checked(path) as f, guard(path, "read its metadata"):
                kinds = (("demos", demonstrations), ("samples", samples))
                for kind, wanted in kinds:
                    if not wanted:
                        continue
                    for name, grp in sorted(f.get(kind, {}).items()):
                        arrays = group_arrays(grp)
                        demo = int(name) if kind == "demos" else int(grp.attrs["demo"])
                        length = int(grp.attrs["length"])
                        chunks = arrays["u"].chunks
                        sources.append(_Source(i, f"{kind}/{name}", length, demo, int(name),
                                               kind == "demos",
                                               int(chunks[0]) if chunks else length))
                        layouts.add((arrays["reference"].shape[1],))
                        with_image.append("image" in arrays)
                        if "image" in arrays:
                            layouts.add(("image", *arrays["image"].shape[1:]))
                        nbytes += sum(int(np.prod(a.shape)) * (1 if k == "image" else 4)
                                      for k, a in arrays.items())
        require(len(sources) > 0, "dataset.paths",
                f"no groups to read in {[str(p) for p in self.paths]}")
        windows = {lay[0] for lay in layouts if lay[0] != "image"}
        image_shapes = {lay[1:] for lay in layouts if lay[0] == "image"}
        require(len(windows) == 1, "dataset.paths",
                f"reference windows of different lengths {windows}")
        require(len(image_shapes) <= 1, "dataset.paths",
                f"images of different shapes {image_shapes}")
        if images is None:
            images = all(with_image)
        elif images:
            require(all(with_image), "dataset.images", "images were requested but some groups "
                                                       "hold none (state-only data)")
        self.has_image = bool(images)
        self.window = int(windows.pop())
        self.image_shape: tuple[int, ...] | None = image_shapes.pop() if self.has_image else None
        self.keys = tuple(k for k in KEYS if k != "image" or self.has_image)
        self._sources = tuple(sources)
        self._offsets = np.cumsum([0] + [s.length for s in sources])
        self.nbytes = nbytes
        self._handles: dict[int, h5py.File] = {}
        self._pid = -1
        self._cache: OrderedDict[tuple[int, str, int], np.ndarray] = OrderedDict()
        self._cache_bytes = 0
        if in_memory is None:
            in_memory = nbytes <= memory_limit_mb * 2**20
        self.in_memory = bool(in_memory)
        self._memory: dict[str, np.ndarray] = {}
        if self.in_memory:
            self._load()

    def _load(self) -> None:
        """Read every group into one preallocated array per key (no concatenation copy)."""
        for n, src in enumerate(self._sources):
            lo = int(self._offsets[n])
            with guard(self.paths[src.file], f"read {src.group}"):
                arrays = group_arrays(self._file(src.file)[src.group])
            for k in self.keys:
                with guard(self.paths[src.file], f"read array {src.group}/{k}"):
                    if k not in self._memory:
                        dtype = np.uint8 if k == "image" else np.float32
                        shape = (len(self), *arrays[k].shape[1:])
                        self._memory[k] = np.empty(shape, dtype=dtype)
                    self._memory[k][lo:lo + src.length] = self._cast(k, arrays[k][()])
        self.close()

    def to_memory(self) -> PolicyDataset:
        """This dataset in memory: itself if it already is, else a new in-memory copy."""
        if self.in_memory:
            return self
        return PolicyDataset(self.paths, images=self.has_image, in_memory=True, **self._options)

    def tensors(self) -> dict[str, torch.Tensor]:
        """Every row as torch tensors sharing the in-memory arrays (no copy): image uint8
        (len, 1, H, W), the rest float32.

        Raises:
            ConfigError: the dataset is read lazily (see :meth:`to_memory`).
        """
        require(self.in_memory, "dataset.in_memory", "tensors() needs an in-memory dataset")
        return {k: torch.from_numpy(self._memory[k]) for k in self.keys}

    # -- bookkeeping -------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._offsets[-1])

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_handles"], state["_pid"] = {}, -1
        state["_cache"], state["_cache_bytes"] = OrderedDict(), 0
        return state

    def close(self) -> None:
        """Close this process's file handles (reopened on the next read)."""
        if self._pid == os.getpid():
            for f in self._handles.values():
                f.close()
        self._handles, self._pid = {}, -1

    def _file(self, i: int) -> h5py.File:
        if self._pid != os.getpid():  # new process (DataLoader worker): own handles and cache
            self._handles, self._pid = {}, os.getpid()
            self._cache, self._cache_bytes = OrderedDict(), 0
        if i not in self._handles:
            self._handles[i] = open_checked(self.paths[i], rdcc_nbytes=0)
        return self._handles[i]

    @staticmethod
    def _cast(key: str, arr: np.ndarray) -> np.ndarray:
        return arr if key == "image" else np.asarray(arr, dtype=np.float32)

    def fingerprint(self) -> list[list[Any]]:
        """[file name, group, length] per group: what a resumed training must see again."""
        return [[self.paths[s.file].name, s.group, s.length] for s in self._sources]

    # -- reading -----------------------------------------------------------------------------
    def _chunk(self, s: int, key: str, cid: int) -> np.ndarray:
        ck = (s, key, cid)
        hit = self._cache.get(ck)
        if hit is not None:
            self._cache.move_to_end(ck)
            return hit
        src = self._sources[s]
        lo = cid * src.chunk_rows
        with guard(self.paths[src.file], f"read {src.group}/{key}"):
            ds = group_arrays(self._file(src.file)[src.group])[key]
            block = self._cast(key, ds[lo:lo + src.chunk_rows])
        self._cache[ck] = block
        self._cache_bytes += block.nbytes
        while self._cache_bytes > self._cache_limit and len(self._cache) > 1:
            _, old = self._cache.popitem(last=False)
            self._cache_bytes -= old.nbytes
        return block

    def _rows(self, s: int, key: str, rows: np.ndarray) -> np.ndarray:
        c = self._sources[s].chunk_rows
        cids = rows // c
        first = int(cids[0])
        if bool((cids == first).all()):
            return self._chunk(s, key, first)[rows - first * c]
        parts = {int(cid): self._chunk(s, key, int(cid)) for cid in np.unique(cids)}
        sample = parts[first]
        out = np.empty((len(rows), *sample.shape[1:]), dtype=sample.dtype)
        for cid, block in parts.items():
            m = cids == cid
            out[m] = block[rows[m] - cid * c]
        return out

    def read(self, indices: np.ndarray) -> dict[str, np.ndarray]:
        """Rows ``indices`` (K,) as numpy arrays with a leading K axis, in the given order."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        n = len(self)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ConfigError("dataset.index", f"indices must lie in [0, {n}), got "
                                               f"[{idx.min()}, {idx.max()}]")
        if self.in_memory:
            return {k: self._memory[k][idx] for k in self.keys}
        src = np.searchsorted(self._offsets, idx, side="right") - 1
        local = idx - self._offsets[src]
        uniq = np.unique(src)
        if len(uniq) == 1:
            s = int(uniq[0])
            return {k: self._rows(s, k, local) for k in self.keys}
        out: dict[str, np.ndarray] = {}
        for s in uniq:
            m = src == s
            for k in self.keys:
                part = self._rows(int(s), k, local[m])
                if k not in out:
                    out[k] = np.empty((len(idx), *part.shape[1:]), dtype=part.dtype)
                out[k][m] = part
        return out

    def __getitem__(self, index: int | np.ndarray | Sequence[int] | torch.Tensor
                    ) -> dict[str, torch.Tensor]:
        if isinstance(index, int | np.integer):
            i = int(index) + (len(self) if index < 0 else 0)
            return {k: torch.from_numpy(v[0]) for k, v in self.read(np.array([i])).items()}
        if isinstance(index, torch.Tensor):
            index = index.numpy()
        return {k: torch.from_numpy(v) for k, v in self.read(np.asarray(index)).items()}

    # -- structure for splitting and shuffling -----------------------------------------------
    def group_ids(self) -> np.ndarray:
        """(len,) id of each row's time step: (file, demonstration or block, step).

        A demonstration's step t and the samples drawn around it share one id, so a split by
        these ids keeps whole time steps on one side.
        """
        keys = []
        for s in self._sources:
            if s.is_demo:
                steps = np.arange(s.length)
            else:
                with guard(self.paths[s.file], f"read {s.group}/source_step"):
                    steps = self._file(s.file)[s.group]["source_step"][()]
            prov = s.demo if s.demo >= 0 else 1_000_000 + s.index
            keys.append(np.stack([np.full(s.length, s.file), np.full(s.length, prov), steps], 1))
        _, inverse = np.unique(np.concatenate(keys), axis=0, return_inverse=True)
        return inverse.reshape(-1).astype(np.int64)

    def block_ids(self) -> np.ndarray:
        """(len,) id of the stored chunk each row lives in (rows of one chunk decode together)."""
        ids, base = [], 0
        for s in self._sources:
            b = np.arange(s.length) // s.chunk_rows
            ids.append(base + b)
            base += int(b[-1]) + 1
        return np.concatenate(ids)

    def statistics(self, indices: np.ndarray | None = None, batch: int = 4096) -> NormStats:
        """Means and standard deviations over rows ``indices`` (default: all), streamed."""
        idx = np.arange(len(self)) if indices is None else np.sort(np.asarray(indices, np.int64))
        require(idx.size > 0, "dataset.statistics", "no rows to compute statistics from")
        if self.image_shape is not None:  # bound the float64 temporaries to ~16 MB
            batch = max(1, min(batch, 2**21 // int(np.prod(self.image_shape))))
        acc: dict[str, list[np.ndarray]] = {}
        shift: dict[str, np.ndarray] = {}
        for lo in range(0, idx.size, batch):
            rows = self.read(idx[lo:lo + batch])
            for k, v in rows.items():
                flat = v.reshape(-1, 1) if k == "image" else v.reshape(-1, v.shape[-1])
                flat = flat.astype(np.float64)
                if k not in shift:
                    shift[k] = flat.mean(0)
                d = flat - shift[k]
                s = acc.setdefault(k, [np.zeros(d.shape[1]), np.zeros(d.shape[1]), np.zeros(1)])
                s[0] += d.sum(0)
                s[1] += (d * d).sum(0)
                s[2] += d.shape[0]
        moments = {}
        for k, (s1, s2, cnt) in acc.items():
            mean = s1 / cnt
            moments[k] = (shift[k] + mean, np.sqrt(np.maximum(s2 / cnt - mean * mean, 0.0)))
        img = moments.get("image", (np.array([127.5]), np.array([255.0])))
        return NormStats(
            image_mean=float(img[0][0]), image_std=float(img[1][0]),
            other_mean=moments["other"][0], other_std=moments["other"][1],
            reference_mean=moments["reference"][0], reference_std=moments["reference"][1],
            u_mean=moments["u"][0], u_std=moments["u"][1],
            state_mean=moments["state"][0], state_std=moments["state"][1], count=int(idx.size),
        )
