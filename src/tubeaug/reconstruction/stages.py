"""Resumable stages: atomic outputs, a record per finished stage, progress lines with times.

Each stage writes its outputs into the output folder through a temporary name and a rename, so a
crash leaves either the old output or none. When it has finished, a record
``stages/<name>.json`` names its key (a digest of the inputs and of the configuration of this
and all earlier stages), its outputs and its duration. A rerun skips a stage whose record has the
same key and whose outputs all exist; a stage whose key changed runs again, and so does every
later stage (their keys include it).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

LOG = logging.getLogger("tubeaug.reconstruction")

#: A stage's progress callback: called with (done, total); whatever it returns is ignored.
Progress = Callable[[int, int], object]


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path``; renamed onto it when the block succeeds.

    Works for a file or a folder (an existing folder at ``path`` is replaced).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    _remove(tmp)
    try:
        yield tmp
        if path.is_dir() and tmp.is_dir():
            old = path.with_name(f".{path.name}.old{os.getpid()}")
            os.replace(path, old)
            os.replace(tmp, path)
            _remove(old)
        else:
            os.replace(tmp, path)
    finally:
        _remove(tmp)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    elif p.exists() or p.is_symlink():
        p.unlink()


def save_npz(path: Path, **arrays: np.ndarray) -> Path:
    """Write arrays to ``path`` (.npz, uncompressed) atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        # numpy's default, named so that no array's name is taken for the keyword
        np.savez(f, allow_pickle=True, **arrays)
    return Path(path)


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """All arrays of an .npz file, loaded into memory."""
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def save_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented JSON atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return Path(path)


def chain_key(*parts: str) -> str:
    """A stage key from its upstream key and its own digests."""
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class StageResult:
    """What a stage returned, how long it took and whether it was resumed from disk.

    Attributes:
        name: stage name.
        info: the stage's JSON-serialisable summary (counts, errors, file names).
        seconds: wall time of the run that produced it [s] (the original run when resumed).
        resumed: True when a finished earlier run was reused.
        key: the stage key.
    """

    name: str
    info: dict
    seconds: float
    resumed: bool
    key: str


class StageStore:
    """Runs named stages in an output folder, skipping those already finished with the same key.

    Args:
        out_dir: the output folder (created).
        progress: log a line when a stage starts, finishes or is resumed.
    """

    def __init__(self, out_dir: Path, progress: bool = True) -> None:
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.progress = progress

    def record_path(self, name: str) -> Path:
        """Where the record of stage ``name`` is kept."""
        return self.out_dir / "stages" / f"{name}.json"

    def finished(self, name: str, key: str) -> dict | None:
        """The record of a finished run of ``name`` with ``key`` whose outputs exist, or None."""
        path = self.record_path(name)
        if not path.is_file():
            return None
        try:
            rec = json.loads(path.read_text())
        except ValueError:
            return None
        if rec.get("key") != key:
            return None
        if not all((self.out_dir / o).exists() for o in rec.get("outputs", [])):
            return None
        return rec

    def run(self, name: str, key: str, fn: Callable[[], tuple[dict, list[str]]]) -> StageResult:
        """Run stage ``name`` unless a finished run with ``key`` exists.

        ``fn`` writes its outputs (paths relative to the output folder) atomically and returns
        (info, outputs); its record is written last, so an interrupted stage is redone.
        """
        rec = self.finished(name, key)
        if rec is not None:
            self.log(f"stage {name}: resumed (finished earlier in {rec['seconds']:.1f} s)")
            return StageResult(name, rec["info"], float(rec["seconds"]), True, key)
        self.record_path(name).unlink(missing_ok=True)
        self.log(f"stage {name}: started")
        t0 = time.perf_counter()
        info, outputs = fn()
        seconds = time.perf_counter() - t0
        save_json(self.record_path(name), {"name": name, "key": key, "seconds": seconds,
                                           "outputs": outputs, "info": info})
        self.log(f"stage {name}: done in {seconds:.1f} s")
        return StageResult(name, info, seconds, False, key)

    def log(self, message: str) -> None:
        """A progress line on stderr (when ``progress``) and to the logger."""
        LOG.info(message)
        if self.progress:
            from tqdm import tqdm

            tqdm.write(f"[reconstruction {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr)
