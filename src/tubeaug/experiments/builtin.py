"""The four experiment kinds tubeaug ships, as :class:`~tubeaug.experiments.kind.Experiment`\\ s:
learn (the main job), sweep (the paper's protocol), study (the reconstruction study) and
envelope (the robustness envelope). Registered in :mod:`tubeaug.experiments.registry`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from tubeaug.experiments import envelope, learn, study, sweep
from tubeaug.experiments.envelope import EnvelopeConfig
from tubeaug.experiments.envelope_report import archive_envelope, make_envelope_report
from tubeaug.experiments.kind import Experiment
from tubeaug.experiments.learn import LearnConfig, archive_learn, make_learn_report
from tubeaug.experiments.report import archive_records, make_report
from tubeaug.experiments.study import StudyConfig
from tubeaug.experiments.study_report import archive_study, make_study_report
from tubeaug.experiments.sweep_config import SweepConfig


class _Shipped(Experiment[Any]):
    """A shipped kind: its class attributes given in its class statement (its presets are
    ``<name>_<preset>.yaml``), its run, report and archive functions of its modules.

    Args:
        run: ``run(cfg, progress)``, what ``--json`` prints or None; a lambda that looks the run
            up in its module when called (so that a test may replace one).
        report: ``report(folder)``, the report's path.
        archive: ``archive(folder, dest)``, the archived report's path.
    """

    def __init_subclass__(cls, *, name: str, config_type: type[Any], default_preset: str = "quick",
                          cli_shortcuts: bool = False, report_after_run: bool = False) -> None:
        super().__init_subclass__()
        cls.name = cls.preset_prefix = name
        cls.config_type = config_type
        cls.default_preset = default_preset
        cls.cli_shortcuts = cli_shortcuts
        cls.report_after_run = report_after_run

    def __init__(self, run: Callable[[Any, bool], Any], report: Callable[[Path], Path],
                 archive: Callable[[Path, Path], Path]) -> None:
        self._run, self._report, self._archive = run, report, archive

    def run(self, cfg: Any, progress: bool) -> Any:
        return self._run(cfg, progress)

    def report(self, folder: Path) -> Path:
        return self._report(folder)

    def archive(self, folder: Path, dest: Path) -> Path:
        return self._archive(folder, dest)


class Learn(_Shipped, name="learn", config_type=LearnConfig, cli_shortcuts=True):
    """The main job (``results.json``, ``report.md``); ``--json`` prints its result."""


class Sweep(_Shipped, name="sweep", config_type=SweepConfig, cli_shortcuts=True):
    """The paper's protocol over methods and seeds (``sweep.json``, ``report/``)."""


class Study(_Shipped, name="study", config_type=StudyConfig, default_preset="reconstruction",
            report_after_run=True):
    """The reconstruction study (``study.json``, ``table.md``, ``report.md``)."""


class Envelope(_Shipped, name="envelope", config_type=EnvelopeConfig, default_preset="standard",
               report_after_run=True):
    """The robustness envelope (``envelope.json``, ``table.md``, ``report.md``)."""


def _returns_none(run: Callable[[Any], object]) -> Callable[[Any, bool], None]:
    """``run(cfg)`` as ``(cfg, progress) -> None``: its progress lines are its output, with or
    without ``--json``."""
    def call(cfg: Any, progress: bool) -> None:
        run(cfg)
    return call


# the runs are looked up in their modules when called (so that a test may replace one)
LEARN = Learn(lambda cfg, progress: learn.run_learn(cfg, progress=progress), make_learn_report,
              archive_learn)
SWEEP = Sweep(_returns_none(lambda cfg: sweep.run_sweep(cfg)), make_report, archive_records)
STUDY = Study(_returns_none(lambda cfg: study.run_study(cfg)), make_study_report, archive_study)
ENVELOPE = Envelope(_returns_none(lambda cfg: envelope.run_envelope(cfg)), make_envelope_report,
                    archive_envelope)
