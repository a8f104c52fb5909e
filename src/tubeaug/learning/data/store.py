"""Demonstration datasets on disk: one HDF5 file holding demonstrations and augmented samples.

Layout (schema version 1, documented in ``docs/data.md``)::

    /                 attrs: format, schema_version, created_utc, updated_utc,
                             config (JSON), seeds (JSON list), versions (JSON)
    /demos/000000     datasets: other, reference, u, x_hat, x_bar, u_bar, x, timing_ms[, image]
                      attrs: kind="demo", length, seed, domain, has_image, config (JSON)
    /samples/000000   datasets: other, reference, u, x_target, source_step[, image]
                      attrs: kind="samples", length, seed (-1: unknown), demo (-1: none),
                             has_image, config (JSON)

Every dataset is chunked along its first axis, compressed (LZF by default; measured faster
than gzip for 64x64 uint8 camera images at a similar ratio, see ``tubeaug.bench.data``) and
checksummed: HDF5's Fletcher-32 filter stores a checksum with every chunk and verifies it on
every read, so bytes damaged on disk give a :class:`~tubeaug.errors.ConfigError` naming the file
and the array instead of silently wrong values. Files written before checksums existed stay
readable; reading them warns once (:class:`UnverifiedDatasetWarning`).

Writes are transactions: :class:`DatasetWriter` copies the existing file to a temporary file
beside it, appends there and atomically renames it over the original on success. A crash or an
exception mid-write leaves the original file untouched, so every finished transaction survives.
A lock file serialises concurrent writers; the next writer deletes temporary files that a
killed writer left behind. Cost: one file copy per transaction (batch the appends of a
collection round into one ``with`` block).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import shutil
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

import h5py
import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_path, to_jsonable
from tubeaug.learning.data.records import AugmentedSamples, Demonstration

FORMAT = "tubeaug.dataset"
SCHEMA_VERSION = 1
DEMO_FIELDS = ("other", "reference", "u", "x_hat", "x_bar", "u_bar", "x", "timing_ms")
SAMPLE_FIELDS = ("other", "reference", "u", "x_target", "source_step")
COMPRESSIONS = ("lzf", "gzip", "none")

T = TypeVar("T")

__all__ = [
    "AugmentedSamples", "DatasetInfo", "DatasetWriter", "Demonstration", "GroupInfo",
    "StorageConfig", "UnverifiedDatasetWarning", "dataset_info", "open_checked", "read_array",
    "read_demonstrations", "read_samples", "write_dataset",
]


class UnverifiedDatasetWarning(UserWarning):
    """A dataset file written without checksums: damaged bytes would go unnoticed."""


@dataclass(frozen=True)
class StorageConfig:
    """How arrays are laid out in the file.

    Attributes:
        compression: "lzf" (fast, default), "gzip" (slightly smaller, slower) or "none".
        gzip_level: 1..9, used with gzip.
        chunk_rows: rows (steps or samples) per chunk; a lazy reader decodes whole chunks.
    """

    compression: str = "lzf"
    gzip_level: int = 4
    chunk_rows: int = 256

    def __post_init__(self) -> None:
        require(self.compression in COMPRESSIONS, "storage.compression",
                f"must be one of {COMPRESSIONS}, got {self.compression!r}")
        require(1 <= self.gzip_level <= 9, "storage.gzip_level",
                f"must be in 1..9, got {self.gzip_level}")
        require(self.chunk_rows >= 1, "storage.chunk_rows", f"must be >= 1, got {self.chunk_rows}")


@dataclass(frozen=True)
class GroupInfo:
    """Metadata of one stored group (read without touching the arrays)."""

    name: str  # e.g. "demos/000000"
    kind: str  # "demo" or "samples"
    length: int
    has_image: bool
    image_shape: tuple[int, ...] | None  # (1, H, W)
    window: int  # states per reference window, N + 1
    seed: int
    demo: int  # samples: index of the source demonstration in this file, -1 if none


@dataclass(frozen=True)
class DatasetInfo:
    """File-level metadata and the list of groups of one dataset file."""

    path: Path
    schema_version: int
    config: dict[str, Any]
    seeds: tuple[int, ...]
    versions: dict[str, str]
    demos: tuple[GroupInfo, ...]
    samples: tuple[GroupInfo, ...]


def _versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for pkg in ("numpy", "torch", "h5py", "tubeaug"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def _dumps(value: Any, field: str) -> str:
    try:
        return json.dumps(to_jsonable(value), sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ConfigError(field, f"cannot be stored as JSON: {exc}") from exc


@contextlib.contextmanager
def guard(path: Path, what: str) -> Iterator[None]:
    """Turn h5py's low-level errors while ``what`` into one ConfigError naming the file."""
    try:
        yield
    except ConfigError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        if _is_checksum_error(exc):
            raise ConfigError(str(path), f"cannot {what}: checksum mismatch, the file's bytes "
                                         f"are damaged; restore or regenerate it ({exc})") from exc
        raise ConfigError(str(path), f"cannot {what}: the file is truncated, corrupt or not a "
                                     f"tubeaug dataset ({exc})") from exc


