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
    meta/tubeaug.json                         provenance: source file, config, seeds, versions;
                                              demonstration_episodes (the time series)
    data/chunk-000/file-000.parquet ...       one row per frame
    videos/{key}/chunk-000/file-000.mp4 ...   only with camera="video"

Every demonstration is an episode (task "... expert demonstration"); every block of
tube-augmented samples is one episode too (task "... tube-augmented samples"), its frames the
block's samples in stored order. Those frames are independent samples, not a time series: their
``timestamp`` is ``frame_index / fps`` only because the format requires it, so do not query
neighbouring frames (``delta_timestamps``) in tube episodes: give sequence policies only the
demonstration episodes (``demonstration_episodes`` in meta/tubeaug.json, or
:func:`tubeaug.export.lerobot_select.demonstration_episodes`, which reads them from the frames
and so also works after LeRobot's dataset tools). ``tube.source_step`` and
``tube.source_episode`` say which demonstration step each sample was drawn around.

Features that LeRobot's policies read: ``observation.image`` (the grey camera replicated to 3
channels by default, ``channels=1`` keeps one), ``observation.state`` (o_other) and
``observation.environment_state`` (the reference window, flattened row by row into
``(N+1) * 8`` values; ``reference="state"`` appends it to ``observation.state`` instead).
``action`` maps the input box U to [-0.95, 0.95] unless the source was read with raw actions
(:mod:`tubeaug.export.actions`). Every array feature is a fixed-size list of float32 (pyarrow
``FixedSizeList``), as LeRobot's writer stores 1-D features, and every data file carries the
columns' ``datasets`` Features in its ``huggingface`` schema metadata
(:mod:`tubeaug.export.lerobot_schema`), so ``datasets.load_dataset`` decodes the images.
``is_tube_sample`` (int64, 0/1) flags the rows of tube episodes, so that sequence models can
drop them.

Camera: ``camera="image"`` (default) stores each frame as a PNG inside the parquet rows
(lossless, exact round trip, no video decoder needed); ``camera="video"`` encodes the frames of
all episodes into one H.264 MP4 stream (a new file once one passes 200 MB), in LeRobot's pixel
format yuv420p (limited range: grey values come back within 1) or, with
``video_pix_fmt="yuvj444p"``, full-range 4:4:4 (exact with ``video_crf=0``); ``video_crf=0`` is
lossless coding, ``> 0`` lossy, smaller and inexact (sizes and errors measured in
``docs/data.md``). Encoding goes through :mod:`tubeaug.media`.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.dynamics.state import INPUT_NAMES
from tubeaug.errors import ConfigError, require
from tubeaug.export.common import (
    CHANNELS,
    DEMO,
    EXPORT_STATE_NAMES,
    FPS,
    OTHER_NAMES,
    TASKS,
    TUBE,
    Episode,
    Source,
    with_channels,
)
from tubeaug.export.lerobot_schema import hf_metadata
from tubeaug.export.lerobot_stats import frame_stats, image_stats, merge_stats
from tubeaug.export.registry import Exporter, register
from tubeaug.io import write_json
from tubeaug.media import VideoFormat, VideoWriter

CODEBASE_VERSION = "v3.0"
CAMERA_KEY = "observation.image"
CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILE_MB = 100  # a data file is closed once it reaches this size (at an episode boundary)
VIDEO_FILE_MB = 200
CAMERAS = ("image", "video")
REFERENCE_TARGETS = ("environment_state", "state")
VIDEO_PIX_FMTS = ("yuv420p", "yuvj444p")
STATE_KEY = "observation.state"
ENV_KEY = "observation.environment_state"

# exported column -> (source column, names); float32 everywhere (what policies consume);
# observation.state and observation.environment_state are built by _frame_columns
FLOAT_FEATURES: dict[str, tuple[str, Any]] = {
    "action": ("action", list(INPUT_NAMES)),
    "state.x_hat": ("x_hat", list(EXPORT_STATE_NAMES)),
    "state.x": ("x", list(EXPORT_STATE_NAMES)),
    "tube.x_bar": ("x_bar", list(EXPORT_STATE_NAMES)),
    "tube.u_bar": ("u_bar", list(INPUT_NAMES)),
    "expert.timing_ms": ("timing_ms", None),
}
INT_FEATURES = ("tube.source_step", "tube.source_episode", "is_tube_sample")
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


