"""The committed results are regenerated, table for table, from their own records:
``tubeaug report docs/results/<name>`` needs nothing but the records committed beside it."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tubeaug.experiments.report import archive_records, make_report
from tubeaug.experiments.study_report import make_study_report
from tubeaug.io import dumps
from tubeaug.reconstruction.pipeline import read_path
from tubeaug.reconstruction.report import ReconstructionReport, markdown

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
COMPARED = ("table_1.csv", "table_1.md", "table_2.csv", "table_2.md", "table_3.csv",
            "table_3.md", "curves.csv", "curves.md", "report.md")


@pytest.mark.parametrize("name", ["quick", "standard", "fp32-check"])
def test_committed_sweep_tables_regenerate_from_the_committed_records(name: str,
                                                                       tmp_path: Path) -> None:
    committed = RESULTS / name
    assert (committed / "sweep.json").is_file(), f"{committed} has no records"
    copy = tmp_path / name
    shutil.copytree(committed, copy, ignore=shutil.ignore_patterns("report"))
    make_report(copy, figures=False)  # the tables and report.md; the figures are drawn from them
    for file in COMPARED:
        assert (copy / "report" / file).read_text() == (committed / "report" / file).read_text(), \
            f"{name}/report/{file} differs from what its records give"



STUDIES = sorted(p.parent for p in RESULTS.rglob("study.json"))


def test_the_reconstruction_study_is_committed() -> None:
    assert RESULTS / "reconstruction" in STUDIES


@pytest.mark.parametrize("committed", STUDIES, ids=lambda p: str(p.relative_to(RESULTS)))
def test_committed_study_table_regenerates_from_the_committed_records(committed: Path,
                                                                      tmp_path: Path) -> None:
    copy = tmp_path / "study"
    shutil.copytree(committed, copy,
                    ignore=shutil.ignore_patterns("table.*", "report.md", "figure*"))
    make_study_report(copy)
    for file in ("table.csv", "table.md", "report.md"):
        assert (copy / file).read_text() == (committed / file).read_text(), file


@pytest.mark.parametrize("report", sorted(RESULTS.rglob("reconstructions/*/report.json")),
                         ids=lambda p: str(p.parent.relative_to(RESULTS)))
def test_committed_reconstruction_reports_read_as_typed_records_byte_for_byte(
        report: Path) -> None:
    rec = ReconstructionReport.read(report)
    path = read_path(report.parent)  # a fallback's path (path.json), tabled in report.md
    assert rec.sfm.points > 0 and rec.surface.triangles == rec.triangles
    assert rec.stereo.pairs > 0 or (path is not None and path.path == "priors")
    assert rec.tube_views is not None and rec.tube_views.views > 0
    assert dumps(rec) + "\n" == report.read_text()  # nothing lost, nothing added
    assert markdown(rec, path) == (report.parent / "report.md").read_text()


def test_archiving_an_archive_copies_exactly_its_records(tmp_path: Path) -> None:
    committed = RESULTS / "quick"
    archive_records(committed, tmp_path / "again")
    def records(root: Path) -> set[Path]:
        return {p.relative_to(root) for p in root.rglob("*")
                if p.is_file() and "report" not in p.parts and p.name != "discussion.md"}
    assert records(tmp_path / "again") == records(committed)
    for rel in records(committed):
        assert (tmp_path / "again" / rel).read_bytes() == (committed / rel).read_bytes(), rel


ENVELOPES = sorted(p.parent for p in RESULTS.rglob("envelope.json"))


@pytest.mark.parametrize("committed", ENVELOPES, ids=lambda p: str(p.relative_to(RESULTS)))
def test_committed_envelope_regenerates_from_the_committed_records(committed: Path,
                                                                   tmp_path: Path) -> None:
    from tubeaug.experiments.envelope_report import make_envelope_report

    copy = tmp_path / "envelope"
    shutil.copytree(committed, copy, ignore=shutil.ignore_patterns(
        "table.*", "report.md", "envelope_*"))
    make_envelope_report(copy)
    for file in ("table.csv", "table.md", "report.md"):
        assert (copy / file).read_text() == (committed / file).read_text(), file
