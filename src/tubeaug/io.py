"""Files that survive a crash, and frozen dataclasses as strict JSON: the one place for both.

Atomic writes: :func:`atomic_path` yields a temporary path beside the target,
``.<name>.tmp-<host>-<pid>`` (two writers never share one, even on two machines writing into a
shared folder, as a retried sweep job and the attempt it replaces may); when the block exits
normally the file is flushed to disk and renamed over the target (a rename is atomic on POSIX
file systems), otherwise it is deleted. Readers therefore see either the previous file or the
complete new one, never half of one. :func:`atomic_dir` does the same for a whole folder (a
temporary sibling folder, every file fsynced, renamed over the old folder). Every writer of the
project (JSON records, policies and checkpoints, ONNX files, figures, videos, arrays, exported
datasets, reconstruction stages) goes through them.

JSON of dataclasses: :func:`to_jsonable` turns (nested) dataclasses, Enums, paths, tuples and
numpy values into JSON types, non-finite floats (NaN, +-inf) into ``None``; :func:`dumps`
writes them as strict JSON (``null``, never the ``NaN`` tokens that jq, browsers and most
non-Python parsers reject). :func:`from_dict` builds a dataclass back from such a mapping,
following the field types (nested dataclasses, ``X | None``, tuples, lists, dicts with Enum keys,
Enums, paths; ``null`` where the type is ``float`` becomes NaN, where it is ``float | None`` it
stays ``None``) and rejecting unknown keys with a :class:`~tubeaug.errors.ConfigError` that names
the key, so a typo or a record of another schema never falls back to defaults silently (a
nested class's own validation error is renamed to the whole dotted path, e.g. ``degrade.holes``
read at ``task.world.degrade`` becomes ``task.world.degrade.holes``; a mapping where the type
allows one dataclass among other types is that dataclass); a class
whose layout changed converts the old keys first (its ``upgrade_fields``, see ``UPGRADE_HOOK``). The
same function loads YAML presets (:mod:`tubeaug.configs`). :func:`read_json` also reads the files
written before JSON was strict (their ``NaN`` tokens parse as NaN).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import json
import math
import os
import shutil
import socket
import types
import typing
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from tubeaug.errors import ConfigError

T = TypeVar("T")
#: A dataclass whose stored layout changed has a static method of this name, ``(mapping) ->
#: mapping``, that :func:`from_dict` applies first: it turns the old keys into the new ones.
UPGRADE_HOOK = "upgrade_fields"


def _tmp_name(target: Path, kind: str) -> Path:
    """``.<name>.<kind>-<host>-<pid>`` beside ``target``: unique per writer, even across hosts."""
    return target.with_name(f".{target.name}.{kind}-{socket.gethostname()}-{os.getpid()}")


def _fsync_dir(folder: Path) -> None:
    """fsync a folder, so that renames inside it reach the disk."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_tree(folder: Path) -> None:
    """fsync every file and folder under ``folder`` (itself included)."""
    for root, _, files in os.walk(folder):
        for name in files:
            file = Path(root) / name
            if not file.is_symlink():
                with open(file, "rb") as fh:
                    os.fsync(fh.fileno())
        _fsync_dir(Path(root))


