"""Export to robomimic (schema check and robomimic's own SequenceDataset), the CLI command, and
the exporter's handling of bad input and of failed writes."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from export_data import CONFIG, SEEDS, make_dataset

from tubeaug.cli import main
from tubeaug.errors import ConfigError
from tubeaug.export.actions import box_of, to_command
from tubeaug.export.write import export_dataset
from tubeaug.learning.data.store import read_demonstrations, read_samples


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("src"))


@pytest.fixture(scope="module")
def robomimic_file(source: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rm") / "export"
    export_dataset(source, out, "robomimic")
    return out / "dataset.hdf5"


def _names(ds: h5py.Dataset) -> list[str]:
    return [n.decode() for n in ds[()]]


def test_robomimic_layout_follows_the_documented_schema(robomimic_file: Path) -> None:
    """robomimic's dataset documentation: data/demo_i/{obs, next_obs, actions, rewards, dones,
    states}, attrs num_samples; data.attrs total and env_args (JSON with env_name, type,
    env_kwargs); mask/<key> arrays of demo names."""
    with h5py.File(robomimic_file, "r") as f:
        data = f["data"]
        names = sorted(data, key=lambda k: int(k[5:]))
        assert names == [f"demo_{i}" for i in range(4)]
        total = 0
        for name in names:
            g = data[name]
            n = int(g.attrs["num_samples"])
            total += n
            assert set(g["obs"]) == set(g["next_obs"]) == {"image", "other", "reference"}
            for key in ("actions", "rewards", "dones", "states"):
                assert g[key].shape[0] == n
            for key in g["obs"]:
                assert g["obs"][key].shape[0] == g["next_obs"][key].shape[0] == n
            assert g["obs/image"].dtype == np.uint8 and g["obs/image"].shape[1:] == (16, 16, 3)
            assert g["dones"][-1] == 1
        assert int(data.attrs["total"]) == total
        env = json.loads(data.attrs["env_args"])
        assert set(env) == {"env_name", "type", "env_kwargs"} and env["type"] == 2
        meta = json.loads(data.attrs["tubeaug"])
        assert meta["config"] == CONFIG and meta["seeds"] == SEEDS
        masks = {k: _names(f["mask"][k]) for k in f["mask"]}
        assert masks["demonstrations"] == ["demo_0", "demo_1"]
        assert masks["tube"] == ["demo_2", "demo_3"]
        assert sorted(masks["train"] + masks["valid"]) == sorted(names)
        # the validation demonstration takes the samples drawn around it along
        assert masks["valid"] == ["demo_1", "demo_3"]
        assert masks["demonstrations_valid"] == ["demo_1"]
        assert masks["demonstrations_train"] == ["demo_0"]
        assert set(masks) == {"train", "valid", "demonstrations", "tube",
                              "demonstrations_train", "demonstrations_valid"}
        assert all(f["mask"][k].dtype.kind == "S" for k in masks)  # bytes, as robomimic's


def _grey3(image: np.ndarray) -> np.ndarray:
    """(n, 1, H, W) -> robomimic's (n, H, W, 3), the grey channel replicated."""
    return np.repeat(np.moveaxis(image, 1, -1), 3, axis=-1)


def _scaled(u: np.ndarray) -> np.ndarray:
    return box_of({}).normalize(u).astype(np.float32)


def test_robomimic_round_trip_equals_the_source(source: Path, robomimic_file: Path) -> None:
    demos, blocks = read_demonstrations(source), read_samples(source)
    f32 = np.float32
    with h5py.File(robomimic_file, "r") as f:
        for i, d in enumerate(demos):
            g = f[f"data/demo_{i}"]
            assert g.attrs["kind"] == "demonstration" and g.attrs["seed"] == d.seed
            assert g.attrs["domain"] == d.domain
            assert np.array_equal(g["obs/image"][()], _grey3(d.image))
            assert np.array_equal(g["next_obs/image"][:-1], g["obs/image"][1:])
            assert np.array_equal(g["actions"][()], _scaled(d.u))
            assert np.allclose(to_command(g["actions"][()], robomimic_file), d.u, atol=1e-5)
            for key, ref in (("obs/other", d.other), ("obs/reference", d.reference),
                             ("states", d.x), ("x_hat", d.x_hat),
                             ("x_bar", d.x_bar), ("u_bar", d.u_bar),
                             ("timing_ms", d.timing_ms)):
                assert np.array_equal(g[key][()], ref.astype(f32)), key
            assert np.array_equal(g["source_step"][()], np.arange(len(d)))
        for j, b in enumerate(blocks):
            g = f[f"data/demo_{len(demos) + j}"]
            d = demos[j]  # block j was drawn around demonstration j
            assert g.attrs["kind"] == "tube" and g.attrs["source_demo"] == f"demo_{j}"
            assert np.array_equal(g["obs/image"][()], _grey3(b.image))
            assert g["next_obs/image"].id == g["obs/image"].id  # linked, not copied
            assert np.array_equal(g["actions"][()], _scaled(b.u))
            for key, ref in (("obs/other", b.other), ("obs/reference", b.reference),
                             ("states", b.x_target), ("x_hat", b.x_target),
                             ("x_bar", d.x_bar[b.source_step]),
                             ("u_bar", d.u_bar[b.source_step])):
                assert np.array_equal(g[key][()], ref.astype(f32)), key
            assert np.array_equal(g["source_step"][()], b.source_step)
            assert np.isnan(g["timing_ms"][()]).all() and (g["dones"][()] == 1).all()