def _is_checksum_error(exc: BaseException) -> bool:
    """HDF5's report of a failed Fletcher-32 check (or of a filter that could not decode the
    damaged bytes of a chunk)."""
    text = str(exc).lower()
    return "fletcher32" in text or "checksum" in text or "filter returned failure" in text


def read_array(path: Path, grp: h5py.Group, name: str) -> np.ndarray:
    """The whole array ``name`` of ``grp``, its checksums verified.

    Raises:
        ConfigError: (field: the file) naming the array, when a chunk fails its checksum or
            cannot be decoded.
    """
    with guard(path, f"read array {grp.name.lstrip('/')}/{name}"):
        return np.asarray(grp[name][()])


def _warn_unverified(f: h5py.File, path: Path) -> None:
    """Warn when the file's arrays carry no checksums (written by an older tubeaug)."""
    for kind in ("demos", "samples"):
        for _, grp in f.get(kind, {}).items():
            for name in grp:
                ds = grp[name]
                if isinstance(ds, h5py.Dataset) and not ds.fletcher32:
                    warnings.warn(f"{path}: written without checksums (an older tubeaug); "
                                  "damaged bytes would not be detected. Rewrite it to add them.",
                                  UnverifiedDatasetWarning, stacklevel=3)
                    return


def open_checked(path: str | Path, **kwargs: Any) -> h5py.File:
    """Open a dataset file read-only after checking its format, schema version and groups.

    Raises:
        ConfigError: missing, unreadable, truncated or corrupt file, foreign format, another
            schema version, or a group with missing or inconsistent arrays.
    """
    path = Path(path)
    require(path.is_file(), str(path), "dataset file does not exist")
    with guard(path, "open it"):
        f = h5py.File(path, "r", **kwargs)
    try:
        _validate(f, path)
        with guard(path, "read its metadata"):
            _warn_unverified(f, path)
    except BaseException:
        f.close()
        raise
    return f


def _validate(f: h5py.File, path: Path) -> None:
    with guard(path, "read its metadata"):
        fmt = f.attrs.get("format")
        if isinstance(fmt, bytes):
            fmt = fmt.decode()
        require(fmt == FORMAT, str(path), f"not a tubeaug dataset (format attribute {fmt!r})")
        version = int(f.attrs.get("schema_version", -1))
        require(version == SCHEMA_VERSION, str(path),
                f"schema version {version}, this tubeaug reads version {SCHEMA_VERSION}: "
                "regenerate the dataset with this version")
        for kind, fields in (("demos", DEMO_FIELDS), ("samples", SAMPLE_FIELDS)):
            for name, grp in f.get(kind, {}).items():
                where = f"group {kind}/{name}"
                needed = fields + (("image",) if grp.attrs.get("has_image", False) else ())
                missing = [k for k in needed if k not in grp]
                require(not missing, str(path), f"{where} lacks arrays {missing}")
                n = int(grp.attrs["length"])
                bad = [k for k in needed if grp[k].shape[0] != n]
                require(not bad, str(path), f"{where}: arrays {bad} do not hold {n} rows")


def _group_info(grp: h5py.Group) -> GroupInfo:
    has_image = bool(grp.attrs["has_image"])
    return GroupInfo(
        name=grp.name.lstrip("/"), kind=str(grp.attrs["kind"]), length=int(grp.attrs["length"]),
        has_image=has_image, image_shape=tuple(grp["image"].shape[1:]) if has_image else None,
        window=int(grp["reference"].shape[1]), seed=int(grp.attrs["seed"]),
        demo=int(grp.attrs.get("demo", -1)),
    )


def dataset_info(path: str | Path) -> DatasetInfo:
    """File-level metadata and group list of a dataset file (validated)."""
    path = Path(path)
    with open_checked(path) as f, guard(path, "read its metadata"):
        return DatasetInfo(
            path=path, schema_version=int(f.attrs["schema_version"]),
            config=json.loads(f.attrs["config"]), seeds=tuple(json.loads(f.attrs["seeds"])),
            versions=json.loads(f.attrs["versions"]),
            demos=tuple(_group_info(g) for _, g in sorted(f.get("demos", {}).items())),
            samples=tuple(_group_info(g) for _, g in sorted(f.get("samples", {}).items())),
        )


