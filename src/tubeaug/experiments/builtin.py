"""The four experiment kinds tubeaug ships, as :class:`~tubeaug.experiments.kind.Experiment`\\ s:
learn (the main job), sweep (the paper's protocol), study (the reconstruction study) and
envelope (the robustness envelope). Registered in :mod:`tubeaug.experiments.registry`."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

from tubeaug.experiments import envelope, learn, study, sweep
from tubeaug.experiments.envelope import EnvelopeConfig
from tubeaug.experiments.envelope_report import archive_envelope, make_envelope_report
from tubeaug.experiments.kind import Experiment
from tubeaug.experiments.learn import LearnConfig, archive_learn, make_learn_report
from tubeaug.experiments.report import archive_records, make_report
from tubeaug.experiments.study import StudyConfig
from tubeaug.experiments.study_report import archive_study, make_study_report
from tubeaug.experiments.sweep_config import SweepConfig

# the runs are looked up in their modules when called (so that a test may replace one)


class Learn(Experiment[LearnConfig]):
    """The main job (``results.json``, ``report.md``); ``--json`` prints its result."""

    name: ClassVar[str] = "learn"
    config_type: ClassVar[type[Any]] = LearnConfig
    preset_prefix: ClassVar[str] = "learn"
    cli_shortcuts: ClassVar[bool] = True

    def run(self, cfg: LearnConfig, progress: bool) -> Any:
        return learn.run_learn(cfg, progress=progress)

    def report(self, folder: Path) -> Path:
        return make_learn_report(folder)

    def archive(self, folder: Path, dest: Path) -> Path:
        return archive_learn(folder, dest)


class Sweep(Experiment[SweepConfig]):
    """The paper's protocol over methods and seeds (``sweep.json``, ``report/``)."""

    name: ClassVar[str] = "sweep"
    config_type: ClassVar[type[Any]] = SweepConfig
    preset_prefix: ClassVar[str] = "sweep"
    cli_shortcuts: ClassVar[bool] = True

    def run(self, cfg: SweepConfig, progress: bool) -> Any:
        sweep.run_sweep(cfg)  # its progress lines are its output, with or without --json
        return None

    def report(self, folder: Path) -> Path:
        return make_report(folder)

    def archive(self, folder: Path, dest: Path) -> Path:
        return archive_records(folder, dest)


class Study(Experiment[StudyConfig]):
    """The reconstruction study (``study.json``, ``table.md``, ``report.md``)."""

    name: ClassVar[str] = "study"
    config_type: ClassVar[type[Any]] = StudyConfig
    preset_prefix: ClassVar[str] = "study"
    default_preset: ClassVar[str] = "reconstruction"
    report_after_run: ClassVar[bool] = True

    def run(self, cfg: StudyConfig, progress: bool) -> Any:
        study.run_study(cfg)
        return None

    def report(self, folder: Path) -> Path:
        return make_study_report(folder)

    def archive(self, folder: Path, dest: Path) -> Path:
        return archive_study(folder, dest)


class Envelope(Experiment[EnvelopeConfig]):
    """The robustness envelope (``envelope.json``, ``table.md``, ``report.md``)."""

    name: ClassVar[str] = "envelope"
    config_type: ClassVar[type[Any]] = EnvelopeConfig
    preset_prefix: ClassVar[str] = "envelope"
    default_preset: ClassVar[str] = "standard"
    report_after_run: ClassVar[bool] = True

    def run(self, cfg: EnvelopeConfig, progress: bool) -> Any:
        envelope.run_envelope(cfg)
        return None

    def report(self, folder: Path) -> Path:
        return make_envelope_report(folder)

    def archive(self, folder: Path, dest: Path) -> Path:
        return archive_envelope(folder, dest)


LEARN = Learn()
SWEEP = Sweep()
STUDY = Study()
ENVELOPE = Envelope()