def check_options(camera: str, video_crf: int, channels: int, reference: str,
                  video_pix_fmt: str) -> None:
    """Refuse bad LeRobot options (one ConfigError each), before anything is read."""
    require(camera in CAMERAS, "camera", f"must be one of {CAMERAS}, got {camera!r}")
    require(0 <= video_crf <= 51, "video_crf", f"must be in 0..51, got {video_crf}")
    require(channels in CHANNELS, "channels", f"must be 1 or 3, got {channels!r}")
    require(camera != "video" or channels == 3, "channels",
            "video frames decode to 3 channels: use --channels 3 with --camera video")
    require(reference in REFERENCE_TARGETS, "reference",
            f"must be one of {REFERENCE_TARGETS}, got {reference!r}")
    require(video_pix_fmt in VIDEO_PIX_FMTS, "video_pix_fmt",
            f"must be one of {VIDEO_PIX_FMTS}, got {video_pix_fmt!r}")


def reference_names(window: int) -> list[str]:
    """Names of the flattened reference window: ``ref{k}.{component}``, step k = 0..N."""
    return [f"ref{k}.{n}" for k in range(window) for n in EXPORT_STATE_NAMES]


def features(source: Source, camera: str, channels: int = 3,
             reference: str = "environment_state") -> dict[str, dict[str, Any]]:
    """The ``features`` entry of meta/info.json."""
    out: dict[str, dict[str, Any]] = {}
    shape = source.image_shape
    if shape is not None:
        _, h, w = shape
        out[CAMERA_KEY] = {"dtype": camera, "shape": [h, w, channels if camera == "image" else 3],
                           "names": ["height", "width", "channels"]}
    ref = reference_names(source.window)
    state = list(OTHER_NAMES) + (ref if reference == "state" else [])
    out[STATE_KEY] = {"dtype": "float32", "shape": [len(state)], "names": state}
    if reference == "environment_state":
        out[ENV_KEY] = {"dtype": "float32", "shape": [len(ref)], "names": ref}
    for key, (_, names) in FLOAT_FEATURES.items():
        dims = [len(names)] if names else [1]
        out[key] = {"dtype": "float32", "shape": dims, "names": names}
    for key in INT_FEATURES:
        out[key] = {"dtype": "int64", "shape": [1], "names": None}
    out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for key in INDEX_FEATURES:
        out[key] = {"dtype": "int64", "shape": [1], "names": None}
    return out


def _frame_columns(ep: Episode, ep_index: int, start: int, task_index: int,
                   source_episode: int, reference: str) -> dict[str, np.ndarray]:
    n = len(ep)
    cols: dict[str, np.ndarray] = {key: np.asarray(ep.columns[src], dtype=np.float32)
                                   for key, (src, _) in FLOAT_FEATURES.items()}
    other = np.asarray(ep.columns["other"], dtype=np.float32)
    ref = np.asarray(ep.columns["reference"], dtype=np.float32).reshape(n, -1)
    if reference == "state":
        cols[STATE_KEY] = np.concatenate([other, ref], axis=1)
    else:
        cols[STATE_KEY], cols[ENV_KEY] = other, ref
    cols["is_tube_sample"] = np.full(n, int(ep.kind == TUBE), dtype=np.int64)
    cols["tube.source_step"] = np.asarray(ep.columns["source_step"], dtype=np.int64)
    cols["tube.source_episode"] = np.full(n, source_episode, dtype=np.int64)
    cols["frame_index"] = np.arange(n, dtype=np.int64)
    cols["timestamp"] = (cols["frame_index"] / FPS).astype(np.float32)
    cols["episode_index"] = np.full(n, ep_index, dtype=np.int64)
    cols["index"] = np.arange(start, start + n, dtype=np.int64)
    cols["task_index"] = np.full(n, task_index, dtype=np.int64)
    return cols


def _images(ep: Episode) -> np.ndarray:
    """The images of ``ep``, from a source with images (where every episode has them)."""
    if ep.image is None:
        raise ConfigError("source", f"{ep.kind} {ep.index} has no images, unlike the others")
    return ep.image


