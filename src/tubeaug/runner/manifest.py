"""The manifest of a run folder: ``tubeaug.json`` = {format, kind, version}, written atomically
(through :func:`tubeaug.io.write_json`) when a run claims its folder, so that ``tubeaug report
DIR`` knows which experiment wrote the folder without guessing from the files it holds.

Folders written before the manifest existed have none; :func:`read_manifest` returns None for
them and the caller falls back to the files that told the kind then.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tubeaug.errors import ConfigError
from tubeaug.io import read_json, write_json

MANIFEST_FILE = "tubeaug.json"
MANIFEST_FORMAT = "tubeaug-run"
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class Manifest:
    """``tubeaug.json``: which experiment kind a run folder holds.

    Attributes:
        kind: the experiment's registered name (``learn``, ``sweep``, ``study``, ...).
        format: always :data:`MANIFEST_FORMAT`.
        version: the manifest's format version.
    """

    kind: str
    format: str = MANIFEST_FORMAT
    version: int = MANIFEST_VERSION

    def __post_init__(self) -> None:
        if self.format != MANIFEST_FORMAT:
            raise ConfigError("format", f"a run manifest has format {MANIFEST_FORMAT!r}, got "
                                        f"{self.format!r}")
        if self.version != MANIFEST_VERSION:
            raise ConfigError("version", f"run manifest version {self.version} is not supported "
                                         f"(this tubeaug reads version {MANIFEST_VERSION})")


def read_manifest(folder: Path) -> Manifest | None:
    """The manifest of ``folder``; None when it has none (a folder from before manifests).

    Raises:
        ConfigError: the manifest exists but does not read as one (naming the file).
    """
    path = Path(folder) / MANIFEST_FILE
    return read_json(path, Manifest) if path.is_file() else None


def claim_folder(folder: Path, kind: str) -> Path:
    """Create ``folder`` if needed and write its manifest for ``kind`` (once; later runs of the
    same kind leave it as it is).

    Returns:
        The manifest's path.

    Raises:
        ConfigError: the folder's manifest names another kind.
    """
    folder = Path(folder)
    path = folder / MANIFEST_FILE
    stored = read_manifest(folder)
    if stored is None:
        folder.mkdir(parents=True, exist_ok=True)
        write_json(path, Manifest(kind))
    elif stored.kind != kind:
        raise ConfigError(str(folder), f"holds a {stored.kind} run ({MANIFEST_FILE}), not a "
                                       f"{kind}; pass another --out")
    return path
