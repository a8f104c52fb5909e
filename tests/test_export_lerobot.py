"""Export to LeRobot v3.0: the folder against the format's documented schema, a round trip of
every column and image, the video stream's frames, and LeRobot's own LeRobotDataset (where it
can be imported)."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from export_data import CONFIG, SEEDS, make_dataset

from tubeaug.export.actions import box_of
from tubeaug.export.lerobot_select import demonstration_episodes
from tubeaug.export.write import export_dataset
from tubeaug.learning.data.store import read_demonstrations, read_samples

KEY = "observation.image"
DEFAULT_FEATURES = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64",
                    "index": "int64", "task_index": "int64"}
INFO_KEYS = {"codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks",
             "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits",
             "data_path", "video_path", "features"}
EPISODE_COLUMNS = {"episode_index", "tasks", "length", "data/chunk_index", "data/file_index",
                   "dataset_from_index", "dataset_to_index", "meta/episodes/chunk_index",
                   "meta/episodes/file_index"}
STATS = {"min", "max", "mean", "std", "count"}


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("src"))


@pytest.fixture(scope="module", params=["image", "video"])
def exported(request, source: Path, tmp_path_factory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("lr") / f"export-{request.param}"
    export_dataset(source, out, "lerobot", camera=request.param)
    return out, request.param


def _frames(root: Path) -> pd.DataFrame:
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    return pd.concat([pq.read_table(p).to_pandas() for p in files], ignore_index=True)


def _episodes(root: Path) -> pd.DataFrame:
    files = sorted((root / "meta/episodes").glob("chunk-*/file-*.parquet"))
    return pd.concat([pd.read_parquet(p) for p in files], ignore_index=True)


def _decode(path: Path) -> np.ndarray:
    import av

    with av.open(str(path)) as c:
        return np.stack([f.to_ndarray(format="gray") for f in c.decode(video=0)])


def test_folder_follows_the_v3_schema(exported: tuple[Path, str]) -> None:
    """The LeRobot v3.0 dataset format as documented (and as LeRobotDataset reads it)."""
    root, camera = exported
    info = json.loads((root / "meta/info.json").read_text())
    assert INFO_KEYS <= set(info) and info["codebase_version"] == "v3.0" and info["fps"] == 10
    feats = info["features"]
    for name, ft in feats.items():
        assert "/" not in name and {"dtype", "shape", "names"} <= set(ft)
    for name, dtype in DEFAULT_FEATURES.items():
        assert feats[name]["dtype"] == dtype and feats[name]["shape"] == [1]
    assert feats[KEY]["dtype"] == camera and feats[KEY]["names"] == ["height", "width",
                                                                      "channels"]
    assert info["splits"] == {"train": f"0:{info['total_episodes']}"}
    # data files: every non-video feature is a column; index and episode ranges are contiguous
    for p in (root / "data").rglob("*.parquet"):
        rel = p.relative_to(root).as_posix()
        c, f = map(int, re.fullmatch(r"data/chunk-(\d{3})/file-(\d{3})\.parquet", rel).groups())
        assert info["data_path"].format(chunk_index=c, file_index=f) == rel
    frames = _frames(root)
    columns = {k for k, ft in feats.items() if ft["dtype"] != "video"}
    assert set(frames.columns) == columns and len(frames) == info["total_frames"]
    assert (frames["index"].to_numpy() == np.arange(len(frames))).all()
    episodes = _episodes(root)
    assert EPISODE_COLUMNS <= set(episodes.columns) and len(episodes) == info["total_episodes"]
    tasks = pd.read_parquet(root / "meta/tasks.parquet")
    assert list(tasks["task_index"]) == list(range(info["total_tasks"]))
    for _, ep in episodes.iterrows():
        rows = frames[frames["episode_index"] == ep["episode_index"]]
        assert rows["index"].min() == ep["dataset_from_index"]
        assert rows["index"].max() + 1 == ep["dataset_to_index"] == ep["dataset_from_index"] + \
            ep["length"]
        assert (rows["frame_index"].to_numpy() == np.arange(ep["length"])).all()
        assert np.allclose(rows["timestamp"], rows["frame_index"] / info["fps"], atol=1e-4)
        assert list(ep["tasks"]) == [tasks.index[rows["task_index"].iloc[0]]]
        assert info["data_path"].format(chunk_index=ep["data/chunk_index"],
                                        file_index=ep["data/file_index"])
    # stats: one entry per numeric feature, shaped like the feature (images: per channel)
    stats = json.loads((root / "meta/stats.json").read_text())
    assert set(stats) == set(feats)
    for name, st in stats.items():
        assert STATS <= set(st) and st["count"] == [info["total_frames"]]
        shape = np.shape(st["mean"])
        if feats[name]["dtype"] in ("image", "video"):
            assert shape == (feats[name]["shape"][2], 1, 1)
            assert 0.0 <= np.min(st["min"]) <= np.max(st["max"]) <= 1.0
        else:
            assert shape == tuple(feats[name]["shape"])
    if camera == "video":
        assert info["video_path"] is not None
        assert {f"videos/{KEY}/{k}" for k in ("chunk_index", "file_index", "from_timestamp",
                                              "to_timestamp")} <= set(episodes.columns)
        assert {"video.height", "video.width", "video.codec", "video.fps"} <= set(
            feats[KEY]["info"])
    else:
        assert info["video_path"] is None and not (root / "videos").exists()
    meta = json.loads((root / "meta/tubeaug.json").read_text())
    assert meta["config"] == CONFIG and meta["seeds"] == SEEDS


def test_round_trip_equals_the_source(exported: tuple[Path, str], source: Path) -> None:
    root, camera = exported
    from PIL import Image

    demos, blocks = read_demonstrations(source), read_samples(source)
    frames, episodes = _frames(root), _episodes(root)
    assert list(episodes["tubeaug/kind"]) == ["demonstration"] * 2 + ["tube"] * 2
    f32 = np.float32

    def col(rows: pd.DataFrame, key: str) -> np.ndarray:
        return np.stack([np.stack(v) if isinstance(v[0], np.ndarray) else v
                         for v in rows[key]]).astype(f32)

    for e, ep in episodes.iterrows():
        rows = frames[frames["episode_index"] == e]
        if ep["tubeaug/kind"] == "demonstration":
            d = demos[ep["tubeaug/index"]]
            want = {"observation.state": d.other,
                    "observation.environment_state": d.reference.reshape(len(d), -1),
                    "action": box_of({}).normalize(d.u), "state.x_hat": d.x_hat, "state.x": d.x,
                    "tube.x_bar": d.x_bar, "tube.u_bar": d.u_bar}
            step, image, source_ep = np.arange(len(d)), d.image, e
            assert np.array_equal(rows["expert.timing_ms"], d.timing_ms.astype(f32))
            assert ep["tubeaug/seed"] == d.seed and ep["tubeaug/domain"] == d.domain
        else:
            b = blocks[ep["tubeaug/index"]]
            d = demos[ep["tubeaug/source_episode"]]
            want = {"observation.state": b.other,
                    "observation.environment_state": b.reference.reshape(len(b), -1),
                    "action": box_of({}).normalize(b.u), "state.x_hat": b.x_target,
                    "state.x": b.x_target,
                    "tube.x_bar": d.x_bar[b.source_step], "tube.u_bar": d.u_bar[b.source_step]}
            step, image, source_ep = b.source_step, b.image, ep["tubeaug/source_episode"]
            assert np.isnan(rows["expert.timing_ms"]).all()
        for key, ref in want.items():
            assert np.array_equal(col(rows, key), ref.astype(f32)), key
        assert np.array_equal(rows["tube.source_step"], step)
        assert (rows["is_tube_sample"] == int(ep["tubeaug/kind"] == "tube")).all()
        assert (rows["tube.source_episode"] == source_ep).all()
        if camera == "image":  # RGB PNGs, three equal channels: exactly the source pixels
            rgb = np.stack([np.asarray(Image.open(io.BytesIO(v["bytes"]))) for v in rows[KEY]])
            assert rgb.shape[-1] == 3 and (rgb == rgb[..., :1]).all()
            assert np.array_equal(rgb[..., 0], image[:, 0])
        else:  # lossless H.264 in yuv420p (limited range): within one grey level
            video = root / f"videos/{KEY}/chunk-000/file-000.mp4"
            start = round(ep[f"videos/{KEY}/from_timestamp"] * 10)
            stop = round(ep[f"videos/{KEY}/to_timestamp"] * 10)
            got = _decode(video)[start:stop]
            assert np.abs(got.astype(int) - image[:, 0]).max() <= 1


def test_video_decodes_to_the_right_number_of_frames(exported: tuple[Path, str]) -> None:
    root, camera = exported
    if camera != "video":
        pytest.skip("image storage has no video")
    import av

    episodes = _episodes(root)
    video = root / f"videos/{KEY}/chunk-000/file-000.mp4"
    with av.open(str(video)) as c:
        stream = c.streams.video[0]
        pts = [f.pts * f.time_base for f in c.decode(stream)]
    total = int(episodes["length"].sum())
    assert len(pts) == total
    assert np.allclose([float(t) for t in pts], np.arange(total) / 10, atol=1e-4)
    assert episodes[f"videos/{KEY}/to_timestamp"].iloc[-1] == pytest.approx(total / 10)


def test_lossy_video_is_smaller_and_close(source: Path, tmp_path: Path) -> None:
    export_dataset(source, tmp_path / "lossless", "lerobot", camera="video")
    export_dataset(source, tmp_path / "lossy", "lerobot", camera="video", video_crf=30)
    rel = f"videos/{KEY}/chunk-000/file-000.mp4"
    a, b = _decode(tmp_path / "lossless" / rel), _decode(tmp_path / "lossy" / rel)
    assert (tmp_path / "lossy" / rel).stat().st_size < (tmp_path / "lossless" / rel).stat().st_size
    assert a.shape == b.shape and np.abs(a.astype(int) - b).mean() < 20


def test_state_only_dataset_has_no_camera(tmp_path: Path) -> None:
    src = make_dataset(tmp_path, images=False)
    export_dataset(src, tmp_path / "out", "lerobot", camera="video")
    info = json.loads((tmp_path / "out/meta/info.json").read_text())
    assert KEY not in info["features"] and info["video_path"] is None


def test_lerobot_dataset_reads_the_export(exported: tuple[Path, str], source: Path,
                                          monkeypatch) -> None:
    """LeRobot's own loader on the local folder, with hub access switched off."""
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    root, camera = exported
    lerobot_dataset = pytest.importorskip("lerobot.datasets.lerobot_dataset")
    ds = lerobot_dataset.LeRobotDataset("tubeaug/export", root=root)
    demos, blocks = read_demonstrations(source), read_samples(source)
    assert len(ds) == sum(map(len, demos)) + sum(map(len, blocks)) and ds.fps == 10
    assert ds.num_episodes == 4
    if camera == "video":  # LeRobot decodes video with torchcodec (or an older torchvision)
        pytest.importorskip("torchcodec.decoders")
    first, last = ds[0], ds[len(ds) - 1]
    assert first["task"].endswith("expert demonstration")
    assert last["task"].endswith("tube-augmented samples")
    assert np.array_equal(first["action"].numpy(),
                          box_of({}).normalize(demos[0].u[:1])[0].astype(np.float32))
    assert np.array_equal(last["observation.environment_state"].numpy(),
                          blocks[-1].reference[-1].reshape(-1))
    image = np.round(last[KEY].numpy() * 255).astype(np.uint8)  # (C, H, W) in [0, 1]
    assert np.array_equal(image[0], blocks[-1].image[-1, 0])
    # the documented selection for sequence policies: demonstration episodes only, chunks
    chunked = lerobot_dataset.LeRobotDataset(
        "tubeaug/export", root=root, episodes=demonstration_episodes(root),
        delta_timestamps={"action": [i / 10 for i in range(4)]})
    assert len(chunked) == sum(map(len, demos)) and chunked.num_episodes == len(demos)
    assert not bool(chunked[0]["action_is_pad"].any())