def _read_groups(path: Path, section: str, fields: Sequence[str], what: str,
                 make: Callable[[dict[str, np.ndarray], np.ndarray | None, Any], T]) -> list[T]:
    """Every group of ``section`` ("demos" or "samples"), in the order they were appended, each
    as ``make(its arrays of fields, its image or None, its attrs)``."""
    out = []
    with open_checked(path) as f, guard(path, f"read its {what}"):
        for _, g in sorted(f.get(section, {}).items()):
            arrays = {k: read_array(path, g, k) for k in fields}
            image = read_array(path, g, "image") if g.attrs["has_image"] else None
            out.append(make(arrays, image, g.attrs))
    return out


def _demonstration(arrays: dict[str, np.ndarray], image: np.ndarray | None, attrs: Any
                   ) -> Demonstration:
    """One demos group's demonstration."""
    return Demonstration(**arrays, seed=int(attrs["seed"]), domain=str(attrs["domain"]),
                         image=image)


def read_demonstrations(path: str | Path) -> list[Demonstration]:
    """All demonstrations of a file, in the order they were appended."""
    return _read_groups(Path(path), "demos", DEMO_FIELDS, "demonstrations", _demonstration)


def _samples(arrays: dict[str, np.ndarray], image: np.ndarray | None, attrs: Any
             ) -> AugmentedSamples:
    """One samples group's block (its ``seed`` attr -1: unknown)."""
    seed = int(attrs["seed"])
    return AugmentedSamples(**arrays, image=image, seed=None if seed < 0 else seed)


def read_samples(path: str | Path) -> list[AugmentedSamples]:
    """All augmented sample blocks of a file, in the order they were appended."""
    return _read_groups(Path(path), "samples", SAMPLE_FIELDS, "samples", _samples)


