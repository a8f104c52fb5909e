"""The one Markdown table and CSV writer (:mod:`tubeaug.tables`) against hand-written tables."""

from __future__ import annotations

from tubeaug.tables import csv_text, markdown_row, markdown_table


def test_markdown_table_is_the_header_the_rule_and_one_line_per_row() -> None:
    assert markdown_table(["a", "b"], [[1, "x"], [2.5, None]]) == (
        "| a | b |\n|---|---|\n| 1 | x |\n| 2.5 | None |")
    assert markdown_table(["q", "v"], [], rule=" --- ") == "| q | v |\n| --- | --- |"
    assert markdown_row([]) == "|  |"


def test_csv_writes_floats_as_6g_and_the_rest_as_given() -> None:
    assert csv_text(["x", "name"], [[1 / 3, "a,b"], [2, "c"]]) == (
        'x,name\n0.333333,"a,b"\n2,c\n')