def _png(images: np.ndarray) -> list[bytes]:
    """PNG files of (n, C, H, W) uint8 images: grey for C = 1, RGB for C = 3."""
    from PIL import Image

    out = []
    for img in images:
        buf = io.BytesIO()
        Image.fromarray(img[0] if img.shape[0] == 1 else np.moveaxis(img, 0, -1)).save(
            buf, format="PNG", compress_level=6)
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
        else:  # 1-D features: fixed-size lists, as LeRobot's writer (a datasets Sequence)
            flat = pa.array(a.reshape(-1), typ)
            arr = pa.FixedSizeListArray.from_arrays(flat, ft["shape"][0])
        arrays.append(arr)
        names.append(key)
    table = pa.Table.from_arrays(arrays, names=names)
    return table.replace_schema_metadata(hf_metadata(feats, names))


def _video_format(crf: int, pix_fmt: str = "yuv420p") -> VideoFormat:
    """The export's encoding: ``pix_fmt`` (LeRobot's yuv420p, or full-range yuvj444p), lossless
    coding (qp 0) for ``crf`` 0, lossy otherwise (with a key frame every 2 frames, so a single
    frame decodes quickly)."""
    if crf == 0:
        return VideoFormat(fps=FPS, pix_fmt=pix_fmt, options={"qp": "0"})
    return VideoFormat(fps=FPS, pix_fmt=pix_fmt, options={"crf": str(crf), "g": "2"})


def _video_info(path: Path) -> dict[str, Any]:
    import av

    with av.open(str(path)) as c:
        s = c.streams.video[0]
        return {"video.height": s.height, "video.width": s.width,
                "video.codec": s.codec_context.name, "video.pix_fmt": s.pix_fmt,
                "video.is_depth_map": False, "video.fps": FPS, "video.channels": 3,
                "has_audio": False}


@dataclass(frozen=True)
class _Plan:
    """What every episode of one export shares: the features, the tasks and the camera storage.

    Attributes:
        feats: the ``features`` of meta/info.json.
        task_names: the task strings present, in :data:`TASKS` order (index = task_index).
        use_video: camera frames go into MP4 files (else PNGs in the parquet rows, or none).
        episode_of_demo: a demonstration's index in the source -> its episode index.
    """

    feats: dict[str, dict[str, Any]]
    task_names: tuple[str, ...]
    use_video: bool
    episode_of_demo: dict[int, int]
    channels: int = 3
    reference: str = "environment_state"

    @classmethod
    def of(cls, source: Source, camera: str, channels: int = 3,
           reference: str = "environment_state") -> _Plan:
        kinds = {e.kind for e in source.episodes}
        return cls(feats=features(source, camera, channels, reference),
                   task_names=tuple(TASKS[k] for k in TASKS if k in kinds),
                   use_video=source.image_shape is not None and camera == "video",
                   episode_of_demo={e.index: i for i, e in enumerate(source.episodes)
                                    if e.kind == DEMO},
                   channels=channels if camera == "image" else 3, reference=reference)


class _DataFiles:
    """The parquet files under data/: a new file once the current one reaches
    :data:`DATA_FILE_MB` (checked at episode boundaries)."""

    def __init__(self, root: Path, pq: Any) -> None:
        self.root, self._pq = root, pq
        self.index = 0
        self._writer: Any = None  # a pyarrow ParquetWriter (pyarrow is untyped)
        self._path = root / _data_rel(0)

    def write(self, table: Any) -> int:
        """Append ``table`` (one episode's rows); returns the index of the file it went to."""
        if self._writer is not None and self._path.stat().st_size >= DATA_FILE_MB * 2**20:
            self.close()
            self.index += 1
        if self._writer is None:
            self._path = self.root / _data_rel(self.index)
            self._path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = self._pq.ParquetWriter(self._path, table.schema,
                                                  compression="snappy")
        self._writer.write_table(table)
        return self.index

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