def test_datasets_load_dataset_decodes_the_export(exported: tuple[Path, str], source: Path,
                                                  tmp_path: Path, monkeypatch) -> None:
    """A plain ``datasets.load_dataset("parquet", ...)`` on the data files: the features come
    from the ``huggingface`` schema metadata (LeRobot's mapping of meta/info.json through
    ``datasets``' own classes), so the camera column decodes to PIL images of the frames."""
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    datasets = pytest.importorskip("datasets")
    root, camera = exported
    feats = json.loads((root / "meta/info.json").read_text())["features"]
    want = datasets.Features({
        name: datasets.Image() if ft["dtype"] == "image"
        else datasets.Value(ft["dtype"]) if ft["shape"] == [1]
        else datasets.Sequence(datasets.Value(ft["dtype"]), length=ft["shape"][0])
        for name, ft in feats.items() if ft["dtype"] != "video"})
    files = sorted(str(p) for p in (root / "data").rglob("*.parquet"))
    stored = json.loads(pq.read_schema(files[0]).metadata[b"huggingface"])
    assert stored == json.loads(want.arrow_schema.metadata[b"huggingface"])
    ds = datasets.load_dataset("parquet", data_files=files, split="train",
                               cache_dir=str(tmp_path / "cache"))
    assert ds.features == want and len(ds) == len(_frames(root))
    demos, blocks = read_demonstrations(source), read_samples(source)
    if camera == "image":
        frames = np.concatenate([d.image for d in demos] + [b.image for b in blocks])[:, 0]
        images = ds[KEY]
        assert all(type(im).__module__.startswith("PIL.") for im in images)
        got = np.stack([np.asarray(im) for im in images])
        assert got.shape == (*frames.shape, 3)
        assert np.array_equal(got, np.repeat(frames[..., None], 3, axis=-1))
    else:
        assert KEY not in ds.features
    assert np.array_equal(np.asarray(ds["observation.state"][:len(demos[0])], np.float32),
                          demos[0].other.astype(np.float32))


def test_image_statistics_match_numpy_on_the_pixels() -> None:
    from tubeaug.export.lerobot_stats import QUANTILES, image_stats

    images = np.random.default_rng(0).integers(0, 200, (7, 1, 9, 11), dtype=np.uint8)
    st = image_stats(images)
    px = images[:, 0].reshape(-1) / 255.0
    for key, want in (("min", px.min()), ("max", px.max()), ("mean", px.mean()),
                      ("std", px.std())):
        assert st[key].shape == (1, 1, 1) and st[key].item() == pytest.approx(want)
    got = [st[f"q{round(q * 100):02d}"].item() for q in QUANTILES]
    assert np.allclose(got, np.quantile(px, QUANTILES))
