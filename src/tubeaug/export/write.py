"""``export_dataset``: one dataset file to a LeRobot or robomimic folder (see the package)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tubeaug.export import lerobot, robomimic
from tubeaug.export.common import atomic_folder, check_format, check_out, load_source

FORMATS = ("lerobot", "robomimic")

def export_dataset(dataset: str | Path, out: str | Path, format: str, *, overwrite: bool = False,
                   camera: str = "image", video_crf: int = 0,
                   valid_fraction: float = 0.1) -> dict[str, Any]:
    """Export ``dataset`` (a tubeaug HDF5 file) into the folder ``out``.

    Args:
        dataset: the tubeaug dataset file.
        out: the folder to create; it must not exist or be empty unless ``overwrite``.
        format: "lerobot" (v3.0 folder) or "robomimic" (``out/dataset.hdf5``).
        overwrite: replace a non-empty ``out``.
        camera: LeRobot only: "image" (PNG frames inside the parquet files, lossless) or
            "video" (H.264 MP4).
        video_crf: LeRobot video only: 0 for lossless, 1..51 for lossy H.264.
        valid_fraction: robomimic only: share of demonstrations in mask/valid.

    Returns:
        A summary (episodes, frames, files, bytes, seconds).

    Raises:
        ConfigError: unknown format, missing/corrupt dataset, an ``out`` that is a file or a
            non-empty folder, bad options.
    """
    check_format(format, FORMATS)
    check_out(Path(out), overwrite)  # before reading a possibly large dataset
    t0 = time.perf_counter()
    source = load_source(dataset)
    with atomic_folder(out, overwrite=overwrite) as tmp:
        if format == "lerobot":
            summary = lerobot.write(source, tmp, camera=camera, video_crf=video_crf)
        else:
            summary = robomimic.write(source, tmp, valid_fraction=valid_fraction)
        size = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file())
    return {"format": format, "out": str(out), **summary, "bytes": size,
            "seconds": round(time.perf_counter() - t0, 3)}
