"""A toy experiment kind, the whole of it in this file plus its one :func:`register` call: a
configuration with one field (and its folder), a run that writes a record, a report from it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from tubeaug.experiments.kind import Experiment
from tubeaug.experiments.registry import register
from tubeaug.io import atomic_write_text, copy_records, read_json, write_json
from tubeaug.runner.grid import RECORD_FILE
from tubeaug.runner.manifest import claim_folder


@dataclass(frozen=True)
class ToyConfig:
    """The toy's configuration: one field, and the folder it writes."""

    value: int = 1
    out: Path = Path("runs/toy")


@dataclass(frozen=True)
class ToyRecord:
    """What the toy measured."""

    value: int
    square: int


class Toy(Experiment[ToyConfig]):
    """Squares its value."""

    name: ClassVar[str] = "toy"
    config_type: ClassVar[type[Any]] = ToyConfig
    preset_prefix: ClassVar[str] = "toy"
    report_after_run: ClassVar[bool] = True

    def run(self, cfg: ToyConfig, progress: bool) -> Any:
        claim_folder(cfg.out, self.name)
        write_json(Path(cfg.out) / RECORD_FILE, ToyRecord(cfg.value, cfg.value ** 2))
        return None

    def report(self, folder: Path) -> Path:
        rec = read_json(Path(folder) / RECORD_FILE, ToyRecord)
        return atomic_write_text(Path(folder) / "report.md",
                                 f"# toy\n\n{rec.value} squared is {rec.square}.\n")

    def archive(self, folder: Path, dest: Path) -> Path:
        copy_records(folder, dest, [RECORD_FILE])
        return self.report(dest)


TOY = Toy()
register("toy", "toy_experiment:TOY", "A toy experiment: squares its value.")
