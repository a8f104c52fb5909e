"""The one atomic writer (files and folders) and the one JSON codec: strict JSON out (NaN and inf
as null), NaN back where the field type says float, old files with NaN tokens still readable."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tubeaug.errors import ConfigError
from tubeaug.io import atomic_dir, atomic_path, dumps, read_json, to_jsonable, write_json

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def strict_loads(text: str) -> object:
    """Python's json with the non-standard constants refused, as jq and browsers refuse them."""
    def refuse(name: str) -> object:
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


@dataclass(frozen=True)
class Inner:
    loss: float
    curve: tuple[float, ...]


@dataclass(frozen=True)
class Record:
    name: str
    value: float
    optional: float | None
    inner: Inner
    by_domain: dict[str, float] = field(default_factory=dict)


NAN_RECORD = Record(name="r", value=math.nan, optional=None,
                    inner=Inner(loss=math.inf, curve=(1.0, math.nan, -math.inf)),
                    by_domain={"noise": math.nan, "dr": 0.5})


def test_a_record_with_nan_round_trips_through_strict_json(tmp_path: Path) -> None:
    path = write_json(tmp_path / "r.json", NAN_RECORD)
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = strict_loads(text)
    assert isinstance(data, dict) and data["value"] is None and data["optional"] is None
    back = read_json(path, Record)
    assert math.isnan(back.value) and back.optional is None
    assert math.isnan(back.inner.loss)  # inf is written as null too: it reads back as NaN
    assert back.inner.curve[0] == 1.0 and all(math.isnan(v) for v in back.inner.curve[1:])
    assert math.isnan(back.by_domain["noise"]) and back.by_domain["dr"] == 0.5
    # a second round trip writes the same bytes
    assert write_json(tmp_path / "again.json", back).read_text() == text


def test_files_with_nan_tokens_stay_readable(tmp_path: Path) -> None:
    old = tmp_path / "old.json"
    old.write_text(json.dumps(to_jsonable(NAN_RECORD, strict=False)))  # as written before
    assert "NaN" in old.read_text()
    back = read_json(old, Record)
    assert math.isnan(back.value) and math.isinf(back.inner.loss)


def test_dumps_is_strict_and_one_line_without_indent() -> None:
    line = dumps({"b": [math.nan, 1], "a": {"x": math.inf}}, indent=None)
    assert "\n" not in line and line == '{"a": {"x": null}, "b": [null, 1]}'
    assert dumps({"b": 1, "a": 2}, indent=None, sort_keys=False) == '{"b": 1, "a": 2}'
    assert math.isnan(to_jsonable(math.nan, strict=False))  # values to show keep NaN


def test_every_committed_result_is_strict_json() -> None:
    files = sorted(RESULTS.rglob("*.json"))
    assert len(files) > 50, "docs/results holds the committed records"
    for path in files:
        try:
            strict_loads(path.read_text())
        except ValueError as err:
            pytest.fail(f"{path.relative_to(RESULTS)} is not strict JSON: {err}")


def test_atomic_dir_replaces_a_folder_and_leaves_nothing_beside_it(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with atomic_dir(out) as tmp:
        assert tmp.is_dir() and not any(tmp.iterdir()) and tmp.parent == tmp_path
        (tmp / "sub").mkdir()
        (tmp / "sub" / "a.txt").write_text("first")
    assert (out / "sub" / "a.txt").read_text() == "first"
    with atomic_dir(out) as tmp:
        (tmp / "b.txt").write_text("second")
    assert sorted(p.name for p in out.iterdir()) == ["b.txt"]  # the old folder is gone
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_atomic_dir_keeps_the_old_folder_when_the_block_fails(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    with pytest.raises(RuntimeError, match="half way"), atomic_dir(out) as tmp:
        (tmp / "new.txt").write_text("new")
        raise RuntimeError("half way")
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_atomic_dir_refuses_a_file(tmp_path: Path) -> None:
    target = tmp_path / "f"
    target.write_text("x")
    with pytest.raises(ConfigError) as err, atomic_dir(target):
        pass
    assert err.value.field == str(target) and target.read_text() == "x"


def test_atomic_path_keeps_the_old_file_when_the_block_fails(tmp_path: Path) -> None:
    target = tmp_path / "f.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("new, half")
        raise RuntimeError("killed")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["f.txt"]