class DatasetWriter:
    """One atomic append transaction on a dataset file (created if missing).

    Example::

        with DatasetWriter(path, config=cfg, seeds=[seed]) as w:
            d = w.add_demonstration(demo)
            w.add_samples(samples, demo=d)

    Nothing is visible at ``path`` until the block exits without an exception; then the file
    holds the previous groups plus the new ones.

    Args:
        path: the dataset file.
        config: JSON-serialisable mapping or dataclass describing how the data was made; it
            replaces the file's ``config`` attribute and is stored on each new group too.
        seeds: seeds used by this transaction, appended to the file's ``seeds`` attribute.
        storage: chunking and compression of the new arrays.
    """

    def __init__(self, path: str | Path, *, config: Any = None, seeds: Sequence[int] = (),
                 storage: StorageConfig | None = None) -> None:
        self.path = Path(path)
        self.storage = storage or StorageConfig()
        self._config = _dumps(config if config is not None else {}, "dataset.config")
        require(len(self._config) < 60_000, "dataset.config",
                f"JSON form is {len(self._config)} bytes; HDF5 attributes hold < 64 kB")
        self._seeds = [int(s) for s in seeds]
        self._lock_path = self.path.parent / f".{self.path.name}.lock"
        self._lock: Any = None
        self._file: h5py.File | None = None
        self._stack: contextlib.ExitStack | None = None

    def __enter__(self) -> DatasetWriter:
        require(self.path.parent.is_dir(), str(self.path), "parent folder does not exist")
        self._lock = open(self._lock_path, "w")  # noqa: SIM115 -- held until __exit__
        fcntl.flock(self._lock, fcntl.LOCK_EX)
        self._stack = contextlib.ExitStack()
        try:
            # Under the lock no other writer is active: temporary files left here were
            # abandoned by a writer that crashed or was killed.
            for stale in self.path.parent.glob(f".{self.path.name}.tmp-*"):
                stale.unlink(missing_ok=True)
            tmp = self._stack.enter_context(atomic_path(self.path))
            if self.path.exists():
                open_checked(self.path).close()
                shutil.copyfile(self.path, tmp)
                self._file = h5py.File(tmp, "a")
            else:
                self._file = h5py.File(tmp, "w")
                self._file.attrs["format"] = FORMAT
                self._file.attrs["schema_version"] = SCHEMA_VERSION
                self._file.attrs["created_utc"] = _utc()
                self._file.attrs["seeds"] = "[]"
            f = self._file
            f.attrs["config"] = self._config
            f.attrs["seeds"] = json.dumps(json.loads(f.attrs["seeds"]) + self._seeds)
            f.attrs["versions"] = json.dumps(_versions(), sort_keys=True)
            f.attrs["updated_utc"] = _utc()
        except BaseException as exc:
            self._finish(exc)
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._finish(exc)

    def _finish(self, exc: BaseException | None) -> None:
        """Close the file; publish it (``exc`` None) or discard it; release the lock."""
        stack, self._stack = self._stack, None
        try:
            if self._file is not None:
                f, self._file = self._file, None
                f.close()
        except BaseException as err:
            exc = exc or err
            raise
        finally:
            try:
                if stack is not None and exc is None:
                    stack.close()  # fsync and rename over the original
                elif stack is not None and exc is not None:
                    stack.__exit__(type(exc), exc, exc.__traceback__)  # delete the temporary
            finally:
                if self._lock is not None:
                    fcntl.flock(self._lock, fcntl.LOCK_UN)
                    self._lock.close()
                    self._lock = None

    def _new_group(self, kind: str) -> tuple[h5py.Group, int]:
        if self._file is None:
            raise ConfigError("dataset", "use DatasetWriter inside a `with` block")
        parent = self._file.require_group(kind)
        index = len(parent)
        return parent.create_group(f"{index:06d}"), index

    def _put(self, grp: h5py.Group, name: str, arr: np.ndarray) -> None:
        rows = max(1, min(self.storage.chunk_rows, arr.shape[0]))
        opts: dict[str, Any] = {}
        if self.storage.compression != "none":
            opts["compression"] = self.storage.compression
            if self.storage.compression == "gzip":
                opts["compression_opts"] = self.storage.gzip_level
            opts["shuffle"] = arr.dtype.itemsize > 1
        # fletcher32: a checksum per chunk, verified by HDF5 on every read
        grp.create_dataset(name, data=arr, chunks=(rows, *arr.shape[1:]), fletcher32=True,
                           **opts)

    def _add_group(self, section: str, fields: Sequence[str],
                   record: Demonstration | AugmentedSamples) -> tuple[h5py.Group, int]:
        """A new group of ``section`` holding ``record``'s arrays ``fields`` (and its image);
        returns it and its index."""
        grp, index = self._new_group(section)
        for name in fields:
            self._put(grp, name, getattr(record, name))
        if record.image is not None:
            self._put(grp, "image", record.image)
        return grp, index

    def add_demonstration(self, demo: Demonstration) -> int:
        """Append a demonstration; returns its index among the file's demonstrations."""
        require(isinstance(demo, Demonstration), "dataset.demonstration",
                f"expected a Demonstration, got {type(demo).__name__}")
        grp, index = self._add_group("demos", DEMO_FIELDS, demo)
        grp.attrs.update({"kind": "demo", "length": len(demo), "seed": demo.seed,
                          "domain": demo.domain, "has_image": demo.has_image,
                          "config": self._config})
        return index

    def add_samples(self, samples: AugmentedSamples, demo: int | None = None) -> int:
        """Append a block of samples drawn around demonstration ``demo`` of this file.

        Returns:
            The block's index among the file's sample blocks.
        """
        require(isinstance(samples, AugmentedSamples), "dataset.samples",
                f"expected AugmentedSamples, got {type(samples).__name__}")
        assert self._file is not None
        n_demos = len(self._file.get("demos", {}))
        if demo is not None:
            require(0 <= demo < n_demos, "dataset.samples.demo",
                    f"demonstration {demo} is not in the file (it holds {n_demos})")
        grp, index = self._add_group("samples", SAMPLE_FIELDS, samples)
        grp.attrs.update({"kind": "samples", "length": len(samples),
                          "seed": -1 if samples.seed is None else samples.seed,
                          "demo": -1 if demo is None else int(demo),
                          "has_image": samples.has_image, "config": self._config})
        return index


def write_dataset(path: str | Path, demonstrations: Sequence[Demonstration] = (),
                  samples: Sequence[AugmentedSamples | tuple[AugmentedSamples, int]] = (), *,
                  config: Any = None, seeds: Sequence[int] = (),
                  storage: StorageConfig | None = None) -> Path:
    """Append demonstrations and sample blocks to ``path`` in one atomic transaction.

    ``samples`` items are blocks or (block, index of its demonstration in this call's list).
    """
    path = Path(path)
    with DatasetWriter(path, config=config, seeds=seeds, storage=storage) as w:
        indices = [w.add_demonstration(d) for d in demonstrations]
        for item in samples:
            block, demo = item if isinstance(item, tuple) else (item, None)
            w.add_samples(block, demo=None if demo is None else indices[demo])
    return path


def _utc() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def group_arrays(grp: h5py.Group) -> Mapping[str, h5py.Dataset]:
    """The arrays of a group by their training names: image, other, reference, u, state, step."""
    demo = grp.attrs["kind"] == "demo"
    names = {"other": "other", "reference": "reference", "u": "u",
             "state": "x_hat" if demo else "x_target"}
    out = {key: grp[name] for key, name in names.items()}
    if grp.attrs["has_image"]:
        out["image"] = grp["image"]
    return out
