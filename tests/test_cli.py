"""Smoke runs of every CLI command, and its handling of bad input (one line, exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tubeaug.cli import main


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_expert_json_and_plot(capsys, tmp_path: Path) -> None:
    code, out, _ = _run(capsys, "expert", "--domain", "noise+wind", "--episodes", "2", "--json",
                        "--out", str(tmp_path))
    assert code == 0
    res = json.loads(out)
    stats = res["stats"]
    for key in ("success_rate", "pos_mse", "vel_mse", "fallbacks", "stage_cost", "outcomes"):
        assert key in stats
    assert set(stats["ms_per_action"]) == {"mean", "std", "min", "max", "median"}
    assert stats["success_rate"] == 1.0 and stats["episodes"] == 2
    assert res["domain"] == "noise+wind" and stats["outcomes"] == {"success": 2}
    assert Image.open(res["plot"]).size[0] > 500


@pytest.mark.parametrize("argv, field", [
    (("expert", "--episodes", "0"), "episodes"),
    (("expert", "--seed", "-3"), "seed"),
    (("learn", "--preset", "huge"), "preset"),
    (("learn", "--methods", "magic+bc"), "method"),
    (("learn", "--run.train.epochs", "0"), "train.epochs"),
    (("render", "--world", "/no/such/room.obj", "--out", "x.png"), "room.obj"),
])
def test_bad_input_is_one_line_naming_the_field(capsys, argv, field) -> None:
    code, out, err = _run(capsys, *argv)
    assert code == 2
    assert "Traceback" not in err and field in err
    assert len(err.strip().splitlines()) == 1


def test_unknown_domain_is_refused(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["expert", "--domain", "hurricane"])
    assert exc.value.code != 0


def test_render_single_view_and_contact_sheet(capsys, tmp_path: Path) -> None:
    one = tmp_path / "view.png"
    code, _, _ = _run(capsys, "render", "--out", str(one), "--state", "1", "0.5", "1.5", "0", "0",
                      "0", "0.1", "0")
    assert code == 0
    img = np.asarray(Image.open(one))
    assert img.shape == (64, 64) and img.std() > 5  # a textured floor, not a blank image
    sheet = tmp_path / "sheet.png"
    code, _, _ = _run(capsys, "render", "--along-reference", "--views", "6", "--out", str(sheet))
    assert code == 0 and Image.open(sheet).size[0] > 3 * 64


def test_every_json_output_is_one_line_of_strict_json(capsys, monkeypatch) -> None:
    import dataclasses
    import math

    import tubeaug.experiments.learn as learn_job
    from tubeaug import cli

    @dataclasses.dataclass(frozen=True)
    class Result:
        success: dict[str, float]
        val_loss: float

    def fake_learn(cfg: object, progress: bool = True) -> Result:
        assert not progress  # --json keeps stdout for the JSON alone
        return Result(success={"noise": 1.0, "dr": math.nan}, val_loss=math.inf)

    monkeypatch.setattr(learn_job, "run_learn", fake_learn)
    code, out, _ = _run(capsys, "learn", "--preset", "quick", "--json")
    cli._emit({"rate": math.nan, "nested": {"n": 3}}, True, "bench")  # every other --json
    bench, _ = capsys.readouterr()

    def refuse(name: str) -> object:
        raise ValueError(name)
    for text in (out, bench):
        assert text.endswith("\n") and text.count("\n") == 1, text
        json.loads(text, parse_constant=refuse)
    assert code == 0 and json.loads(out) == {"success": {"dr": None, "noise": 1.0},
                                             "val_loss": None}
    assert json.loads(bench) == {"nested": {"n": 3}, "rate": None}
