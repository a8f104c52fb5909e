"""Named presets (YAML beside this file) loaded into the typed, validated config dataclasses.

A preset is a nested mapping whose keys are the dataclass's field names; unknown keys are an
error naming the key, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from tubeaug.errors import ConfigError

T = TypeVar("T")
PRESET_DIR = Path(__file__).resolve().parent


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, recursing into nested dataclass fields."""
    if not isinstance(data, dict):
        raise ConfigError(where or cls.__name__, f"expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        field = f"{where}.{key}" if where else key
        if key not in names:
            raise ConfigError(field, f"unknown field; valid fields: {', '.join(sorted(names))}")
        hint = hints[key]
        nested = _dataclass_of(hint)
        if nested is not None and isinstance(value, dict):
            kwargs[key] = from_dict(nested, value, field)
        elif _is_tuple(hint) and isinstance(value, list):
            kwargs[key] = tuple(value)
        elif hint is Path or _dataclass_of(hint) is None and "Path" in str(hint):
            kwargs[key] = Path(value) if value is not None else None
        else:
            kwargs[key] = value
    return cls(**kwargs)


def _dataclass_of(hint: Any) -> type | None:
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return hint
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        for arg in typing.get_args(hint):
            if dataclasses.is_dataclass(arg) and isinstance(arg, type):
                return arg
    return None


def _is_tuple(hint: Any) -> bool:
    return typing.get_origin(hint) is tuple


def preset_names(prefix: str) -> list[str]:
    """Names of the presets ``<prefix>_<name>.yaml`` shipped with the package."""
    return sorted(p.stem[len(prefix) + 1:] for p in PRESET_DIR.glob(f"{prefix}_*.yaml"))


def load_preset(cls: type[T], prefix: str, name: str) -> T:
    """The preset ``<prefix>_<name>.yaml`` as a ``cls``; ConfigError listing the presets."""
    path = PRESET_DIR / f"{prefix}_{name}.yaml"
    if not path.is_file():
        raise ConfigError("preset", f"unknown preset {name!r}; available: "
                                    f"{', '.join(preset_names(prefix))}")
    return from_dict(cls, yaml.safe_load(path.read_text()) or {}, "")
