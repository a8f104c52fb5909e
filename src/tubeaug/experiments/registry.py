"""The registry of experiment kinds: name -> where its :class:`~tubeaug.experiments.kind.
Experiment` lives, the summary ``tubeaug --help`` shows, and the files that told its folders
apart before folders carried a manifest.

A registration names its experiment as ``"module:ATTRIBUTE"`` and imports it only when the kind
is used, so that ``tubeaug --help`` lists every kind without importing torch or the renderer.
Adding a kind is one module defining its :class:`~tubeaug.experiments.kind.Experiment` plus one
:func:`register` call.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from tubeaug.errors import ConfigError
from tubeaug.experiments.kind import Experiment
from tubeaug.runner.manifest import MANIFEST_FILE, read_manifest


@dataclass(frozen=True)
class Registration:
    """One experiment kind in the registry.

    Attributes:
        name: the kind's name (its ``tubeaug`` command and the manifest's ``kind``).
        target: ``"module:ATTRIBUTE"``, the module-level :class:`Experiment` instance.
        summary: one paragraph for ``tubeaug --help`` and ``tubeaug <name> --help``.
        markers: files whose presence identified the kind's folders before the manifest.
    """

    name: str
    target: str
    summary: str
    markers: tuple[str, ...] = ()


_KINDS: dict[str, Registration] = {}


def register(name: str, target: str, summary: str, markers: tuple[str, ...] = ()
             ) -> Registration:
    """Register the experiment kind ``name`` (registering the same again changes nothing).

    Raises:
        ConfigError: ``name`` is registered already with another target, or ``target`` is not
            ``module:ATTRIBUTE``.
    """
    entry = Registration(name, target, summary, tuple(markers))
    module, _, attribute = target.partition(":")
    if not module or not attribute:
        raise ConfigError(f"experiment {name}", f"target must be 'module:ATTRIBUTE', got "
                                                f"{target!r}")
    known = _KINDS.get(name)
    if known is not None and known != entry:
        raise ConfigError(f"experiment {name}", f"is registered already ({known.target})")
    _KINDS[name] = entry
    return entry


def registrations() -> list[Registration]:
    """Every registered kind, in the order of registration."""
    return list(_KINDS.values())


def registration(name: str) -> Registration:
    """The registration of ``name``.

    Raises:
        ConfigError: no kind of that name.
    """
    if name not in _KINDS:
        raise ConfigError("experiment", f"no kind {name!r} (registered: {', '.join(_KINDS)})")
    return _KINDS[name]


def experiment(name: str) -> Experiment[object]:
    """The :class:`Experiment` registered as ``name`` (its module imported now).

    Raises:
        ConfigError: no kind of that name, or its target is not an Experiment of that name.
    """
    entry = registration(name)
    module, _, attribute = entry.target.partition(":")
    found = getattr(importlib.import_module(module), attribute, None)
    if not isinstance(found, Experiment) or found.name != name:
        raise ConfigError(f"experiment {name}", f"{entry.target} is not an Experiment named "
                                                f"{name!r}")
    return found


def kind_of(folder: Path) -> str:
    """The kind of run folder ``folder``: its manifest's, else (a folder from before manifests)
    that of the first registered kind one of whose marker files it holds.

    Raises:
        ConfigError: the folder has neither (naming what was looked for).
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is not None:
        registration(manifest.kind)
        return manifest.kind
    for entry in _KINDS.values():
        if any((folder / marker).is_file() for marker in entry.markers):
            return entry.name
    looked = ", ".join([MANIFEST_FILE, *(m for e in _KINDS.values() for m in e.markers)])
    raise ConfigError(str(folder), f"holds no run records ({looked})")


register("learn", "tubeaug.experiments.builtin:LEARN",
         "The main job: one demonstration, tube-guided augmentation, training, evaluation "
         "against the expert in both domains; rerun the same command to resume.",
         markers=("results.json",))
register("sweep", "tubeaug.experiments.builtin:SWEEP",
         "The paper's evaluation protocol over methods and seeds (Tables I-III, Figures 4-6 "
         "with `tubeaug report`); `--backend ray [--ray-address HOST:PORT]` for a cluster; "
         "rerun the same command to resume.",
         markers=("sweep.json",))
register("study", "tubeaug.experiments.builtin:STUDY",
         "The reconstruction study: a policy from one demonstration per seed, its tube samples "
         "rendered from the true room, the seed's own reconstruction or a degraded room, "
         "deployed with cameras that differ photometrically; table, figure and report in the "
         "results folder; rerun the same command to resume.",
         markers=("study.json",))
register("envelope", "tubeaug.experiments.builtin:ENVELOPE",
         "The robustness envelope: success and expert gap of the expert and of trained policy "
         "files against wind magnitude and period, mass, drag, attitude-loop and sensing-noise "
         "mismatch; table and one plot per family in the results folder; rerun the same command "
         "to resume.",
         markers=("envelope.json",))
