"""Which episodes of a LeRobot export are demonstrations (time series) and which are blocks of
tube samples (independent rows), read from the per-frame column ``is_tube_sample``.

The column is a feature of ``meta/info.json``, so LeRobot's dataset tools (``split_dataset``,
``delete_episodes``) keep it and renumber ``episode_index`` beside it, while
they drop the ``tubeaug/*`` columns of meta/episodes and ``meta/tubeaug.json``. So
:func:`demonstration_episodes` also works on a dataset derived from an export by those tools;
its result is what ``LeRobotDataset(..., episodes=...)`` takes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tubeaug.errors import ConfigError, require

FLAG = "is_tube_sample"


def demonstration_episodes(root: str | Path) -> list[int]:
    """The indices of the episodes of the LeRobot dataset ``root`` none of whose frames is a
    tube sample (``is_tube_sample == 0``), ascending.

    Raises:
        ConfigError: (field: ``root``) no data files, or data without ``is_tube_sample``.
    """
    try:
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ConfigError("format", "reading a LeRobot export needs pyarrow: "
                                    "pip install 'tubeaug[export]'") from exc
    files = sorted(Path(root).glob("data/*/*.parquet"))
    require(bool(files), str(root), "no LeRobot data files (data/*/*.parquet)")
    episodes, flags = [], []
    for file in files:
        names = pq.read_schema(file).names
        require(FLAG in names, str(root), f"{file.name} has no column {FLAG!r}: not a tubeaug "
                                          "export")
        table = pq.read_table(file, columns=["episode_index", FLAG])
        episodes.append(table.column("episode_index").to_numpy())
        flags.append(table.column(FLAG).to_numpy())
    episode, flag = np.concatenate(episodes), np.concatenate(flags)
    tube = set(np.unique(episode[flag != 0]).tolist())
    return sorted(int(e) for e in np.unique(episode) if int(e) not in tube)
