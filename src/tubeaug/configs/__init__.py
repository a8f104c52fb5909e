"""Named presets (YAML beside this file) and the one way configs are loaded: a preset or a YAML
file, then dotted overrides of any field from the command line.

A preset or config file is a nested mapping whose keys are the dataclass's field names; unknown
keys are an error naming the key (:func:`tubeaug.io.from_dict`), so a typo never silently falls
back to a default. :func:`config_cli` parses ``--preset NAME`` or ``--config FILE`` and ``--json``
with argparse, then every field of the dataclass as a dotted flag with tyro
(``--run.train.epochs 5``, ``--task.flight.wind.max-ratio 0.25``), the loaded values being the
defaults; ``tubeaug learn`` and ``tubeaug sweep`` both use it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import tyro
import yaml

from tubeaug.errors import ConfigError, require
from tubeaug.io import from_dict

T = TypeVar("T")
PRESET_DIR = Path(__file__).resolve().parent


def preset_names(prefix: str) -> list[str]:
    """Names of the presets ``<prefix>_<name>.yaml`` shipped with the package."""
    return sorted(p.stem[len(prefix) + 1:] for p in PRESET_DIR.glob(f"{prefix}_*.yaml"))


def load_yaml(cls: type[T], path: Path, field: str = "config") -> T:
    """The YAML file ``path`` as a ``cls`` (ConfigError naming the file or the bad key)."""
    require(path.is_file(), field, f"no such file: {path}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as err:
        raise ConfigError(field, f"{path} is not valid YAML: {err}") from err
    return from_dict(cls, data, "")


def load_preset(cls: type[T], prefix: str, name: str) -> T:
    """The preset ``<prefix>_<name>.yaml`` as a ``cls``; ConfigError listing the presets."""
    path = PRESET_DIR / f"{prefix}_{name}.yaml"
    if not path.is_file():
        raise ConfigError("preset", f"unknown preset {name!r}; available: "
                                    f"{', '.join(preset_names(prefix))}")
    return load_yaml(cls, path, "preset")


def load_config(cls: type[T], prefix: str, preset: str | None = None,
                config: Path | None = None, default_preset: str = "quick") -> T:
    """A preset (default ``default_preset``) or a YAML file with the same fields."""
    require(preset is None or config is None, "config",
            "give a preset or a config file, not both")
    if config is not None:
        return load_yaml(cls, Path(config))
    return load_preset(cls, prefix, preset or default_preset)


@dataclass(frozen=True)
class Shortcut:
    """A short option that changes the loaded config before the dotted overrides.

    Attributes:
        flag: e.g. "--trajectory"; help: its description.
        apply: (config, value) -> config; value is the option's argument, or "" for a flag.
        takes_value: whether the option has an argument (else it is a plain flag).
    """

    flag: str
    help: str
    apply: Callable[[Any, str], Any]
    takes_value: bool = True


def config_cli(cls: type[T], prefix: str, argv: Sequence[str], prog: str, summary: str,
               shortcuts: Sequence[Shortcut] = (), default_preset: str = "quick"
               ) -> tuple[T, bool]:
    """(config, --json given) from the command line ``argv`` (see the module docstring)."""
    first = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    first.add_argument("--preset", default=None)
    first.add_argument("--config", type=Path, default=None)
    first.add_argument("--json", action="store_true")
    for sc in shortcuts:
        if sc.takes_value:
            first.add_argument(sc.flag, default=None)
        else:
            first.add_argument(sc.flag, action="store_const", const="", default=None)
    known, rest = first.parse_known_args(list(argv))
    base = load_config(cls, prefix, known.preset, known.config, default_preset)
    for sc in shortcuts:
        value = getattr(known, sc.flag.lstrip("-").replace("-", "_"))
        if value is not None:
            base = sc.apply(base, value)
    names = ", ".join(preset_names(prefix))
    extra = "".join(f" {sc.flag} {sc.help};" for sc in shortcuts)
    description = (f"{summary} Start from --preset NAME ({names}; default {default_preset}) or "
                   f"--config "
                   f"FILE (YAML with the same fields); --json prints the result as JSON;{extra} "
                   f"any field below overrides the loaded value.")
    cfg = tyro.cli(cls, default=base, args=rest, prog=prog, description=description)
    return cfg, bool(known.json)