def _remove(path: Path) -> None:
    """Delete a file, link or folder tree at ``path`` if there is one."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists() or path.is_symlink():
        path.unlink()


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path to write ``path`` through; renamed over it when the block succeeds.

    The parent folder is created if needed. Stale temporary files of a killed writer are left
    for the next writer of the same name to overwrite (their names carry the writer's host and
    pid).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(target, "tmp")
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
        _fsync_dir(target.parent)  # the rename itself reaches the disk
    finally:
        if tmp.exists():
            tmp.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """An empty temporary folder beside ``path`` to fill; it replaces ``path`` when the block
    succeeds.

    The folder ``.<name>.tmp-<host>-<pid>`` is created beside ``path`` (parents made; a stale one
    of the same writer is removed first). On success every file in it is fsynced, an existing
    folder at ``path`` is renamed aside (``.<name>.old-<host>-<pid>``), the new folder renamed
    onto ``path``, the parent folder fsynced and the old folder deleted. On an exception the
    temporary folder is deleted and ``path`` is left as it was. Readers see the old folder or
    the complete new one; between the two renames there is an instant without either.

    Raises:
        ConfigError: ``path`` exists and is not a folder (field: the path).
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise ConfigError(str(target), "exists and is not a folder")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(target, "tmp")
    _remove(tmp)
    tmp.mkdir()
    try:
        yield tmp
        _fsync_tree(tmp)
        old = _tmp_name(target, "old")
        _remove(old)
        if target.exists():
            os.replace(target, old)
        os.replace(tmp, target)
        _fsync_dir(target.parent)
        _remove(old)
    finally:
        _remove(tmp)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def copy_records(src: str | Path, dest: str | Path, names: Iterable[str | Path]) -> list[Path]:
    """Copy the files ``src/<name>`` that exist to ``dest/<name>`` (atomically, folders made);
    returns the names copied. An archive of a run's small records (no datasets)."""
    copied = []
    for name in names:
        if (Path(src) / name).is_file():
            atomic_write_bytes(Path(dest) / name, (Path(src) / name).read_bytes())
            copied.append(Path(name))
    return copied


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def to_jsonable(obj: Any, *, strict: bool = True) -> Any:
    """JSON types for dataclasses (recursively), Enums (their value), paths (str), tuples and
    sets (lists), numpy scalars and arrays (Python numbers, nested lists).

    Args:
        obj: the value to convert.
        strict: non-finite floats (NaN, +-inf) become ``None``, so that the result is strict
            JSON; False keeps them as floats (plain values to show, not to write).
    """
    def conv(value: Any) -> Any:
        return to_jsonable(value, strict=strict)

    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: conv(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return conv(obj.value)
    if isinstance(obj, Mapping):
        return {str(conv(k)): conv(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [conv(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, np.ndarray):
        return conv(obj.tolist())
    if isinstance(obj, np.generic):
        return conv(obj.item())
    if strict and isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def dumps(obj: Any, *, indent: int | None = 2, sort_keys: bool = True) -> str:
    """Strict JSON of ``obj`` (see :func:`to_jsonable`; NaN and inf as ``null``).

    Args:
        obj: a dataclass or JSON-able value.
        indent: spaces per level; None: one line (what every ``--json`` of the CLI prints).
        sort_keys: keys in sorted order (False: in the mapping's order).
    """
    return json.dumps(to_jsonable(obj), indent=indent, sort_keys=sort_keys, allow_nan=False)


def write_json(path: str | Path, obj: Any, *, indent: int | None = 2,
               sort_keys: bool = True) -> Path:
    """Write ``obj`` (a dataclass or JSON-able value) as strict JSON (:func:`dumps`) and a
    newline to ``path`` atomically; returns the path."""
    return atomic_write_text(path, dumps(obj, indent=indent, sort_keys=sort_keys) + "\n")


def read_json(path: str | Path, cls: type[T]) -> T:
    """The dataclass ``cls`` stored at ``path`` by :func:`write_json`.

    Raises:
        ConfigError: missing or unreadable file, invalid JSON, or content that does not fit
            ``cls`` (unknown or mistyped keys), naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "file does not exist")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ConfigError(str(path), f"is not readable JSON ({err})") from err
    return from_dict(cls, data, str(path))


def from_dict(cls: type[T], data: Any, where: str = "") -> T:
    """Build dataclass ``cls`` from the mapping ``data``, converting values by the field types.

    Raises:
        ConfigError: ``data`` is not a mapping, has a key that is not a field of ``cls``
            (naming it and the valid ones), or a value of the wrong kind.
    """
    if not (dataclasses.is_dataclass(cls) and isinstance(cls, type)):
        raise TypeError(f"{cls!r} is not a dataclass")
    if not isinstance(data, Mapping):
        raise ConfigError(where or cls.__name__,
                          f"expected a mapping, got {type(data).__name__}")
    upgrade = getattr(cls, UPGRADE_HOOK, None)
    if upgrade is not None:  # a layout written before the class changed, converted on read
        data = upgrade(data)
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        field = f"{where}.{key}" if where else str(key)
        if key not in names:
            raise ConfigError(field, f"unknown field; valid fields: {', '.join(sorted(names))}")
        kwargs[key] = _convert(hints[key], value, field)
    try:
        return cls(**kwargs)
    except TypeError as err:  # a required field is missing
        raise ConfigError(where or cls.__name__, str(err)) from err
    except ConfigError as err:  # a nested class names its field alone: give the whole path
        last = err.field.rsplit(".", 1)[-1]
        if where and last in names and err.field != f"{where}.{last}":
            raise ConfigError(f"{where}.{last}", err.reason) from err
        raise


def _convert(hint: Any, value: Any, where: str) -> Any:
    """``value`` converted to the type ``hint`` (JSON/YAML types in, field types out)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if isinstance(hint, types.UnionType) or origin is typing.Union:
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        sections = [a for a in options if dataclasses.is_dataclass(a) and isinstance(a, type)]
        if len(options) == 1 or (isinstance(value, Mapping) and len(sections) == 1):
            # a mapping is the one dataclass option's, whose errors name the field
            return _convert(sections[0] if len(sections) == 1 else options[0], value, where)
        for option in options:  # the first option the value fits
            try:
                return _convert(option, value, where)
            except (ConfigError, TypeError, ValueError):
                continue
        raise ConfigError(where, f"{value!r} fits none of {hint}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(where, f"must be one of {', '.join(map(repr, args))}, "
                                     f"got {value!r}")
        return value
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return from_dict(hint, value, where)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            valid = ", ".join(repr(m.value) for m in hint)
            raise ConfigError(where, f"unknown value {value!r}; valid: {valid}") from None
    if hint is Path:
        return None if value is None else Path(value)
    if origin in (tuple, list):
        if not isinstance(value, list | tuple):
            if origin is tuple:  # a scalar stays as given: the dataclass validates it
                return value
            raise ConfigError(where, f"expected a list, got {type(value).__name__}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(where, f"needs {len(args)} values, got {len(value)}")
            items = [_convert(a, v, f"{where}[{i}]") for i, (a, v) in
                     enumerate(zip(args, value, strict=True))]
        else:
            item = args[0] if args else Any
            items = [_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin in (dict, Mapping) or origin is typing.get_origin(Mapping[str, int]):
        if not isinstance(value, Mapping):
            raise ConfigError(where, f"expected a mapping, got {type(value).__name__}")
        key_t, val_t = args if args else (Any, Any)
        return {_convert(key_t, k, f"{where}.{k}"): _convert(val_t, v, f"{where}.{k}")
                for k, v in value.items()}
    if hint is float and value is None:  # strict JSON's null for NaN (see to_jsonable)
        return math.nan
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value
