"""Named presets (YAML beside this file) and the one way configs are loaded: a preset or a YAML
file, then dotted overrides of any field from the command line.

A preset or config file is a nested mapping whose keys are the dataclass's field names; unknown
keys are an error naming the key (:func:`tubeaug.io.from_dict`), so a typo never silently falls
back to a default.

Inheritance: a file may say ``base: NAME`` (a preset of the same kind, e.g. ``base: quick`` in a
learn preset) or ``base: FILE.yaml`` (relative to the file that names it) and then only what
differs. Config sections (mappings whose field is a dataclass) merge key by key, so overriding
``run.train.epochs`` keeps the rest of ``run.train``; lists, scalars, ``null`` and mapping-valued
fields (an envelope's ``policies``) replace, and so does a tagged section whose override names
another ``kind`` (``tube_images: {kind: "true"}`` over ``{kind: mesh, world: ...}``).

Dotted overrides: :func:`apply_overrides` lays ``{"run.train.epochs": 10, ...}`` over a built
config by the same rules (a study condition's ``overrides`` of the study's run settings), each
path checked against the config's fields. Chains resolve recursively; a cycle, a missing base or
a base of another kind is a ConfigError naming the file.

:func:`config_cli` parses ``--preset NAME`` or ``--config FILE`` and ``--json``
with argparse, then every field of the dataclass as a dotted flag with tyro
(``--run.train.epochs 5``, ``--task.flight.wind.max-ratio 0.25``), the loaded values being the
defaults; ``tubeaug learn`` and ``tubeaug sweep`` both use it.
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import tyro
import yaml

from tubeaug.errors import ConfigError, require
from tubeaug.io import from_dict, to_jsonable

T = TypeVar("T")
PRESET_DIR = Path(__file__).resolve().parent
#: The key that names the file a preset or config file inherits from.
BASE_KEY = "base"
#: The field of a tagged section (e.g. ``tube_images: {kind: mesh, ...}``): an override that names
#: another kind replaces the section instead of merging into it.
TAG_KEY = "kind"


def preset_names(prefix: str) -> list[str]:
    """Names of the presets ``<prefix>_<name>.yaml`` shipped with the package."""
    return sorted(p.stem[len(prefix) + 1:] for p in PRESET_DIR.glob(f"{prefix}_*.yaml"))


def yaml_error_text(err: yaml.YAMLError) -> str:
    """A YAML parse error on one line: ``line L, column C: problem`` (without yaml's excerpt of
    the file and its caret line)."""
    if isinstance(err, yaml.MarkedYAMLError):
        mark = err.problem_mark or err.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = err.problem or err.context or "malformed"
        context = ""
        if err.context and err.problem:
            cmark = err.context_mark
            at = f" at line {cmark.line + 1}, column {cmark.column + 1}" if cmark else ""
            context = f" ({err.context}{at})"
        return f"{where}{problem}{context}"
    return " ".join(str(err).split())


def read_yaml_mapping(path: Path, field: str) -> dict[str, Any]:
    """The YAML file ``path`` as a mapping (empty file: no keys); ConfigError naming the file
    and, for a malformed one, the line, column and problem."""
    require(path.is_file(), field, f"no such file: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(field, f"{path} is not valid YAML: {yaml_error_text(err)}") from err
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(field, f"{path}: expected a mapping of fields, got "
                                 f"{type(data).__name__}")
    return data


def _section_type(hint: Any) -> Any:
    """The dataclass a field of type ``hint`` holds (also inside ``X | None``), else None."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        hint = options[0] if len(options) == 1 else None
    return hint if dataclasses.is_dataclass(hint) and isinstance(hint, type) else None


