"""Resumable stages: atomic outputs, a record per finished stage, progress lines with times.

Each stage writes its outputs into the output folder through :mod:`tubeaug.io`'s atomic writers
(``atomic_path`` for a file, ``atomic_dir`` for a folder), so a crash leaves either the old
output or none. When it has finished, a record ``stages/<name>.json`` (a :class:`StageRecord`)
names its key (a digest of the inputs and of the configuration of this and all earlier stages),
its outputs, its duration and its typed summary. A rerun skips a stage whose record has the same
key, reads back as this version's summary and whose outputs all exist; a stage whose key changed
runs again, and so does every later stage (their keys include it).
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from tubeaug.errors import ConfigError
from tubeaug.io import atomic_path, from_dict, to_jsonable, write_json

LOG = logging.getLogger("tubeaug.reconstruction")

#: A stage's progress callback: called with (done, total); whatever it returns is ignored.
Progress = Callable[[int, int], object]

#: A stage's summary: a frozen dataclass of :mod:`tubeaug.reconstruction.summaries`.
Info = TypeVar("Info")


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


def chain_key(*parts: str) -> str:
    """A stage key from its upstream key and its own digests."""
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class StageRecord:
    """``stages/<name>.json``: what a finished stage wrote.

    Attributes:
        name: stage name.
        key: the stage key it ran with.
        seconds: its wall time [s].
        outputs: its outputs, relative to the output folder.
        info: its summary as JSON data (read back into the stage's summary type).
    """

    name: str
    key: str
    seconds: float
    outputs: list[str]
    info: dict[str, Any]


@dataclass(frozen=True)
class StageResult(Generic[Info]):
    """What a stage returned, how long it took and whether it was resumed from disk.

    Attributes:
        name: stage name.
        info: the stage's typed summary (counts, errors).
        seconds: wall time of the run that produced it [s] (the original run when resumed).
        resumed: True when a finished earlier run was reused.
        key: the stage key.
    """

    name: str
    info: Info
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

    def finished(self, name: str, key: str, info_type: type[Info]) -> StageResult[Info] | None:
        """The finished run of ``name`` with ``key`` whose outputs exist, or None (also for a
        record that is unreadable or does not fit ``info_type``: the stage is then redone)."""
        path = self.record_path(name)
        if not path.is_file():
            return None
        try:
            rec = from_dict(StageRecord, json.loads(path.read_text()), str(path))
            info = from_dict(info_type, rec.info, f"{path}.info")
        except (ValueError, ConfigError):
            return None
        if rec.key != key or not all((self.out_dir / o).exists() for o in rec.outputs):
            return None
        return StageResult(name, info, float(rec.seconds), True, key)

    def run(self, name: str, key: str, fn: Callable[[], tuple[Info, list[str]]],
            info_type: type[Info]) -> StageResult[Info]:
        """Run stage ``name`` unless a finished run with ``key`` exists.

        ``fn`` writes its outputs (paths relative to the output folder) atomically and returns
        (summary, outputs); its record is written last, so an interrupted stage is redone.
        """
        done = self.finished(name, key, info_type)
        if done is not None:
            self.log(f"stage {name}: resumed (finished earlier in {done.seconds:.1f} s)")
            return done
        self.record_path(name).unlink(missing_ok=True)
        self.log(f"stage {name}: started")
        t0 = time.perf_counter()
        info, outputs = fn()
        seconds = time.perf_counter() - t0
        write_json(self.record_path(name),
                   StageRecord(name, key, seconds, outputs, to_jsonable(info)))
        self.log(f"stage {name}: done in {seconds:.1f} s")
        return StageResult(name, info, seconds, False, key)

    def log(self, message: str) -> None:
        """A progress line on stderr (when ``progress``) and to the logger."""
        LOG.info(message)
        if self.progress:
            from tqdm import tqdm

            tqdm.write(f"[reconstruction {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr)