class _VideoFiles:
    """The MP4 files under videos/: one H.264 stream of every episode's frames, a new file once
    the current one reaches :data:`VIDEO_FILE_MB` (checked at episode boundaries)."""

    def __init__(self, root: Path, image_shape: tuple[int, int, int], crf: int,
                 pix_fmt: str = "yuv420p") -> None:
        self.root = root
        _, self._height, self._width = image_shape
        self._fmt = _video_format(crf, pix_fmt)
        self.index = 0
        self._writer: VideoWriter | None = None

    def add(self, images: np.ndarray) -> tuple[int, int]:
        """Encode ``images`` (n, 1, H, W); returns (file index, the first frame's index in it)."""
        if self._writer is not None and self._writer.path.stat().st_size >= VIDEO_FILE_MB * 2**20:
            self.close()
            self.index += 1
        if self._writer is None:
            self._writer = VideoWriter(self.root / _video_rel(self.index), self._width,
                                       self._height, self._fmt)
        start = self._writer.frames
        for image in images:
            self._writer.add(image[0])
        return self.index, start

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def _episode_stats(cols: dict[str, np.ndarray], ep: Episode, plan: _Plan
                   ) -> dict[str, dict[str, np.ndarray]]:
    """Per-feature statistics of one episode (the camera's per channel, shaped (C, 1, 1); three
    equal channels for video and for 3-channel images, computed once from the grey image)."""
    out = {key: frame_stats(cols[key]) for key, ft in plan.feats.items()
           if ft["dtype"] not in ("image", "video")}
    if CAMERA_KEY in plan.feats:
        image = image_stats(_images(ep))
        if plan.channels == 3:
            image = {k: (v if k in ("count", "_finite") else np.repeat(v, 3, axis=0))
                     for k, v in image.items()}
        out[CAMERA_KEY] = image
    return out


def _episode_row(ep: Episode, ep_index: int, first: int, data_file: int,
                 video_at: tuple[int, int] | None, source_episode: int,
                 stats: dict[str, dict[str, np.ndarray]]) -> dict[str, Any]:
    """The row of meta/episodes for ``ep`` (frames ``first`` .. ``first + len(ep)`` of the
    dataset; ``video_at``: its video file and first frame there, None without video)."""
    n = len(ep)
    row: dict[str, Any] = {
        "episode_index": ep_index, "tasks": [TASKS[ep.kind]], "length": n,
        "data/chunk_index": _chunk_file(data_file)[0],
        "data/file_index": _chunk_file(data_file)[1],
        "dataset_from_index": first, "dataset_to_index": first + n,
    }
    if video_at is not None:
        video_file, start = video_at
        c, f = _chunk_file(video_file)
        row.update({f"videos/{CAMERA_KEY}/chunk_index": c,
                    f"videos/{CAMERA_KEY}/file_index": f,
                    f"videos/{CAMERA_KEY}/from_timestamp": start / FPS,
                    f"videos/{CAMERA_KEY}/to_timestamp": (start + n) / FPS})
    row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
    for key, st in stats.items():
        for name, value in st.items():
            if name != "_finite":  # nested like the statistic: images (C, 1, 1), as LeRobot
                row[f"stats/{key}/{name}"] = value.tolist()
    row.update({"tubeaug/kind": ep.kind, "tubeaug/index": ep.index, "tubeaug/seed": ep.seed,
                "tubeaug/domain": ep.domain, "tubeaug/source_episode": source_episode})
    return row


