"""Write a tubeaug dataset as a LeRobot dataset (format v3.0).

Layout (paths as the format defines them; ``{key}`` is the camera key)::

    meta/info.json                            codebase_version "v3.0", fps, features, totals,
                                              data_path, video_path, splits
    meta/stats.json                           per-feature min, max, mean, std, count, q01..q99
    meta/tasks.parquet                        one row per task string, column task_index
    meta/episodes/chunk-000/file-000.parquet  one row per episode: index, tasks, length,
                                              dataset_from_index/to_index, data/chunk_index,
                                              data/file_index[, videos/{key}/...],
                                              stats/<feature>/<stat>, tubeaug/<field>
    meta/tubeaug.json                         provenance: source file, config, seeds, versions
    data/chunk-000/file-000.parquet ...       one row per frame
    videos/{key}/chunk-000/file-000.mp4 ...   only with camera="video"

Every demonstration is an episode (task "... expert demonstration"); every block of
tube-augmented samples is one episode too (task "... tube-augmented samples"), its frames the
block's samples in stored order. Those frames are independent samples, not a time series: their
``timestamp`` is ``frame_index / fps`` only because the format requires it, so do not query
neighbouring frames (``delta_timestamps``) in tube episodes. ``tube.source_step`` and
``tube.source_episode`` say which demonstration step each sample was drawn around.

Camera: ``camera="image"`` (default) stores each frame as a PNG inside the parquet rows
(lossless, exact round trip, no video decoder needed); ``camera="video"`` encodes the frames of
all episodes into one H.264 MP4 stream (a new file once one passes 200 MB); ``video_crf=0``:
lossless full-range 4:4:4, exact; ``> 0``: lossy 4:2:0 (crf 30: 7x smaller than lossless on
rendered views, errors of tens of grey levels). Measurements in ``docs/data.md``.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.export.common import (
    ACTION_NAMES,
    FPS,
    OTHER_NAMES,
    STATE_NAMES,
    TASKS,
    Episode,
    Source,
)

CODEBASE_VERSION = "v3.0"
CAMERA_KEY = "observation.image"
CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILE_MB = 100  # a data file is closed once it reaches this size (at an episode boundary)
VIDEO_FILE_MB = 200
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
CAMERAS = ("image", "video")

# exported column -> (source column, names); float32 everywhere (what policies consume)
FLOAT_FEATURES: dict[str, tuple[str, Any]] = {
    "observation.state": ("other", list(OTHER_NAMES)),
    "observation.reference": ("reference", ["window_step", "state"]),
    "action": ("action", list(ACTION_NAMES)),
    "state.x_hat": ("x_hat", list(STATE_NAMES)),
    "state.x": ("x", list(STATE_NAMES)),
    "tube.x_bar": ("x_bar", list(STATE_NAMES)),
    "tube.u_bar": ("u_bar", list(ACTION_NAMES)),
    "expert.timing_ms": ("timing_ms", None),
}
INT_FEATURES = ("tube.source_step", "tube.source_episode")
INDEX_FEATURES = ("frame_index", "episode_index", "index", "task_index")


def _imports() -> tuple[Any, Any, Any]:
    try:
        import pandas as pd
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ConfigError("format", "the LeRobot export needs pyarrow and pandas: "
                                    "pip install 'tubeaug[export]'") from exc
    return pa, pq, pd


def _chunk_file(i: int) -> tuple[int, int]:
    return i // CHUNKS_SIZE, i % CHUNKS_SIZE


def _data_rel(i: int) -> str:
    c, f = _chunk_file(i)
    return f"data/chunk-{c:03d}/file-{f:03d}.parquet"


def _video_rel(i: int, key: str = CAMERA_KEY) -> str:
    c, f = _chunk_file(i)
    return f"videos/{key}/chunk-{c:03d}/file-{f:03d}.mp4"


def features(source: Source, camera: str) -> dict[str, dict[str, Any]]:
    """The ``features`` entry of meta/info.json."""
    out: dict[str, dict[str, Any]] = {}
    shape = source.image_shape
    if shape is not None:
        _, h, w = shape
        out[CAMERA_KEY] = {"dtype": camera, "shape": [h, w, 1 if camera == "image" else 3],
                           "names": ["height", "width", "channels"]}
    window = source.window
    for key, (_, names) in FLOAT_FEATURES.items():
        dims = {"observation.reference": [window, 8], "expert.timing_ms": [1]}.get(
            key, [len(names)] if names else [1])
        out[key] = {"dtype": "float32", "shape": dims, "names": names}
    for key in INT_FEATURES:
        out[key] = {"dtype": "int64", "shape": [1], "names": None}
    out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for key in INDEX_FEATURES:
        out[key] = {"dtype": "int64", "shape": [1], "names": None}
    return out


def _frame_columns(ep: Episode, ep_index: int, start: int, task_index: int,
                   source_episode: int) -> dict[str, np.ndarray]:
    n = len(ep)
    cols: dict[str, np.ndarray] = {key: np.asarray(ep.columns[src], dtype=np.float32)
                                   for key, (src, _) in FLOAT_FEATURES.items()}
    cols["tube.source_step"] = np.asarray(ep.columns["source_step"], dtype=np.int64)
    cols["tube.source_episode"] = np.full(n, source_episode, dtype=np.int64)
    cols["frame_index"] = np.arange(n, dtype=np.int64)
    cols["timestamp"] = (cols["frame_index"] / FPS).astype(np.float32)
    cols["episode_index"] = np.full(n, ep_index, dtype=np.int64)
    cols["index"] = np.arange(start, start + n, dtype=np.int64)
    cols["task_index"] = np.full(n, task_index, dtype=np.int64)
    return cols


def _quantile_keys() -> list[str]:
    return [f"q{int(round(q * 100)):02d}" for q in QUANTILES]


def _stats(arr: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's per-feature statistics over frames: min, max, mean, std, count, q01..q99."""
    a = arr.astype(np.float64)
    if a.ndim == 1:
        a = a[:, None]
    rows = np.isfinite(a).all(axis=tuple(range(1, a.ndim)))
    finite = int(rows.sum())
    a = a[rows] if finite else np.zeros((1, *a.shape[1:]))  # NaN rows (tube timing) left out
    out = {"min": a.min(axis=0), "max": a.max(axis=0), "mean": a.mean(axis=0),
           "std": a.std(axis=0)}
    for key, v in zip(_quantile_keys(), np.quantile(a, QUANTILES, axis=0), strict=True):
        out[key] = v
    out["count"] = np.array([arr.shape[0]])
    out["_finite"] = np.array([finite])  # weight when merging; not written
    return out


