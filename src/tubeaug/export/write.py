"""``export_dataset``: one dataset file to a folder in a registered format (see the package and
:mod:`tubeaug.export.registry`)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tubeaug.errors import require

# Importing the built-in formats registers them (lerobot first: the order ``names()`` lists).
from tubeaug.export import lerobot, robomimic  # noqa: F401
from tubeaug.export.actions import MODES
from tubeaug.export.common import check_channels, check_out, load_source, scale_actions
from tubeaug.export.registry import get
from tubeaug.io import atomic_dir


def export_dataset(dataset: str | Path, out: str | Path, format: str, *, overwrite: bool = False,
                   actions: str = "normalized", channels: int = 3,
                   **options: Any) -> dict[str, Any]:
    """Export ``dataset`` (a tubeaug HDF5 file) into the folder ``out``.

    Args:
        dataset: the tubeaug dataset file.
        out: the folder to create (with its missing parents); it must not exist or be empty
            unless ``overwrite``.
        format: a registered format (:func:`tubeaug.export.registry.names`): "lerobot"
            (v3.0 folder), "robomimic" (``out/dataset.hdf5``) or one registered by another
            module.
        overwrite: replace a non-empty ``out``.
        actions: "normalized" (the input box U scaled to [-0.95, 0.95], see
            :mod:`tubeaug.export.actions`) or "raw" (commands in their units).
        channels: camera channels, 3 (the grey image replicated, what ResNet-based policies
            and robomimic's "rgb" modality expect) or 1 (smaller; LeRobot image storage and
            robomimic only: video frames always decode to 3); given to formats whose options
            have a ``channels`` field.
        **options: the format's own options (the fields of its options dataclass); those of
            other registered formats are ignored. The built-in ones:
            camera: LeRobot: "image" (PNG frames inside the parquet files, lossless) or
                "video" (H.264 MP4).
            video_crf: LeRobot video only: 0 for lossless, 1..51 for lossy H.264.
            valid_fraction: robomimic only: share held out in mask/valid (of the demonstrations,
                or of the steps of a single one; see :mod:`tubeaug.export.robomimic`).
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
    exporter = get(format)
    check_channels(channels)
    require(actions in MODES, "actions", f"must be one of {MODES}, got {actions!r}")
    opts = exporter.make_options({"channels": channels, **options})
    check_out(Path(out), overwrite)  # before reading a possibly large dataset
    t0 = time.perf_counter()
    source = scale_actions(load_source(dataset), actions)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out) as tmp:  # replaces an empty folder, or a full one with ``overwrite``
        summary = exporter.write(source, tmp, opts)
        size = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file())
    return {"format": format, "out": str(out), **summary, "bytes": size,
            "seconds": round(time.perf_counter() - t0, 3)}
