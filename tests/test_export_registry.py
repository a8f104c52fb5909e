"""The export format registry: a format registered from one file (``toy_export``) is exported
through ``export_dataset`` and through ``tubeaug export``, and its file holds the dataset's
demonstration rows; options are routed to the format that reads them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from export_data import make_dataset

from tubeaug.cli import main
from tubeaug.errors import ConfigError
from tubeaug.export import registry
from tubeaug.export.actions import box_of
from tubeaug.export.write import export_dataset
from tubeaug.learning.data.store import dataset_info, read_demonstrations


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("src"))


def _expected(source: Path) -> dict[str, np.ndarray]:
    demos = read_demonstrations(source)
    box = box_of(dataset_info(source).config)
    return {"image": np.concatenate([d.image for d in demos]),
            "other": np.concatenate([d.other for d in demos]),
            "reference": np.concatenate([d.reference for d in demos]),
            "action": box.normalize(np.concatenate([d.u for d in demos])).astype(np.float32),
            "state": np.concatenate([d.x_hat for d in demos]),
            "episode": np.concatenate([np.full(len(d), i) for i, d in enumerate(demos)])}


def _assert_rows(npz: Path, source: Path) -> None:
    expected = _expected(source)
    with np.load(npz) as f:
        assert sorted(f.files) == sorted(expected)
        for name, want in expected.items():
            assert f[name].dtype == want.dtype and np.array_equal(f[name], want), name


def test_builtin_formats_are_registered_in_order() -> None:
    assert registry.names()[:2] == ("lerobot", "robomimic")
    assert registry.get("robomimic").option_names == ("valid_fraction", "channels")


def test_a_format_from_one_file_exports_through_the_library_and_the_cli(
        source: Path, tmp_path: Path, capsys) -> None:
    import toy_export

    assert "toy-npz" in registry.names()
    res = export_dataset(source, tmp_path / "lib", "toy-npz")
    assert res["format"] == "toy-npz" and res["episodes"] == 2 and res["frames"] == 19
    _assert_rows(tmp_path / "lib" / toy_export.FILE_NAME, source)

    res = export_dataset(source, tmp_path / "zip", "toy-npz", compress=True)
    _assert_rows(tmp_path / "zip" / toy_export.FILE_NAME, source)
    stored = (tmp_path / "lib" / toy_export.FILE_NAME).stat().st_size
    assert (tmp_path / "zip" / toy_export.FILE_NAME).stat().st_size < stored  # compressed

    assert main(["export", str(source), "--format", "toy-npz", "--out",
                 str(tmp_path / "cli"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format"] == "toy-npz"
    assert ((tmp_path / "cli" / toy_export.FILE_NAME).read_bytes()
            == (tmp_path / "lib" / toy_export.FILE_NAME).read_bytes())
    with pytest.raises(SystemExit) as exc:
        main(["export", "--help"])
    assert exc.value.code == 0 and "toy-npz" in capsys.readouterr().out


def test_options_reach_their_format_only(source: Path, tmp_path: Path) -> None:
    import toy_export  # noqa: F401

    # another format's option is ignored (the CLI passes every flag), as before the registry
    export_dataset(source, tmp_path / "a", "toy-npz", camera="video", valid_fraction=0.5)
    with pytest.raises(ConfigError) as exc:
        export_dataset(source, tmp_path / "b", "toy-npz", compres=True)
    assert exc.value.field == "options" and "compres" in str(exc.value)
    with pytest.raises(ConfigError) as exc:
        export_dataset(source, tmp_path / "c", "toy-npz", compress="yes")
    assert exc.value.field == "compress"
    with pytest.raises(ConfigError) as exc:
        export_dataset(source, tmp_path / "d", "robomimic", valid_fraction=1.0)
    assert exc.value.field == "valid_fraction"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # refused before writing


def test_a_bad_registration_is_refused() -> None:
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class NoDefault:
        level: int

    with pytest.raises(ConfigError, match="no default"):
        registry.Exporter("x", lambda s, r, o: {}, NoDefault, "")
    with pytest.raises(ConfigError, match="format name"):
        registry.Exporter("a/b", lambda s, r, o: {}, NoDefault, "")
