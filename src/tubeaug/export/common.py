"""What both exporters share: reading a tubeaug dataset into episodes, the column names, and the
checks of the output folder (written through :func:`tubeaug.io.atomic_dir`).

A tubeaug dataset holds demonstrations (closed-loop episodes of the expert) and blocks of
tube-augmented samples (states drawn inside the tube around a demonstration's steps, each
labelled by the ancillary controller). Both become :class:`Episode` records here, with one
column set, so that the LeRobot and robomimic writers only decide where each column goes:

========================  ===========================  ====================================
column                    demonstration step t          tube sample
========================  ===========================  ====================================
``image`` (1, H, W)       camera image                 image rendered at x⁺
``other`` (5)             noisy o_other                noise-free o_other of x⁺
``reference`` (N+1, 8)    reference window             window of the source step
``action`` (3)            expert command u             ancillary label u⁺
``x_hat`` (8)             observer estimate x̂          x⁺ (the state the label used)
``x`` (8)                 true simulator state          x⁺ (the state the image shows)
``x_bar`` (8)             tube centre x̄*_0             x̄*_0 of the source step
``u_bar`` (3)             nominal command ū*_0          ū*_0 of the source step
``source_step``           t                            step t it was drawn around
``timing_ms``             expert time per step [ms]     NaN (no MPC solve)
========================  ===========================  ====================================

``x_hat`` is the training target that tubeaug's own loader calls ``state`` (x̂ for
demonstrations, x⁺ for samples). Tube samples whose block has no source demonstration get NaN
tube centres.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.dynamics.state import INPUT_NAMES, OTHER_INDEX, STATE_NAMES
from tubeaug.errors import require
from tubeaug.export.actions import MODES, box_of, check_fits

# The one place that knows where the dataset store lives.
from tubeaug.learning.data.store import dataset_info, read_demonstrations, read_samples

CONTROL_PERIOD_S = 0.1  # the expert's and the policy's control period
FPS = 10
DEMO = "demonstration"
TUBE = "tube"
FLOAT_COLUMNS = ("other", "reference", "action", "x_hat", "x", "x_bar", "u_bar", "timing_ms")
#: Names of the exported state vectors' components (x_hat, x, x_bar): the state layout of
#: :data:`tubeaug.dynamics.state.STATE_NAMES`, with the positions written "px", "py", "pz" as
#: exports have always named them (readers of existing exports look them up by name; a
#: component "x" would also read like the feature ``state.x`` it belongs to).
EXPORT_STATE_NAMES = tuple(f"p{n}" if n in ("x", "y", "z") else n for n in STATE_NAMES)
#: Names of o_other's components (velocity and tilt), the state components it measures.
OTHER_NAMES = tuple(STATE_NAMES[i] for i in OTHER_INDEX)
CHANNELS = (1, 3)
TASKS = {DEMO: "fly the figure-eight: expert demonstration",
         TUBE: "fly the figure-eight: tube-augmented samples"}


@dataclass(frozen=True)
class Episode:
    """One exported episode: a demonstration or one block of tube-augmented samples.

    Attributes:
        kind: ``"demonstration"`` or ``"tube"``.
        index: index among the source file's demonstrations or sample blocks.
        source_demo: index of the demonstration it belongs to (itself for a demonstration,
            -1 for a sample block drawn around none).
        seed: episode seed (demonstration) or augmentation seed (-1: unknown).
        domain: collection domain (a sample block inherits its demonstration's).
        image: (n, 1, H, W) uint8, or None.
        columns: the arrays of the module docstring's table, n rows each; float columns
            keep the source dtype (float64 demonstrations, float32 samples).
    """

    kind: str
    index: int
    source_demo: int
    seed: int
    domain: str
    image: np.ndarray | None
    columns: dict[str, np.ndarray] = field(repr=False)

    def __len__(self) -> int:
        return int(self.columns["action"].shape[0])


@dataclass(frozen=True)
class Source:
    """A tubeaug dataset read for export."""

    path: Path
    config: dict[str, Any]
    seeds: tuple[int, ...]
    versions: dict[str, str]
    schema_version: int
    episodes: tuple[Episode, ...]
    #: how ``action`` is stored (:mod:`tubeaug.export.actions`): {"mode": "raw"} or the box
    actions: dict[str, Any] = field(default_factory=lambda: {"mode": "raw"})

    @property
    def demonstrations(self) -> tuple[Episode, ...]:
        return tuple(e for e in self.episodes if e.kind == DEMO)

    @property
    def tube_blocks(self) -> tuple[Episode, ...]:
        return tuple(e for e in self.episodes if e.kind == TUBE)

    @property
    def image_shape(self) -> tuple[int, int, int] | None:
        """(1, H, W) of the camera images, or None for state-only data."""
        shapes = {e.image.shape[1:] for e in self.episodes if e.image is not None}
        return tuple(shapes.pop()) if shapes else None

    @property
    def window(self) -> int:
        return int(self.episodes[0].columns["reference"].shape[1])

    def metadata(self) -> dict[str, Any]:
        """Provenance stored beside the export: source file, config, seeds, versions."""
        return {"source": self.path.name, "schema_version": self.schema_version,
                "config": self.config, "seeds": list(self.seeds), "versions": self.versions,
                "control_period_s": CONTROL_PERIOD_S, "actions": self.actions}


def load_source(path: str | Path) -> Source:
    """Read a tubeaug dataset file into episodes (demonstrations first, then sample blocks).

    Raises:
        ConfigError: missing, corrupt or foreign file (field: the path); an empty dataset;
            images of different sizes or presence; reference windows of different lengths.
    """
    path = Path(path)
    info = dataset_info(path)
    demos = read_demonstrations(path)
    blocks = read_samples(path)
    require(bool(demos or blocks), str(path), "the dataset holds no demonstrations or samples")
    episodes: list[Episode] = []
    for i, d in enumerate(demos):
        n = len(d)
        episodes.append(Episode(
            kind=DEMO, index=i, source_demo=i, seed=d.seed, domain=d.domain, image=d.image,
            columns={"other": d.other, "reference": d.reference, "action": d.u,
                     "x_hat": d.x_hat, "x": d.x, "x_bar": d.x_bar, "u_bar": d.u_bar,
                     "source_step": np.arange(n, dtype=np.int64), "timing_ms": d.timing_ms}))
    for j, (b, g) in enumerate(zip(blocks, info.samples, strict=True)):
        demo = g.demo
        if 0 <= demo < len(demos) and int(b.source_step.max()) < len(demos[demo]):
            src = demos[demo]
            x_bar = src.x_bar[b.source_step].astype(np.float32)
            u_bar = src.u_bar[b.source_step].astype(np.float32)
            domain = src.domain
        else:
            demo = -1
            x_bar = np.full((len(b), 8), np.nan, np.float32)
            u_bar = np.full((len(b), 3), np.nan, np.float32)
            domain = ""
        episodes.append(Episode(
            kind=TUBE, index=j, source_demo=demo, seed=-1 if b.seed is None else b.seed,
            domain=domain, image=b.image,
            columns={"other": b.other, "reference": b.reference, "action": b.u,
                     "x_hat": b.x_target, "x": b.x_target, "x_bar": x_bar, "u_bar": u_bar,
                     "source_step": b.source_step,
                     "timing_ms": np.full(len(b), np.nan, np.float32)}))
    with_image = {e.image is not None for e in episodes}
    require(len(with_image) == 1, str(path),
            "some groups have camera images and others do not: export them separately")
    shapes = {e.image.shape[1:] for e in episodes if e.image is not None}
    require(len(shapes) <= 1, str(path), f"camera images of different sizes {sorted(shapes)}")
    windows = {e.columns["reference"].shape[1] for e in episodes}
    require(len(windows) == 1, str(path), f"reference windows of different lengths {windows}")
    return Source(path=path, config=info.config, seeds=info.seeds, versions=info.versions,
                  schema_version=info.schema_version, episodes=tuple(episodes))


def scale_actions(source: Source, mode: str) -> Source:
    """``source`` with its actions scaled by the input box U to [-m, m], m = 0.95
    (``mode`` "normalized") or kept in their units ("raw"); see :mod:`tubeaug.export.actions`.

    Raises:
        ConfigError: an unknown mode; (field: the dataset) commands outside U.
    """
    require(mode in MODES, "actions", f"must be one of {MODES}, got {mode!r}")
    if mode == "raw":
        return dataclasses.replace(source, actions={"mode": "raw", "names": list(INPUT_NAMES)})
    box = box_of(source.config)
    check_fits(box, np.concatenate([e.columns["action"] for e in source.episodes]),
               str(source.path))
    episodes = tuple(dataclasses.replace(e, columns={
        **e.columns, "action": box.normalize(e.columns["action"]).astype(np.float32)})
        for e in source.episodes)
    return dataclasses.replace(source, episodes=episodes, actions=box.metadata())


def with_channels(images: np.ndarray, channels: int) -> np.ndarray:
    """Grey images (n, 1, H, W) as (n, channels, H, W): replicated for 3 (an RGB view of the
    grey camera), as they are for 1."""
    return images if channels == 1 else np.repeat(images, channels, axis=1)


def check_channels(channels: int) -> None:
    require(channels in CHANNELS, "channels", f"must be 1 or 3, got {channels!r}")


def check_out(out: Path, overwrite: bool) -> None:
    """Refuse an ``out`` that is a file or a non-empty folder (unless ``overwrite``); missing
    parent folders are created by the export."""
    for parent in out.parents:
        if parent.exists():
            require(parent.is_dir(), str(out), f"{parent} is not a folder")
            break
    if out.exists():
        require(out.is_dir(), str(out), "exists and is not a folder")
        require(overwrite or not any(out.iterdir()), str(out),
                "folder exists and is not empty (pass --overwrite to replace it)")

