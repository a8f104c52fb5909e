"""TensorBoard event files: training curves per epoch and per-round scalars of the rounds.

``tensorboard --logdir runs/learn`` (or a sweep's results folder) shows every run below it. A
resumed run purges the events of the steps it redoes, so the curves have no duplicates.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import TracebackType

from torch.utils.tensorboard import SummaryWriter


class Board:
    """Scalars into ``log_dir`` (a no-op when ``enabled`` is False).

    Args:
        log_dir: the event files' folder (created).
        enabled: write anything at all.
        purge_step: on resume, the first step written again; events at or after it are dropped.
    """

    def __init__(self, log_dir: Path, enabled: bool = True, purge_step: int | None = None
                 ) -> None:
        self._writer = (SummaryWriter(str(log_dir), purge_step=purge_step, flush_secs=30)
                        if enabled else None)

    def scalars(self, step: int, values: Mapping[str, float | None]) -> None:
        """Write ``values`` (tag -> number; None is skipped) at ``step``."""
        if self._writer is None:
            return
        for tag, value in values.items():
            if value is not None:
                self._writer.add_scalar(tag, float(value), step)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> Board:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
