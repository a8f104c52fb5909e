"""Exports that LeRobot's and robomimic's training code can use as they are: actions in
[-0.95, 0.95] by the input box U, 3-channel images with LeRobot-shaped statistics, the
reference window in ``observation.environment_state`` as a fixed-size float32 column, tube
samples flagged, robomimic's own dataset check and one epoch of robomimic BC through its
training entry point, and dataset checksums (damaged bytes refused on export and on training
reads)."""

from __future__ import annotations

import argparse
import io
import json
import re
import subprocess
import sys
import types
import warnings
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch
from export_data import make_dataset
from PIL import Image

from tubeaug.cli import main
from tubeaug.errors import ConfigError
from tubeaug.export.actions import MARGIN, box_of, read_metadata, to_command
from tubeaug.export.lerobot_select import demonstration_episodes
from tubeaug.export.write import export_dataset
from tubeaug.learning.data.dataset import PolicyDataset
from tubeaug.learning.data.records import Demonstration
from tubeaug.learning.data.store import (
    DEMO_FIELDS,
    UnverifiedDatasetWarning,
    read_demonstrations,
    read_samples,
    write_dataset,
)
from tubeaug.learning.data.synthetic import fake_demonstration, fake_samples

KEY = "observation.image"
DOCS = Path(__file__).resolve().parents[1] / "docs"
torch.set_num_threads(1)


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("src"))


