"""``export_dataset``: one dataset file to a LeRobot or robomimic folder (see the package)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tubeaug.errors import require
from tubeaug.export import lerobot, robomimic
from tubeaug.export.actions import MODES
from tubeaug.export.common import (
    check_channels,
    check_format,
    check_out,
    load_source,
    scale_actions,
)
from tubeaug.io import atomic_dir

FORMATS = ("lerobot", "robomimic")


def export_dataset(dataset: str | Path, out: str | Path, format: str, *, overwrite: bool = False,
                   camera: str = "image", video_crf: int = 0, valid_fraction: float = 0.1,
                   actions: str = "normalized", channels: int = 3,
                   reference: str = "environment_state",
                   video_pix_fmt: str = "yuv420p") -> dict[str, Any]:
    """Export ``dataset`` (a tubeaug HDF5 file) into the folder ``out``.

    Args:
        dataset: the tubeaug dataset file.
        out: the folder to create (with its missing parents); it must not exist or be empty
            unless ``overwrite``.
        format: "lerobot" (v3.0 folder) or "robomimic" (``out/dataset.hdf5``).
        overwrite: replace a non-empty ``out``.
        camera: LeRobot only: "image" (PNG frames inside the parquet files, lossless) or
            "video" (H.264 MP4).
        video_crf: LeRobot video only: 0 for lossless, 1..51 for lossy H.264.
        valid_fraction: robomimic only: share held out in mask/valid (of the demonstrations,
            or of the steps of a single one; see :mod:`tubeaug.export.robomimic`).
        actions: "normalized" (scaled to [-1, 1] by the input box U, see
            :mod:`tubeaug.export.actions`) or "raw" (commands in their units).
        channels: camera channels, 3 (the grey image replicated, what ResNet-based policies
            and robomimic's "rgb" modality expect) or 1 (smaller; LeRobot image storage and
            robomimic only: video frames always decode to 3).
        reference: LeRobot only: where the flattened reference window goes,
            "environment_state" (``observation.environment_state``) or "state" (appended to
            ``observation.state``).
        video_pix_fmt: LeRobot video only: "yuv420p" (what LeRobot writes; grey values come
            back within 1) or "yuvj444p" (full range, exact with ``video_crf`` 0).

    Returns:
        A summary (episodes, frames, files, bytes, seconds).

    Raises:
        ConfigError: unknown format, missing/corrupt/damaged dataset, an ``out`` that is a
            file or a non-empty folder, actions outside U, bad options.
    """
    check_format(format, FORMATS)
    check_channels(channels)
    require(actions in MODES, "actions", f"must be one of {MODES}, got {actions!r}")
    if format == "lerobot":
        lerobot.check_options(camera, video_crf, channels, reference, video_pix_fmt)
    check_out(Path(out), overwrite)  # before reading a possibly large dataset
    t0 = time.perf_counter()
    source = scale_actions(load_source(dataset), actions)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out) as tmp:  # replaces an empty folder, or a full one with ``overwrite``
        if format == "lerobot":
            summary = lerobot.write(source, tmp, camera=camera, video_crf=video_crf,
                                    channels=channels, reference=reference,
                                    video_pix_fmt=video_pix_fmt)
        else:
            summary = robomimic.write(source, tmp, valid_fraction=valid_fraction,
                                      channels=channels)
        size = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file())
    return {"format": format, "out": str(out), **summary, "bytes": size,
            "seconds": round(time.perf_counter() - t0, 3)}