def test_robomimic_sequence_dataset_reads_the_export(source: Path,
                                                    robomimic_file: Path) -> None:
    """robomimic's own training dataset class, with its default HDF5 options (SWMR)."""
    rm_dataset = pytest.importorskip("robomimic.utils.dataset")
    obs_utils = pytest.importorskip("robomimic.utils.obs_utils")
    obs_utils.initialize_obs_utils_with_obs_specs(
        {"obs": {"low_dim": ["other", "reference"], "rgb": ["image"]}})
    demos, blocks = read_demonstrations(source), read_samples(source)
    keys = ("image", "other", "reference")
    ds = rm_dataset.SequenceDataset(
        hdf5_path=str(robomimic_file), obs_keys=keys,
        dataset_keys=("actions", "rewards", "dones", "states"), load_next_obs=True,
        hdf5_cache_mode=None)
    assert len(ds) == sum(map(len, demos)) + sum(map(len, blocks))
    rows = [ds[i] for i in range(len(ds))]
    images = np.concatenate([d.image for d in demos] + [b.image for b in blocks])
    actions = np.concatenate([d.u for d in demos] + [b.u for b in blocks])
    assert np.array_equal(np.stack([r["obs"]["image"][0] for r in rows]), _grey3(images))
    assert np.array_equal(np.stack([r["actions"][0] for r in rows]), _scaled(actions))
    tube = rm_dataset.SequenceDataset(
        hdf5_path=str(robomimic_file), obs_keys=keys, dataset_keys=("actions",),
        load_next_obs=False, hdf5_cache_mode="all", filter_by_attribute="tube")
    assert len(tube) == sum(map(len, blocks))
    assert np.array_equal(tube[0]["actions"][0], _scaled(blocks[0].u[:1])[0])


def test_cli_export_and_help(source: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "lr"
    assert main(["export", str(source), "--format", "lerobot", "--out", str(out),
                 "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["format"] == "lerobot" and res["episodes"] == 4 and res["frames"] == 19 + 50
    assert (out / "meta/info.json").is_file()
    with pytest.raises(SystemExit) as exc:
        main(["export", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "lerobot" in text and "robomimic" in text


@pytest.mark.parametrize("fmt", ["lerobot", "robomimic"])
def test_refuses_a_non_empty_folder_unless_overwrite(source: Path, tmp_path: Path,
                                                     fmt: str) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not empty") as exc:
        export_dataset(source, out, fmt)
    assert str(out) in str(exc.value) and (out / "keep.txt").read_text() == "mine"
    export_dataset(source, out, fmt, overwrite=True)
    assert not (out / "keep.txt").exists() and any(out.iterdir())
    empty = tmp_path / "empty"
    empty.mkdir()
    export_dataset(source, empty, fmt)  # an empty folder is fine
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_failed_write_leaves_nothing_behind(source: Path, tmp_path: Path,
                                              monkeypatch) -> None:
    from tubeaug.export import robomimic

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(robomimic, "write", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        export_dataset(source, tmp_path / "out", "robomimic")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("make, field", [
    (lambda p: p / "missing.h5", "missing.h5"),
    (lambda p: (p / "junk.h5").write_bytes(b"not hdf5 at all") and p / "junk.h5", "junk.h5"),
    (lambda p: (p / "trunc.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 64)
     and p / "trunc.h5", "trunc.h5"),
])
def test_bad_dataset_is_one_config_error_naming_it(tmp_path: Path, make, field,
                                                   capsys) -> None:
    path = make(tmp_path)
    with pytest.raises(ConfigError) as exc:
        export_dataset(path, tmp_path / "out", "lerobot")
    assert field in exc.value.field
    assert not (tmp_path / "out").exists()
    code = main(["export", str(path), "--format", "robomimic", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and field in err and len(err.strip().splitlines()) == 1


def test_unknown_format_is_refused(source: Path, tmp_path: Path, capsys) -> None:
    with pytest.raises(ConfigError, match="unknown export format 'hdf9'") as exc:
        export_dataset(source, tmp_path / "out", "hdf9")
    assert exc.value.field == "format"
    with pytest.raises(SystemExit) as sysexit:
        main(["export", str(source), "--format", "hdf9", "--out", str(tmp_path / "o")])
    assert sysexit.value.code != 0
    assert not any(tmp_path.iterdir())


def test_env_id_matches_the_registered_environment() -> None:
    from tubeaug.envs.gym_env import ENV_ID
    from tubeaug.export.robomimic import ENV_ID as EXPORTED

    assert EXPORTED == ENV_ID
