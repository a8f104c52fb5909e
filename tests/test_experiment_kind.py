"""One experiment shape: the registry the CLI dispatches from, the manifest a run folder carries,
``tubeaug report DIR`` reading the kind from it (or, for folders from before it, from their
marker files), and a new kind added as one file plus one registration (``toy_experiment``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import toy_experiment

from tubeaug.cli import main
from tubeaug.errors import ConfigError
from tubeaug.experiments.registry import experiment, kind_of, registrations
from tubeaug.runner.manifest import MANIFEST_FILE, Manifest, claim_folder, read_manifest

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
BUILTIN = ("learn", "sweep", "study", "envelope")


def test_a_new_kind_runs_through_the_cli_and_its_report_regenerates(tmp_path: Path,
                                                                     capsys) -> None:
    out = tmp_path / "toy"
    cfg = tmp_path / "toy.yaml"
    cfg.write_text(f"value: 3\nout: {out}\n")
    assert main(["toy", "--config", str(cfg), "--value", "4"]) == 0
    assert f"wrote {out / 'report.md'}" in capsys.readouterr().out
    assert read_manifest(out) == Manifest("toy")
    assert json.loads((out / MANIFEST_FILE).read_text()) == {
        "format": "tubeaug-run", "kind": "toy", "version": 1}
    assert json.loads((out / "record.json").read_text()) == {"square": 16, "value": 4}
    first = (out / "report.md").read_text()
    assert "4 squared is 16" in first
    (out / "report.md").unlink()
    assert main(["report", str(out), "--archive", str(tmp_path / "archive")]) == 0
    assert (out / "report.md").read_text() == first
    # the archive carries the manifest, so `tubeaug report ARCHIVE` knows its kind
    (tmp_path / "archive" / "report.md").unlink()
    assert main(["report", str(tmp_path / "archive")]) == 0
    assert (tmp_path / "archive" / "report.md").read_text() == first
    assert experiment("toy") is toy_experiment.TOY


def test_help_lists_every_kind_with_its_summary(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for entry in registrations():
        assert f"{entry.name} {' '.join(entry.summary.split())}" in text
    assert {e.name for e in registrations()} >= set(BUILTIN)


@pytest.mark.parametrize("name", BUILTIN)
def test_each_builtin_kind_loads_as_the_experiment_of_its_name(name: str) -> None:
    kind = experiment(name)
    assert kind.name == name and kind.preset_prefix == name


def test_a_folder_of_another_kind_is_refused_and_the_manifest_kept(tmp_path: Path) -> None:
    claim_folder(tmp_path, "study")
    before = (tmp_path / MANIFEST_FILE).read_bytes()
    claim_folder(tmp_path, "study")  # the same kind again: unchanged
    with pytest.raises(ConfigError, match="holds a study run"):
        claim_folder(tmp_path, "sweep")
    assert (tmp_path / MANIFEST_FILE).read_bytes() == before
    assert kind_of(tmp_path) == "study"


def test_a_manifest_of_another_version_is_refused_naming_it(tmp_path: Path) -> None:
    (tmp_path / MANIFEST_FILE).write_text('{"format": "tubeaug-run", "kind": "sweep", '
                                          '"version": 9}\n')
    with pytest.raises(ConfigError) as err:
        kind_of(tmp_path)
    assert "version 9" in str(err.value)


def test_a_folder_without_records_is_refused_naming_what_was_looked_for(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="tubeaug.json.*sweep.json"):
        kind_of(tmp_path)
    assert main(["report", str(tmp_path)]) == 2  # one line on stderr, no traceback


@pytest.mark.parametrize("folder", sorted(p.parent for marker in ("sweep.json", "study.json",
                                                                  "envelope.json", "results.json")
                                          for p in RESULTS.glob(f"*/{marker}")),
                         ids=lambda p: p.name)
def test_committed_folders_are_told_by_their_manifest_or_their_marker(folder: Path) -> None:
    # folders archived before the manifest carry only the marker; later ones both, agreeing
    marker = {"sweep.json": "sweep", "study.json": "study", "envelope.json": "envelope",
              "results.json": "learn"}
    kind = next(k for f, k in marker.items() if (folder / f).is_file())
    assert kind_of(folder) == kind
    if (folder / MANIFEST_FILE).exists():
        assert json.loads((folder / MANIFEST_FILE).read_text())["kind"] == kind


def test_the_committed_main_job_report_regenerates_from_its_records(tmp_path: Path) -> None:
    committed = RESULTS / "learn-quick"
    copy = tmp_path / "learn"
    shutil.copytree(committed, copy, ignore=shutil.ignore_patterns("report.md", "*.mp4"))
    assert main(["report", str(copy), "--archive", str(tmp_path / "archive")]) == 0
    assert (copy / "report.md").read_text() == (committed / "report.md").read_text()
    assert ((tmp_path / "archive" / "report.md").read_text()
            == (committed / "report.md").read_text())
    assert not list((tmp_path / "archive").glob("*.pt"))