def merge(base: Mapping[str, Any], override: Mapping[str, Any], cls: Any = None
          ) -> dict[str, Any]:
    """``override`` laid over ``base``: a nested config section (a mapping on both sides) merges
    key by key, anything else (a list, a scalar, ``None``) replaces.

    Args:
        base: the inherited values.
        override: the values that win.
        cls: the dataclass both describe; a field of it whose type is not a dataclass (a
            ``dict[str, ...]`` such as an envelope's policies) is one value and replaces as a
            whole. None: every nested mapping merges.
    """
    hints = typing.get_type_hints(cls) if cls is not None else {}
    out = dict(base)
    for key, value in override.items():
        old = out.get(key)
        if isinstance(value, Mapping) and isinstance(old, Mapping):
            section = _section_type(hints[key]) if key in hints else None
            retagged = TAG_KEY in value and value[TAG_KEY] != old.get(TAG_KEY)
            if (cls is None or section is not None) and not retagged:
                out[key] = merge(old, value, section)
                continue
        out[key] = value
    return out


def _base_path(base: Any, path: Path, prefix: str, field: str) -> Path:
    """The file the ``base:`` value of the file ``path`` names: a preset of kind ``prefix``
    (a bare name) or a YAML file relative to ``path``'s folder."""
    if not isinstance(base, str) or not base:
        raise ConfigError(field, f"{path}: base must be a preset name or a YAML file, "
                                 f"got {base!r}")
    if base.endswith((".yaml", ".yml")) or "/" in base or "\\" in base:
        target = (path.parent / base).resolve()
        require(target.is_file(), field, f"{path}: base {base!r}: no such file: {target}")
        return target
    target = PRESET_DIR / f"{prefix}_{base}.yaml"
    require(target.is_file(), field, f"{path}: base {base!r}: unknown {prefix} preset; "
                                     f"available: {', '.join(preset_names(prefix))}")
    return target


def _check_kind(cls: type, prefix: str, path: Path, data: Mapping[str, Any], named_by: Path,
                field: str) -> None:
    """Refuse a base file ``path`` (named by ``named_by``) that is not a ``prefix`` config: a
    shipped preset of another kind, or top-level keys that are not fields of ``cls``."""
    kinds = {p.stem.split("_", 1)[0] for p in PRESET_DIR.glob("*_*.yaml")}
    kind = path.stem.split("_", 1)[0]
    if path.parent == PRESET_DIR and kind in kinds and kind != prefix:
        raise ConfigError(field, f"{named_by}: base {path.name} is a {kind} preset, not a "
                                 f"{prefix} one")
    names = {f.name for f in dataclasses.fields(cls)}
    foreign = sorted(str(k) for k in data if k not in names and k != BASE_KEY)
    require(not foreign, field, f"{named_by}: base {path} is not a {prefix} config: "
                                f"{', '.join(foreign)} not fields of {cls.__name__}")


def resolve_yaml(cls: type, prefix: str, path: Path, field: str = "config"
                 ) -> list[tuple[Path, dict[str, Any]]]:
    """The chain of ``path`` and the files it inherits from (``base:``), top first, each file's
    own mapping without its ``base`` key; ConfigError on a missing base, a cycle or a base of
    another kind, naming the file."""
    chain: list[tuple[Path, dict[str, Any]]] = []
    current = path
    while True:
        data = read_yaml_mapping(current, field)
        if chain:
            _check_kind(cls, prefix, current, data, chain[-1][0], field)
        base = data.pop(BASE_KEY, None)
        chain.append((current, data))
        if base is None:
            return chain
        target = _base_path(base, current, prefix, field)
        seen = [p.resolve() for p, _ in chain]
        if target.resolve() in seen:
            loop = " -> ".join(p.name for p, _ in chain[seen.index(target.resolve()):])
            raise ConfigError(field, f"{path}: base cycle: {loop} -> {target.name}")
        current = target


def _origin(chain: Sequence[tuple[Path, Mapping[str, Any]]], dotted: str) -> Path:
    """The first file of ``chain`` that sets the key ``dotted`` (a.b.c), else the top one."""
    for path, data in chain:
        node: Any = data
        for key in dotted.split("."):
            if not isinstance(node, Mapping) or key not in node:
                break
            node = node[key]
        else:
            return path
    return chain[0][0]