@pytest.fixture(scope="module")
def lerobot_root(source: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lr") / "exports" / "new" / "lerobot"  # parents created
    export_dataset(source, out, "lerobot")
    return out


def _frames(root: Path) -> pa.Table:
    return pa.concat_tables([pq.read_table(p) for p in sorted(root.glob("data/*/*.parquet"))])


# -- LeRobot -------------------------------------------------------------------------------------
def test_lerobot_export_has_what_lerobot_policies_read(lerobot_root: Path, source: Path) -> None:
    """The checks a LeRobot policy's set-up makes, without the lerobot package: 3-channel
    images, statistics shaped like the features ((3, 1, 1) for images), observation.state and
    observation.environment_state present, every array feature a fixed-size float32 list."""
    info = json.loads((lerobot_root / "meta/info.json").read_text())
    feats = info["features"]
    assert feats[KEY]["shape"] == [16, 16, 3] and feats[KEY]["dtype"] == "image"
    window = read_demonstrations(source)[0].reference.shape[1]
    assert feats["observation.state"]["shape"] == [5]
    assert feats["observation.environment_state"]["shape"] == [window * 8]
    assert len(feats["observation.environment_state"]["names"]) == window * 8
    assert "observation.reference" not in feats
    table = _frames(lerobot_root)
    for name, ft in feats.items():
        if ft["dtype"] in ("image", "video"):
            continue
        typ = table.schema.field(name).type
        if ft["shape"] == [1]:
            assert not pa.types.is_list(typ) and not pa.types.is_fixed_size_list(typ), name
        else:  # what LeRobot's split_dataset / delete_episodes cast to float32 arrays
            assert pa.types.is_fixed_size_list(typ), (name, typ)
            assert typ.list_size == ft["shape"][0] and typ.value_type == pa.float32(), name
            values = table.column(name).combine_chunks().flatten().to_numpy()
            assert values.dtype == np.float32 and values.size == len(table) * ft["shape"][0]
    stats = json.loads((lerobot_root / "meta/stats.json").read_text())
    assert np.shape(stats[KEY]["mean"]) == (3, 1, 1) and np.shape(stats[KEY]["q50"]) == (3, 1, 1)
    for name in ("observation.state", "observation.environment_state", "action"):
        assert np.shape(stats[name]["mean"]) == tuple(feats[name]["shape"])
    for name in ("episode_index", "index", "tube.source_step", "is_tube_sample"):
        assert all(isinstance(v, int) for v in stats[name]["min"] + stats[name]["max"]), name
    episodes = pd.read_parquet(lerobot_root / "meta/episodes/chunk-000/file-000.parquet")
    for value in episodes[f"stats/{KEY}/mean"]:
        assert np.stack([np.stack(list(c)) for c in value]).shape == (3, 1, 1)
    # a policy's forward pass on one batch, normalised by the statistics as LeRobot does
    rows = table.slice(0, 8).to_pydict()
    image = torch.tensor(np.stack([np.asarray(Image.open(io.BytesIO(r["bytes"])))
                                   for r in rows[KEY]])).permute(0, 3, 1, 2).float() / 255
    mean, std = (torch.tensor(stats[KEY][k], dtype=torch.float32) for k in ("mean", "std"))
    image = (image - mean) / (std + 1e-8)
    conv = torch.nn.Conv2d(3, 4, 3)  # a ResNet stem expects 3 input channels
    state = torch.tensor(rows["observation.state"])
    env = torch.tensor(rows["observation.environment_state"])
    feat = torch.cat([conv(image).mean((2, 3)), state, env], dim=1)
    assert feat.shape == (8, 4 + 5 + window * 8) and torch.isfinite(feat).all()
    actions = table.column("action").combine_chunks().flatten().to_numpy()
    assert np.abs(actions).max() <= 1.0


def test_tube_samples_are_flagged_and_filter_out(lerobot_root: Path, source: Path) -> None:
    """The documented recipe: rows with is_tube_sample == 0 (or the episodes whose
    tubeaug/kind is "demonstration") are the time series."""
    frames = _frames(lerobot_root).to_pandas()
    demos, blocks = read_demonstrations(source), read_samples(source)
    assert int(frames["is_tube_sample"].sum()) == sum(map(len, blocks))
    series = frames[frames["is_tube_sample"] == 0]
    assert len(series) == sum(map(len, demos))
    episodes = pd.read_parquet(lerobot_root / "meta/episodes/chunk-000/file-000.parquet")
    demo_episodes = episodes.loc[episodes["tubeaug/kind"] == "demonstration", "episode_index"]
    assert sorted(series["episode_index"].unique()) == sorted(demo_episodes)
    meta = json.loads((lerobot_root / "meta/tubeaug.json").read_text())
    assert demonstration_episodes(lerobot_root) == meta["demonstration_episodes"] == \
        sorted(demo_episodes) == [0, 1]
    info = json.loads((lerobot_root / "meta/info.json").read_text())
    assert info["features"]["is_tube_sample"]["dtype"] == "int64"  # a feature: tools keep it


def test_demonstration_episodes_after_episodes_are_deleted(lerobot_root: Path,
                                                           tmp_path: Path) -> None:
    """What LeRobot's delete_episodes leaves: the feature columns of the kept frames with
    episode_index renumbered, no tubeaug metadata. Deleting episode 0 (a demonstration) leaves
    the other demonstration as episode 0 and the two tube blocks as 1 and 2."""
    frames = _frames(lerobot_root).to_pandas()
    kept = frames[frames["episode_index"] != 0].copy()
    kept["episode_index"] = kept["episode_index"].replace({1: 0, 2: 1, 3: 2})
    (tmp_path / "data/chunk-000").mkdir(parents=True)
    kept.to_parquet(tmp_path / "data/chunk-000/file-000.parquet")
    assert demonstration_episodes(tmp_path) == [0]
    kept.drop(columns="is_tube_sample").to_parquet(tmp_path / "data/chunk-000/file-000.parquet")
    with pytest.raises(ConfigError, match="is_tube_sample") as exc:
        demonstration_episodes(tmp_path)
    assert exc.value.field == str(tmp_path)
    with pytest.raises(ConfigError, match="no LeRobot data files"):
        demonstration_episodes(tmp_path / "missing")


def test_actions_map_back_to_commands(lerobot_root: Path, source: Path) -> None:
    meta = read_metadata(lerobot_root)
    assert meta["mode"] == "normalized" and meta["names"] == ["roll_cmd", "pitch_cmd",
                                                              "thrust_cmd"]
    box = box_of({})
    assert meta["lower"] == box.lower.tolist() and meta["upper"] == box.upper.tolist()
    assert meta["margin"] == MARGIN == box.margin == 0.95
    frames = _frames(lerobot_root).to_pandas()
    first = np.stack(frames["action"].iloc[:12])
    assert np.allclose(to_command(first, lerobot_root), read_demonstrations(source)[0].u,
                       atol=1e-5)
    assert np.allclose(box.normalize(np.stack([box.lower, box.upper])),
                       [[-MARGIN] * 3, [MARGIN] * 3], rtol=0, atol=1e-15)
    # to_command inverts the scaling (float64, to rounding) over all of U
    u = box.lower + np.random.default_rng(0).random((1000, 3)) * (box.upper - box.lower)
    u = np.concatenate([u, [box.lower, box.upper]])
    assert np.allclose(to_command(box.normalize(u), meta), u, rtol=0, atol=1e-12)
    # an export from before the margin records none: it was scaled onto [-1, 1]
    old = {k: v for k, v in meta.items() if k != "margin"}
    assert np.allclose(to_command(np.array([[-1.0] * 3, [1.0] * 3]), old),
                       [box.lower, box.upper], rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="margin"):
        to_command(first, {**meta, "margin": 1.5})


def test_commands_on_the_box_faces_stay_inside_tanhs_range(tmp_path: Path) -> None:
    """Commands the expert clipped to U's faces (5.7-9.3 % of the tube labels per component in
    a default run) are stored at +-MARGIN: inside (-1, 1), where atanh is finite, and still
    exactly U's bounds through to_command; robomimic's dataset check accepts them."""
    box = box_of({})
    d = fake_demonstration(6, seed=1, image_size=8)
    u = np.where(np.arange(6)[:, None] % 2 == 0, box.lower, box.upper)
    faces = write_dataset(tmp_path / "faces.h5", [Demonstration(
        **{**{k: getattr(d, k) for k in DEMO_FIELDS}, "u": u}, seed=1, domain=d.domain,
        image=d.image)])
    export_dataset(faces, tmp_path / "rm", "robomimic", valid_fraction=0.0)  # one group
    with h5py.File(tmp_path / "rm/dataset.hdf5", "r") as f:
        a = f["data/demo_0/actions"][()]
    assert np.abs(a).max() == np.float32(MARGIN) < 1.0
    assert np.isfinite(np.arctanh(a)).all()
    assert np.allclose(to_command(a, tmp_path / "rm"), u, rtol=0, atol=1e-6)
    res = _get_dataset_info(tmp_path / "rm/dataset.hdf5")
    assert res.returncode == 0 and f"action max: {np.float32(MARGIN)}" in res.stdout


def test_options_reference_in_state_one_channel_raw_actions(source: Path,
                                                            tmp_path: Path) -> None:
    export_dataset(source, tmp_path / "a", "lerobot", reference="state", channels=1,
                   actions="raw")
    info = json.loads((tmp_path / "a/meta/info.json").read_text())
    feats = info["features"]
    window = read_demonstrations(source)[0].reference.shape[1]
    assert feats["observation.state"]["shape"] == [5 + window * 8]
    assert "observation.environment_state" not in feats and feats[KEY]["shape"][2] == 1
    stats = json.loads((tmp_path / "a/meta/stats.json").read_text())
    assert np.shape(stats[KEY]["mean"]) == (1, 1, 1)
    frames = _frames(tmp_path / "a").to_pandas()
    d = read_demonstrations(source)[0]
    state = np.stack(frames["observation.state"].iloc[:len(d)])
    assert np.array_equal(state[:, 5:], d.reference.reshape(len(d), -1).astype(np.float32))
    assert np.array_equal(np.stack(frames["action"].iloc[:len(d)]), d.u.astype(np.float32))
    assert read_metadata(tmp_path / "a")["mode"] == "raw"


def test_video_uses_lerobots_pixel_format(source: Path, tmp_path: Path) -> None:
    export_dataset(source, tmp_path / "v", "lerobot", camera="video")
    info = json.loads((tmp_path / "v/meta/info.json").read_text())
    assert info["features"][KEY]["info"]["video.pix_fmt"] == "yuv420p"
    assert info["features"][KEY]["shape"][2] == 3
    stats = json.loads((tmp_path / "v/meta/stats.json").read_text())
    assert np.shape(stats[KEY]["std"]) == (3, 1, 1)
    import av

    export_dataset(source, tmp_path / "exact", "lerobot", camera="video",
                   video_pix_fmt="yuvj444p")  # full range 4:4:4, qp 0: exact
    video = tmp_path / f"exact/videos/{KEY}/chunk-000/file-000.mp4"
    with av.open(str(video)) as c:
        assert c.streams.video[0].codec_context.pix_fmt == "yuvj444p"
        got = np.stack([f.to_ndarray(format="rgb24") for f in c.decode(video=0)])
    images = np.concatenate([d.image for d in read_demonstrations(source)]
                            + [b.image for b in read_samples(source)])[:, 0]
    assert np.array_equal(got, np.repeat(images[..., None], 3, axis=-1))


def test_bad_options_are_one_clear_error(source: Path, tmp_path: Path, capsys) -> None:
    for argv in (["--channels", "2"], ["--channels", "1", "--camera", "video"]):
        code = main(["export", str(source), "--format", "lerobot", "--out",
                     str(tmp_path / "x"), *argv])
        err = capsys.readouterr().err
        assert code == 2 and "channels" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()
    out = tmp_path / "full"
    out.mkdir()
    (out / "keep").write_text("mine")
    code = main(["export", str(source), "--format", "robomimic", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "--overwrite" in err and (out / "keep").read_text() == "mine"


def test_actions_outside_the_input_box_are_refused(tmp_path: Path, capsys) -> None:
    d = fake_demonstration(6, seed=1, image_size=8)
    u = d.u.copy()
    u[2, 2] = 20.0  # thrust far above U
    bad = Demonstration(**{**{k: getattr(d, k) for k in DEMO_FIELDS}, "u": u}, seed=1,
                        domain=d.domain, image=d.image)
    path = write_dataset(tmp_path / "bad.h5", [bad])
    code = main(["export", str(path), "--format", "robomimic", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "bad.h5" in err and "outside the input box" in err
    assert "--actions raw" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    export_dataset(path, tmp_path / "raw", "robomimic", actions="raw")  # units kept: fine


# -- robomimic -----------------------------------------------------------------------------------
def _get_dataset_info(file: Path, filter_key: str | None = None) -> subprocess.CompletedProcess:
    """robomimic's own dataset report (its scripts/get_dataset_info.py, run as robomimic
    users run it); it raises unless every action lies in [-1, 1]."""
    pytest.importorskip("robomimic")
    cmd = [sys.executable, "-m", "robomimic.scripts.get_dataset_info", "--dataset", str(file)]
    if filter_key is not None:
        cmd += ["--filter_key", filter_key]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_robomimic_get_dataset_info_accepts_the_export(source: Path, tmp_path: Path) -> None:
    export_dataset(source, tmp_path / "rm", "robomimic")
    file = tmp_path / "rm/dataset.hdf5"
    for key in (None, "train", "valid", "demonstrations_train"):
        res = _get_dataset_info(file, key)
        assert res.returncode == 0, res.stderr[-2000:]
        assert "Dataset should have actions" not in res.stdout + res.stderr
    # thrust commands of several m/s^2 (inside U): accepted scaled, refused raw by robomimic
    d = fake_demonstration(6, seed=1, image_size=8)
    u = d.u + np.array([0.0, 0.0, 5.0])
    strong = write_dataset(tmp_path / "strong.h5", [Demonstration(
        **{**{k: getattr(d, k) for k in DEMO_FIELDS}, "u": u}, seed=1, domain=d.domain,
        image=d.image)])
    export_dataset(strong, tmp_path / "scaled", "robomimic")
    assert _get_dataset_info(tmp_path / "scaled/dataset.hdf5").returncode == 0
    export_dataset(strong, tmp_path / "raw", "robomimic", actions="raw")
    res = _get_dataset_info(tmp_path / "raw/dataset.hdf5")
    assert res.returncode != 0 and "Dataset should have actions in [-1., 1.]" in res.stderr


def test_single_demonstration_gets_a_time_split(tmp_path: Path) -> None:
    d = fake_demonstration(20, seed=2, image_size=8)
    path = write_dataset(tmp_path / "one.h5", [d], [(fake_samples(d, 2, seed=3), 0)])
    summary = export_dataset(path, tmp_path / "rm", "robomimic")
    with h5py.File(tmp_path / "rm/dataset.hdf5", "r") as f:
        masks = {k: [n.decode() for n in f["mask"][k][()]] for k in f["mask"]}
        assert masks["valid"] == masks["demonstrations_valid"] == ["demo_1"]
        assert masks["train"] == ["demo_0", "demo_2"] and masks["tube"] == ["demo_2"]
        assert masks["demonstrations_train"] == ["demo_0"]
        head, tail = f["data/demo_0"], f["data/demo_1"]
        assert (head.attrs["num_samples"], tail.attrs["num_samples"]) == (18, 2)
        assert tail.attrs["time_split"] == "valid" and f["data/demo_2"].attrs["is_tube_sample"]
        assert f["data/demo_2"].attrs["source_demo"] == "demo_0"
        assert np.array_equal(np.concatenate([head["states"], tail["states"]]),
                              d.x.astype(np.float32))
        # one demonstration, one end: the cut is no terminal, and its successor is the tail's
        assert not head["dones"][()].any() and tail["dones"][()].tolist() == [0, 1]
        for key in ("image", "other", "reference"):
            assert np.array_equal(head[f"next_obs/{key}"][-1], tail[f"obs/{key}"][0]), key
            assert np.array_equal(head[f"next_obs/{key}"][:-1], head[f"obs/{key}"][1:]), key
        assert json.loads(f["data"].attrs["tubeaug"])["split"] == "time"
    assert summary["split"] == "time" and summary["groups"] == 3
    assert {k: summary[f"mask/{k}"] for k in masks} == {k: len(v) for k, v in masks.items()}
    assert summary["mask/demonstrations_valid"] == 1  # (was reported as 0 demonstrations)
    rm_dataset = pytest.importorskip("robomimic.utils.dataset")
    obs_utils = pytest.importorskip("robomimic.utils.obs_utils")
    obs_utils.initialize_obs_utils_with_obs_specs(
        {"obs": {"low_dim": ["other", "reference"], "rgb": ["image"]}})
    for key, rows in (("valid", 2), ("demonstrations_train", 18)):
        ds = rm_dataset.SequenceDataset(
            hdf5_path=str(tmp_path / "rm/dataset.hdf5"), obs_keys=("image", "other"),
            dataset_keys=("actions",), load_next_obs=False, hdf5_cache_mode=None,
            filter_by_attribute=key, seq_length=3)
        assert len(ds) == rows and ds[0]["obs"]["image"].shape == (3, 8, 8, 3)


def _mask_counts(report: str) -> dict[str, int]:
    """get_dataset_info's "filter key NAME with N demos" lines."""
    return {m[1]: int(m[2]) for m in re.finditer(r"filter key (\S+) with (\d+) demos", report)}


@pytest.mark.parametrize("n_demos", [1, 2])
def test_robomimic_loaders_count_the_split(n_demos: int, tmp_path: Path, monkeypatch) -> None:
    """robomimic's own readers of the filter keys: get_demos_for_filter_key (what its training
    entry point calls for train.hdf5_filter_key / hdf5_validation_filter_key), SequenceDataset
    under each key, get_shape_metadata_from_dataset, and scripts/get_dataset_info's report.
    The dones of the demonstrations add up to one per demonstration, time split or not."""
    pytest.importorskip("robomimic")
    _torchvision_stand_in(monkeypatch)
    file_utils = pytest.importorskip("robomimic.utils.file_utils")
    rm_dataset = pytest.importorskip("robomimic.utils.dataset")
    obs_utils = pytest.importorskip("robomimic.utils.obs_utils")
    demos = [fake_demonstration(20, seed=2 + i, image_size=8) for i in range(n_demos)]
    blocks = [(fake_samples(d, 3, seed=7 + i), i) for i, d in enumerate(demos)]
    path = write_dataset(tmp_path / "d.h5", demos, blocks)
    summary = export_dataset(path, tmp_path / "rm", "robomimic")
    file = str(tmp_path / "rm/dataset.hdf5")
    # (groups, rows) per filter key: 1 demonstration of 20 steps cut 18 + 2 by time, or 2
    # demonstrations of which the second goes to valid with its block; blocks of 3 x 20 rows
    want = {1: {"train": (2, 18 + 60), "valid": (1, 2), "demonstrations": (2, 20),
                "tube": (1, 60), "demonstrations_train": (1, 18),
                "demonstrations_valid": (1, 2)},
            2: {"train": (2, 80), "valid": (2, 80), "demonstrations": (2, 40),
                "tube": (2, 120), "demonstrations_train": (1, 20),
                "demonstrations_valid": (1, 20)}}[n_demos]
    groups = {k: g for k, (g, _) in want.items()}
    obs_utils.initialize_obs_utils_with_obs_specs(
        {"obs": {"low_dim": ["other", "reference"], "rgb": ["image"]}})
    for key, count in groups.items():
        names = file_utils.get_demos_for_filter_key(file, key)
        assert len(names) == count == summary[f"mask/{key}"], key
        ds = rm_dataset.SequenceDataset(
            hdf5_path=file, obs_keys=("other",), dataset_keys=("actions", "dones"),
            load_next_obs=False, hdf5_cache_mode="low_dim", filter_by_attribute=key)
        assert ds.n_demos == count and len(ds) == want[key][1], key
        if key == "demonstrations":
            dones = np.array([ds[i]["dones"][0] for i in range(len(ds))])
            assert dones.sum() == n_demos and dones[-1] == 1
    train, valid = (set(file_utils.get_demos_for_filter_key(file, k)) for k in ("train", "valid"))
    assert not train & valid and len(train | valid) == summary["groups"]
    meta = file_utils.get_shape_metadata_from_dataset(file, all_obs_keys=["image", "other"])
    assert meta["ac_dim"] == 3 and meta["all_shapes"]["other"] == [5] and meta["use_images"]
    report = _get_dataset_info(Path(file))
    assert report.returncode == 0, report.stderr[-2000:]
    assert _mask_counts(report.stdout) == groups


def _torchvision_stand_in(monkeypatch) -> bool:
    """robomimic 0.3.0 imports torchvision at module level (transforms.Lambda/Compose, and
    torchvision.models for its ResNet backbones). torchvision's wheels need a CUDA build of
    torch, so beside a CPU torch a minimal stand-in provides what the import needs; the
    shipped config's ShallowConv backbone never calls into it. Returns True if used."""
    try:
        import torchvision  # noqa: F401
        return False
    except Exception:  # missing, or a build that does not load beside this torch
        pass

    class Lambda:
        def __init__(self, fn):
            self.fn = fn

        def __call__(self, x):
            return self.fn(x)

    class Compose:
        def __init__(self, transforms):
            self.transforms = list(transforms)

        def __call__(self, x):
            for t in self.transforms:
                x = t(x)
            return x

    tv, tr = types.ModuleType("torchvision"), types.ModuleType("torchvision.transforms")
    fn, models = (types.ModuleType("torchvision.transforms.functional"),
                  types.ModuleType("torchvision.models"))
    tr.Lambda, tr.Compose, tr.functional = Lambda, Compose, fn
    tv.transforms, tv.models = tr, models
    for name, mod in (("torchvision", tv), ("torchvision.transforms", tr),
                      ("torchvision.transforms.functional", fn), ("torchvision.models", models)):
        monkeypatch.setitem(sys.modules, name, mod)
    return True


def test_robomimic_bc_trains_one_epoch_on_the_export(source: Path, tmp_path: Path,
                                                     monkeypatch, capsys) -> None:
    """robomimic's training entry point (scripts/train.py main: config_factory, the shipped
    docs/robomimic_bc.json, algo_factory BC, SequenceDataset on mask/train and mask/valid,
    run_epoch, checkpoint) on image + low-dim observations, rollouts off."""
    pytest.importorskip("robomimic")
    pytest.importorskip("six")
    _torchvision_stand_in(monkeypatch)
    train = pytest.importorskip("robomimic.scripts.train")
    export_dataset(source, tmp_path / "exports/rm", "robomimic")
    cfg = json.loads((DOCS / "robomimic_bc.json").read_text())
    assert cfg["train"]["num_epochs"] == 1 and cfg["experiment"]["rollout"]["enabled"] is False
    cfg["train"]["data"] = str(tmp_path / "exports/rm/dataset.hdf5")
    cfg["train"]["output_dir"] = str(tmp_path / "bc")
    config = tmp_path / "bc.json"
    config.write_text(json.dumps(cfg))
    monkeypatch.setattr(torch, "set_num_threads", lambda n: None)  # keep the test's 1 thread
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        train.main(argparse.Namespace(config=str(config), algo=None, name=None, dataset=None,
                                      debug=False))
    out = capsys.readouterr().out
    assert "finished run successfully!" in out, out[-3000:]
    assert "Train Epoch 1" in out and "Validation Epoch 1" in out
    assert list((tmp_path / "bc").rglob("model_epoch_1.pth"))


# -- checksums -----------------------------------------------------------------------------------
def _damage(path: Path, array: str) -> None:
    """Flip bytes in the middle of the stored data of ``array`` (the file keeps its size and
    its metadata: only the payload changes)."""
    with h5py.File(path, "r") as f:
        chunk = f[array].id.get_chunk_info(0)
    raw = bytearray(path.read_bytes())
    mid = chunk.byte_offset + chunk.size // 2
    raw[mid:mid + 4] = bytes(b ^ 0xFF for b in raw[mid:mid + 4])
    path.write_bytes(bytes(raw))


def test_damaged_dataset_is_refused_on_export_and_training(tmp_path: Path, capsys) -> None:
    path = make_dataset(tmp_path)
    with h5py.File(path, "r") as f:
        assert all(f[f"demos/000000/{k}"].fletcher32 for k in f["demos/000000"])
    _damage(path, "demos/000001/image")
    code = main(["export", str(path), "--format", "lerobot", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "demos.h5" in err and "demos/000001/image" in err and "checksum" in err
    assert not (tmp_path / "o").exists()
    with pytest.raises(ConfigError, match="demos/000001/image.*checksum"):
        PolicyDataset(path, in_memory=True)


def test_dataset_without_checksums_reads_with_a_warning(tmp_path: Path) -> None:
    path = make_dataset(tmp_path)
    old = tmp_path / "old.h5"
    with h5py.File(path, "r") as src, h5py.File(old, "w") as dst:  # as older tubeaug wrote
        dst.attrs.update(dict(src.attrs))

        def copy(name: str, obj: h5py.HLObject) -> None:
            if isinstance(obj, h5py.Group):
                dst.require_group(name).attrs.update(dict(obj.attrs))
            else:
                dst.create_dataset(name, data=obj[()], chunks=obj.chunks, compression="lzf")

        src.visititems(copy)
    with pytest.warns(UnverifiedDatasetWarning, match="without checksums"):
        demos = read_demonstrations(old)
    assert np.array_equal(demos[0].image, read_demonstrations(path)[0].image)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_demonstrations(path)  # a checksummed file: no warning
