"""The one Markdown table writer and the one CSV writer of the reports.

Cells are written as given (``str`` of each); the caller formats its numbers. The CSV writer
writes floats with ``.6g`` (what every report's CSV holds) and everything else as given.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Sequence


def markdown_row(cells: Iterable[object]) -> str:
    """One Markdown table row: ``| a | b |``."""
    return "| " + " | ".join(str(c) for c in cells) + " |"


def markdown_table(header: Sequence[object], rows: Iterable[Sequence[object]],
                   rule: str = "---") -> str:
    """A Markdown table (no trailing newline): the header, the rule line (``|---|---|``, or
    ``| --- | --- |`` with ``rule=" --- "``) and one line per row."""
    lines = [markdown_row(header), "|" + f"{rule}|" * len(header)]
    lines += [markdown_row(row) for row in rows]
    return "\n".join(lines)


def csv_text(header: Sequence[object], rows: Iterable[Sequence[object]]) -> str:
    """CSV (``\\n`` line ends) of the header and the rows; floats as ``.6g``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([f"{c:.6g}" if isinstance(c, float) else c for c in row])
    return buf.getvalue()