def load_yaml(cls: type[T], path: Path, field: str, prefix: str) -> T:
    """The YAML file ``path``, with the files it inherits from, as a ``cls``.

    Args:
        cls: the config dataclass.
        path: the file.
        field: the name errors carry ("config" or "preset").
        prefix: the kind of config (learn, sweep, study, envelope) whose presets a bare
            ``base: NAME`` names.

    Raises:
        ConfigError: naming the file and the reason: missing, malformed, a bad base, or a key
            that is not a field (its dotted path).
    """
    chain = resolve_yaml(cls, prefix, Path(path), field)
    data: dict[str, Any] = {}
    for _, own in reversed(chain):
        data = merge(data, own, cls)
    try:
        return from_dict(cls, data, "")
    except ConfigError as err:
        raise ConfigError(err.field, f"{err.reason} (in {_origin(chain, err.field)})") from err


def load_preset(cls: type[T], prefix: str, name: str) -> T:
    """The preset ``<prefix>_<name>.yaml`` as a ``cls``; ConfigError listing the presets."""
    path = PRESET_DIR / f"{prefix}_{name}.yaml"
    if not path.is_file():
        raise ConfigError("preset", f"unknown preset {name!r}; available: "
                                    f"{', '.join(preset_names(prefix))}")
    return load_yaml(cls, path, "preset", prefix)


def load_config(cls: type[T], prefix: str, preset: str | None = None,
                config: Path | None = None, default_preset: str = "quick") -> T:
    """A preset (default ``default_preset``) or a YAML file with the same fields."""
    require(preset is None or config is None, "config",
            "give a preset or a config file, not both")
    if config is not None:
        return load_yaml(cls, Path(config), "config", prefix)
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


def _dotted_field(cls: Any, path: str, where: str) -> None:
    """Refuse a dotted path ``path`` (``a.b.c``) that names no field of the dataclass ``cls``:
    every part but the last must be a config section (a dataclass field)."""
    node: Any = cls
    parts = path.split(".")
    for i, part in enumerate(parts):
        names = sorted(f.name for f in dataclasses.fields(node))
        if part not in names:
            raise ConfigError(f"{where}.{path}", f"unknown field {part!r}; valid fields"
                                                 f"{' of ' + '.'.join(parts[:i]) if i else ''}: "
                                                 f"{', '.join(names)}")
        if i < len(parts) - 1:
            section = _section_type(typing.get_type_hints(node)[part])
            require(section is not None, f"{where}.{path}",
                    f"{'.'.join(parts[:i + 1])} is a value, not a section with fields")
            node = section


def nest_dotted(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``{"a.b": 1, "a.c": 2}`` as ``{"a": {"b": 1, "c": 2}}``; a later path inside an earlier
    one's mapping value sets a key of it (``{"a": {...}, "a.b": 1}``)."""
    out: dict[str, Any] = {}
    for path, value in overrides.items():
        *heads, last = path.split(".")
        node = out
        for head in heads:
            child = node.get(head)
            node[head] = child = dict(child) if isinstance(child, Mapping) else {}
            node = child
        node[last] = value
    return out


def apply_overrides(cfg: T, overrides: Mapping[str, Any], where: str) -> T:
    """``cfg`` with the dotted overrides ``{"run.train.epochs": 10, "method": ...}`` laid over
    it as a preset's own keys are over its base's (:func:`merge`: a section given as a mapping
    merges key by key, anything else replaces), then built and validated again.

    Args:
        cfg: a frozen config dataclass.
        overrides: dotted field paths of ``cfg`` and their values (YAML/JSON types).
        where: what holds the overrides, for errors (e.g. ``condition X.overrides``).

    Raises:
        ConfigError: a path that names no field (``where.path``, listing the valid ones), or a
            value the field refuses.
    """
    cls = type(cfg)
    for path in overrides:
        require(isinstance(path, str) and path != "", where, f"bad override key {path!r}")
        _dotted_field(cls, path, where)
    data = merge(to_jsonable(cfg), nest_dotted(overrides), cls)
    try:
        return from_dict(cls, data, "")
    except ConfigError as err:
        raise ConfigError(f"{where}.{err.field}", err.reason) from err