def _info(source: Source, plan: _Plan, frames: int) -> dict[str, Any]:
    """meta/info.json."""
    n = len(source.episodes)
    return {
        "codebase_version": CODEBASE_VERSION, "robot_type": "quadrotor",
        "total_episodes": n, "total_frames": frames, "total_tasks": len(plan.task_names),
        "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": VIDEO_FILE_MB, "fps": FPS, "splits": {"train": f"0:{n}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": ("videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
                       if plan.use_video else None),
        "features": plan.feats,
    }


def _write_meta(root: Path, source: Source, plan: _Plan, rows: list[dict[str, Any]],
                stats: list[dict[str, dict[str, np.ndarray]]], frames: int,
                tubeaug: dict[str, Any], pd: Any) -> None:
    """meta/: the episodes and tasks tables, the merged statistics, info.json, tubeaug.json."""
    meta = root / "meta"
    (meta / "episodes/chunk-000").mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_parquet(meta / "episodes/chunk-000/file-000.parquet")
    pd.DataFrame({"task_index": range(len(plan.task_names))},
                 index=list(plan.task_names)).to_parquet(meta / "tasks.parquet")
    merged = {key: merge_stats([s[key] for s in stats]) for key in stats[0]}
    _write_json(meta / "stats.json", {k: {n: v.tolist() for n, v in st.items() if n != "_finite"}
                                      for k, st in merged.items()})
    if plan.use_video:
        plan.feats[CAMERA_KEY]["info"] = _video_info(root / _video_rel(0))
    _write_json(meta / "info.json", _info(source, plan, frames))
    _write_json(meta / "tubeaug.json", {**source.metadata(), **tubeaug})


def write(source: Source, root: Path, camera: str = "image", video_crf: int = 0,
          repo_id: str = "tubeaug/export", channels: int = 3,
          reference: str = "environment_state", video_pix_fmt: str = "yuv420p"
          ) -> dict[str, Any]:
    """Write ``source`` as a LeRobot v3.0 dataset into the (empty) folder ``root``.

    Returns:
        A summary: episodes, frames, data and video files written.
    """
    check_options(camera, video_crf, channels, reference, video_pix_fmt)
    pa, pq, pd = _imports()
    plan = _Plan.of(source, camera, channels, reference)
    shape = source.image_shape
    data = _DataFiles(root, pq)
    video = (_VideoFiles(root, shape, video_crf, video_pix_fmt)
             if plan.use_video and shape else None)
    rows: list[dict[str, Any]] = []
    stats: list[dict[str, dict[str, np.ndarray]]] = []
    frames = 0
    try:
        for ep_index, ep in enumerate(source.episodes):
            source_episode = plan.episode_of_demo.get(ep.source_demo, -1)
            cols = _frame_columns(ep, ep_index, frames,
                                  plan.task_names.index(TASKS[ep.kind]), source_episode,
                                  plan.reference)
            pngs = (_png(with_channels(_images(ep), plan.channels))
                    if shape is not None and video is None else None)
            data_file = data.write(_arrow_table(pa, cols, plan.feats, pngs))
            video_at = video.add(_images(ep)) if video is not None else None
            stats.append(_episode_stats(cols, ep, plan))
            rows.append(_episode_row(ep, ep_index, frames, data_file, video_at, source_episode,
                                     stats[-1]))
            frames += len(ep)
    finally:
        data.close()
        if video is not None:
            video.close()
    _write_meta(root, source, plan, rows, stats, frames,
                {"repo_id": repo_id, "camera": camera if shape is not None else None,
                 "demonstration_episodes": sorted(plan.episode_of_demo.values()),
                 "channels": plan.channels if shape is not None else None,
                 "reference": reference,
                 "video_crf": video_crf if video is not None else None,
                 "video_pix_fmt": video_pix_fmt if video is not None else None}, pd)
    return {"episodes": len(source.episodes), "frames": frames, "data_files": data.index + 1,
            "video_files": video.index + 1 if video is not None else 0}


def _write_json(path: Path, data: Any) -> None:
    """LeRobot's JSON layout (4-space indent, keys in insertion order), strict
    (:func:`tubeaug.io.write_json`)."""
    write_json(path, data, indent=4, sort_keys=False)


@dataclass(frozen=True)
class LeRobotOptions:
    """The options of ``export_dataset(..., "lerobot")`` (see :func:`write`), checked on
    construction."""

    camera: str = "image"
    video_crf: int = 0
    channels: int = 3
    reference: str = "environment_state"
    video_pix_fmt: str = "yuv420p"

    def __post_init__(self) -> None:
        check_options(self.camera, self.video_crf, self.channels, self.reference,
                      self.video_pix_fmt)


def _export(source: Source, root: Path, options: LeRobotOptions) -> dict[str, Any]:
    return write(source, root, camera=options.camera, video_crf=options.video_crf,
                 channels=options.channels, reference=options.reference,
                 video_pix_fmt=options.video_pix_fmt)


register(Exporter("lerobot", _export, LeRobotOptions, "a LeRobot v3.0 dataset folder"))
