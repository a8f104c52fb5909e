"""The export formats: a name, the writer and the writer's options, registered by the module
that defines them.

A format is one module that ends with ``register(Exporter(...))``. The writer receives the
dataset read for export (:class:`tubeaug.export.common.Source`, actions already scaled), the
temporary folder that becomes ``out`` once the writer returns (:func:`tubeaug.io.atomic_dir`)
and its options, a frozen dataclass whose ``__post_init__`` refuses bad values with a
:class:`~tubeaug.errors.ConfigError` (it is built before the dataset is read). The built-in
formats (:mod:`tubeaug.export.lerobot`, :mod:`tubeaug.export.robomimic`) are registered by
importing :mod:`tubeaug.export.write`; another module registers its format when imported.
``tubeaug export --format`` offers every registered name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tubeaug.errors import ConfigError

if TYPE_CHECKING:
    from tubeaug.export.common import Source

#: A writer: ``write(source, root, options) -> summary`` (episodes, frames, files, ...).
Writer = Callable[["Source", Path, Any], dict[str, Any]]


@dataclass(frozen=True)
class Exporter:
    """One export format.

    Attributes:
        name: the format's name (``export_dataset(..., format=name)``, ``--format name``).
        write: the writer; look module functions up at call time (a lambda or a small
            function) so that they can be replaced in tests.
        options: the frozen dataclass of the writer's options, every field with a default.
            A field ``channels`` receives ``export_dataset``'s shared ``channels`` option.
        summary: one line saying what the format writes.
    """

    name: str
    write: Writer
    options: type
    summary: str

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise ConfigError("format", f"a format name is letters, digits, - and _, got "
                                        f"{self.name!r}")
        if not dataclasses.is_dataclass(self.options):
            raise ConfigError("options", f"{self.name}: options must be a dataclass, got "
                                         f"{self.options!r}")
        missing = [f.name for f in dataclasses.fields(self.options)
                   if f.default is dataclasses.MISSING
                   and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ConfigError("options", f"{self.name}: options {missing} have no default")

    @property
    def option_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self.options))

    def make_options(self, given: Mapping[str, Any]) -> Any:
        """The options dataclass from ``given``; names only other formats read are ignored
        (the CLI passes every flag), names no registered format reads are refused.

        Raises:
            ConfigError: an option no format knows, or one the options class refuses.
        """
        known = {*SHARED, *(n for e in _REGISTRY.values() for n in e.option_names)}
        unknown = sorted(set(given) - known)
        if unknown:
            raise ConfigError("options", f"unknown export options {unknown}; {self.name} "
                                         f"takes {list(self.option_names)}")
        return self.options(**{k: v for k, v in given.items() if k in self.option_names})


#: Options ``export_dataset`` checks itself and passes to every format that has the field.
SHARED = ("channels",)
_REGISTRY: dict[str, Exporter] = {}


def register(exporter: Exporter) -> Exporter:
    """Add ``exporter`` under its name; registering the same name again replaces it (a module
    imported twice), so names are unique.

    Returns:
        ``exporter``.
    """
    _REGISTRY[exporter.name] = exporter
    return exporter


def names() -> tuple[str, ...]:
    """The registered formats' names, in registration order."""
    return tuple(_REGISTRY)


def get(name: str) -> Exporter:
    """The format called ``name``.

    Raises:
        ConfigError: (field "format") no format has that name.
    """
    if name not in _REGISTRY:
        raise ConfigError("format", f"unknown export format {name!r}; choose one of "
                                    f"{', '.join(_REGISTRY)}")
    return _REGISTRY[name]