def _image_stats(images: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel statistics of uint8 images (n, C, H, W), scaled to [0, 1], shaped (C, 1, 1)
    as LeRobot stores them; exact, from each channel's 256-bin histogram."""
    values = np.arange(256) / 255.0
    per: dict[str, list[float]] = {k: [] for k in ("min", "max", "mean", "std",
                                                   *_quantile_keys())}
    for c in range(images.shape[1]):
        hist = np.bincount(images[:, c].reshape(-1), minlength=256).astype(np.float64)
        total = hist.sum()
        mean = float(hist @ values / total)
        present = np.flatnonzero(hist)
        per["min"].append(values[present[0]])
        per["max"].append(values[present[-1]])
        per["mean"].append(mean)
        per["std"].append(float(np.sqrt(max(hist @ values**2 / total - mean**2, 0.0))))
        cum = np.cumsum(hist)
        for key, q in zip(_quantile_keys(), QUANTILES, strict=True):
            pos = q * (total - 1)  # numpy's default (linear) quantile on the sorted pixels
            lo = values[np.searchsorted(cum, np.floor(pos), side="right")]
            hi = values[np.searchsorted(cum, np.ceil(pos), side="right")]
            per[key].append(lo + (pos - np.floor(pos)) * (hi - lo))
    out = {k: np.array(v).reshape(-1, 1, 1) for k, v in per.items()}
    out["count"] = np.array([images.shape[0]])
    out["_finite"] = np.array([images.shape[0]])
    return out


def _merge_stats(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Combine per-episode statistics (exact for min/max/mean/std; quantiles count-weighted)."""
    w = np.array([float(p["_finite"][0]) for p in parts])
    total = max(w.sum(), 1.0)

    def wsum(key: str, f: Callable[[np.ndarray], np.ndarray] = lambda x: x) -> np.ndarray:
        return sum(wi * f(p[key]) for wi, p in zip(w, parts, strict=True)) / total

    mean = wsum("mean")
    var = wsum("std", np.square) + wsum("mean", np.square) - np.square(mean)
    used = [p for wi, p in zip(w, parts, strict=True) if wi > 0] or parts
    out = {"min": np.min([p["min"] for p in used], axis=0),
           "max": np.max([p["max"] for p in used], axis=0),
           "mean": mean, "std": np.sqrt(np.maximum(var, 0.0)),
           "count": np.array([sum(int(p["count"][0]) for p in parts)])}
    for k in _quantile_keys():
        out[k] = wsum(k)
    return out


def _images(ep: Episode) -> np.ndarray:
    """The images of ``ep``, from a source with images (where every episode has them)."""
    if ep.image is None:
        raise ConfigError("source", f"{ep.kind} {ep.index} has no images, unlike the others")
    return ep.image


def _png(images: np.ndarray) -> list[bytes]:
    from PIL import Image

    out = []
    for img in images:
        buf = io.BytesIO()
        Image.fromarray(img[0]).save(buf, format="PNG", compress_level=6)
        out.append(buf.getvalue())
    return out


def _arrow_table(pa: Any, cols: dict[str, np.ndarray], feats: dict[str, dict[str, Any]],
                 pngs: list[bytes] | None) -> Any:
    arrays, names = [], []
    if pngs is not None:
        arrays.append(pa.StructArray.from_arrays(
            [pa.array(pngs, pa.binary()), pa.array([None] * len(pngs), pa.string())],
            names=["bytes", "path"]))
        names.append(CAMERA_KEY)
    for key, ft in feats.items():
        if ft["dtype"] in ("image", "video"):
            continue
        a = cols[key]
        typ = pa.float32() if ft["dtype"] == "float32" else pa.int64()
        if ft["shape"] == [1]:
            arr = pa.array(a.reshape(-1), typ)
        elif len(ft["shape"]) == 1:
            flat = pa.array(a.reshape(-1), typ)
            arr = pa.FixedSizeListArray.from_arrays(flat, ft["shape"][0])
        else:  # 2-D: nested lists, the storage of the datasets library's Array2D
            n, r, c = a.shape
            inner = pa.ListArray.from_arrays(
                pa.array(np.arange(0, n * r * c + 1, c, dtype=np.int32)),
                pa.array(a.reshape(-1), typ))
            arr = pa.ListArray.from_arrays(pa.array(np.arange(0, n * r + 1, r, dtype=np.int32)),
                                           inner)
        arrays.append(arr)
        names.append(key)
    return pa.Table.from_arrays(arrays, names=names)


class _VideoWriter:
    """One MP4 stream of grey frames (H.264; lossless full-range 4:4:4 when crf is 0)."""

    def __init__(self, path: Path, width: int, height: int, crf: int) -> None:
        import av

        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.frames = 0
        self._container = av.open(str(path), "w", format="mp4")
        self._stream = self._container.add_stream("libx264", rate=FPS)
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = "yuvj444p" if crf == 0 else "yuvj420p"
        self._stream.time_base = Fraction(1, FPS)
        self._stream.codec_context.time_base = Fraction(1, FPS)
        self._stream.options = {"qp": "0"} if crf == 0 else {"crf": str(crf), "g": "2"}
        self._av = av

    def add(self, images: np.ndarray) -> None:
        for img in images:
            frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(img[0]), format="gray")
            frame.pts = self.frames
            frame.time_base = Fraction(1, FPS)
            self._container.mux(self._stream.encode(frame))
            self.frames += 1

    def close(self) -> None:
        self._container.mux(self._stream.encode())
        self._container.close()


def _video_info(path: Path) -> dict[str, Any]:
    import av

    with av.open(str(path)) as c:
        s = c.streams.video[0]
        return {"video.height": s.height, "video.width": s.width,
                "video.codec": s.codec_context.name, "video.pix_fmt": s.pix_fmt,
                "video.is_depth_map": False, "video.fps": FPS, "video.channels": 3,
                "has_audio": False}


def write(source: Source, root: Path, camera: str = "image", video_crf: int = 0,
          repo_id: str = "tubeaug/export") -> dict[str, Any]:
    """Write ``source`` as a LeRobot v3.0 dataset into the (empty) folder ``root``.

    Returns:
        A summary: episodes, frames, files and bytes written.
    """
    require(camera in CAMERAS, "camera", f"must be one of {CAMERAS}, got {camera!r}")
    require(0 <= video_crf <= 51, "video_crf", f"must be in 0..51, got {video_crf}")
    pa, pq, pd = _imports()
    has_image = source.image_shape is not None
    use_video = has_image and camera == "video"
    feats = features(source, camera)
    task_names = [TASKS[k] for k in TASKS if any(e.kind == k for e in source.episodes)]
    task_index = {t: i for i, t in enumerate(task_names)}
    demo_episode = {e.index: i for i, e in enumerate(source.episodes) if e.kind == "demonstration"}

    episodes_rows: list[dict[str, Any]] = []
    all_stats: list[dict[str, dict[str, np.ndarray]]] = []
    data_file = 0
    data_writer: Any = None  # a pyarrow ParquetWriter (pyarrow is untyped) writing data_path
    data_path = root / _data_rel(data_file)
    video_file, video = 0, None
    frames_total = 0
    for ep_index, ep in enumerate(source.episodes):
        n = len(ep)
        task = TASKS[ep.kind]
        src_ep = demo_episode.get(ep.source_demo, -1)
        cols = _frame_columns(ep, ep_index, frames_total, task_index[task], src_ep)
        pngs = _png(_images(ep)) if has_image and not use_video else None
        table = _arrow_table(pa, cols, feats, pngs)
        if data_writer is not None and data_path.stat().st_size >= DATA_FILE_MB * 2**20:
            data_writer.close()
            data_writer, data_file = None, data_file + 1
        if data_writer is None:
            data_path = root / _data_rel(data_file)
            data_path.parent.mkdir(parents=True, exist_ok=True)
            data_writer = pq.ParquetWriter(data_path, table.schema, compression="snappy")
        data_writer.write_table(table)
        row: dict[str, Any] = {
            "episode_index": ep_index, "tasks": [task], "length": n,
            "data/chunk_index": _chunk_file(data_file)[0],
            "data/file_index": _chunk_file(data_file)[1],
            "dataset_from_index": frames_total, "dataset_to_index": frames_total + n,
        }
        if use_video:
            if video is not None and video.path.stat().st_size >= VIDEO_FILE_MB * 2**20:
                video.close()
                video, video_file = None, video_file + 1
            if video is None:
                shape = source.image_shape
                assert shape is not None  # use_video: the source has images
                _, h, w = shape
                video = _VideoWriter(root / _video_rel(video_file), w, h, video_crf)
            start = video.frames
            video.add(_images(ep))
            c, f = _chunk_file(video_file)
            row.update({f"videos/{CAMERA_KEY}/chunk_index": c,
                        f"videos/{CAMERA_KEY}/file_index": f,
                        f"videos/{CAMERA_KEY}/from_timestamp": start / FPS,
                        f"videos/{CAMERA_KEY}/to_timestamp": (start + n) / FPS})
        row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        ep_stats = {key: _stats(cols[key]) for key in feats
                    if feats[key]["dtype"] not in ("image", "video")}
        if has_image:
            ep_stats[CAMERA_KEY] = _image_stats(_images(ep))
            if use_video:  # decoded video frames are RGB with equal channels
                ep_stats[CAMERA_KEY] = {k: (v if k in ("count", "_finite")
                                            else np.repeat(v, 3, axis=0))
                                        for k, v in ep_stats[CAMERA_KEY].items()}
        for key, st in ep_stats.items():
            for name, value in st.items():
                if name == "_finite":
                    continue
                row[f"stats/{key}/{name}"] = value.reshape(-1).tolist() if value.ndim else value
        row.update({"tubeaug/kind": ep.kind, "tubeaug/index": ep.index,
                    "tubeaug/seed": ep.seed, "tubeaug/domain": ep.domain,
                    "tubeaug/source_episode": src_ep})
        episodes_rows.append(row)
        all_stats.append(ep_stats)
        frames_total += n
    if data_writer is not None:
        data_writer.close()
    if video is not None:
        video.close()

    meta = root / "meta"
    (meta / "episodes/chunk-000").mkdir(parents=True, exist_ok=True)
    pd.DataFrame(episodes_rows).to_parquet(meta / "episodes/chunk-000/file-000.parquet")
    pd.DataFrame({"task_index": range(len(task_names))}, index=task_names).to_parquet(
        meta / "tasks.parquet")
    stats = {key: _merge_stats([s[key] for s in all_stats]) for key in all_stats[0]}
    _write_json(meta / "stats.json",
                {k: {n: v.tolist() for n, v in st.items() if n != "_finite"}
                 for k, st in stats.items()})
    if use_video:
        feats[CAMERA_KEY]["info"] = _video_info(root / _video_rel(0))
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": "quadrotor",
        "total_episodes": len(source.episodes), "total_frames": frames_total,
        "total_tasks": len(task_names), "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_MB, "video_files_size_in_mb": VIDEO_FILE_MB,
        "fps": FPS, "splits": {"train": f"0:{len(source.episodes)}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": ("videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
                       if use_video else None),
        "features": feats,
    }
    _write_json(meta / "info.json", info)
    _write_json(meta / "tubeaug.json", {**source.metadata(), "repo_id": repo_id,
                                        "camera": camera if has_image else None,
                                        "video_crf": video_crf if use_video else None})
    return {"episodes": len(source.episodes), "frames": frames_total,
            "data_files": data_file + 1, "video_files": video_file + 1 if use_video else 0}


def _write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=4, ensure_ascii=False) + "\n")
