"""The contract every experiment kind implements (learn, sweep, study, envelope, ...).

An experiment kind is a configuration type (a frozen dataclass with an ``out`` folder, loaded by
the one config loader from its presets ``<preset_prefix>_<name>.yaml`` or a YAML file), a run
that fills the folder, a report regenerated from the folder's records alone, and an archive of
those records. Its run claims the folder by writing the folder's manifest
(:func:`tubeaug.runner.manifest.claim_folder`; a run on the job grid gets it from
:func:`tubeaug.runner.grid.check_protocol`), from which ``tubeaug report DIR`` knows the kind.
Kinds are registered by name in :mod:`tubeaug.experiments.registry`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

from tubeaug.io import copy_records
from tubeaug.runner.manifest import MANIFEST_FILE

C = TypeVar("C")


class Experiment(ABC, Generic[C]):
    """One experiment kind.

    Attributes:
        name: the kind's registered name and its ``tubeaug`` command.
        config_type: its configuration (a frozen dataclass with an ``out`` field).
        preset_prefix: its presets are ``<preset_prefix>_<name>.yaml``.
        default_preset: the preset loaded when neither ``--preset`` nor ``--config`` is given.
        cli_shortcuts: whether its command takes ``--trajectory``, ``--augment-world`` and
            ``--no-tensorboard`` (configurations with ``task``, ``augment_world`` and ``run``).
        report_after_run: whether its command writes the report once the run has finished
            (else ``--json`` prints what :meth:`run` returned, when it returned something).
    """

    name: ClassVar[str]
    config_type: ClassVar[type[Any]]
    preset_prefix: ClassVar[str]
    default_preset: ClassVar[str] = "quick"
    cli_shortcuts: ClassVar[bool] = False
    report_after_run: ClassVar[bool] = False

    def folder(self, cfg: C) -> Path:
        """The results folder of ``cfg``."""
        return Path(getattr(cfg, "out"))  # noqa: B009 - every config type has ``out``

    @abstractmethod
    def run(self, cfg: C, progress: bool) -> Any:
        """Run (or resume) ``cfg``; returns what ``--json`` prints, or None.

        Raises:
            ConfigError: bad input or a folder of another run, before work starts.
        """

    @abstractmethod
    def report(self, folder: Path) -> Path:
        """Write the report of ``folder`` from its records; returns the report's path."""

    @abstractmethod
    def archive(self, folder: Path, dest: Path) -> Path:
        """Copy the records of ``folder`` (no datasets, checkpoints or meshes) into ``dest`` and
        write the report there, from which :meth:`report` regenerates it; returns its path."""

    def archive_folder(self, folder: Path, dest: Path) -> Path:
        """:meth:`archive`, with the folder's manifest copied too (when it has one)."""
        copy_records(folder, dest, [MANIFEST_FILE])
        return self.archive(folder, dest)
