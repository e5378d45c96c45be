"""Helpers shared by every config dataclass: documented fields, validation, dict/YAML round trip."""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from mgslam.errors import ConfigError

T = TypeVar("T")


def doc_field(default: Any = dataclasses.MISSING, doc: str = "", **kwargs) -> Any:
    """A dataclass field whose documentation lives in ``metadata['doc']``.

    Mutable defaults (configs nested in configs) are given as a zero-argument callable through
    ``default_factory=``.
    """
    metadata = {"doc": doc}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=metadata, **kwargs)
    return dataclasses.field(default=default, metadata=metadata, **kwargs)


def check(condition: bool, owner: str, name: str, message: str) -> None:
    """Raises :class:`ConfigError` naming ``owner.name`` when ``condition`` is false."""
    if not condition:
        raise ConfigError(f"config {owner}.{name}: {message}")


def config_to_dict(config: Any) -> dict:
    """Nested plain dict of a config dataclass (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            value = config_to_dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    origin = typing.get_origin(annotation)
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, dict):
            raise ConfigError(f"config {where}: expected a mapping, got {value!r}")
        return config_from_dict(annotation, value, where)
    if origin is tuple and isinstance(value, list):
        return tuple(value)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            if arg is type(None) and value is None:
                return None
        non_none = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _coerce(value, non_none[0], where) if len(non_none) == 1 else value
    if annotation is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def config_from_dict(cls: type[T], data: dict, where: str = "") -> T:
    """Builds ``cls`` from a nested dict; an unknown key is a :class:`ConfigError` naming it."""
    where = where or cls.__name__
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"config {where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
        )
    kwargs = {k: _coerce(v, hints[k], f"{where}.{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"config {where}: {exc}") from exc


def dump_yaml(config: Any) -> str:
    """YAML text of a resolved config; callers write it atomically (``mgslam.utils.atomic``)."""
    return yaml.safe_dump(config_to_dict(config), sort_keys=False)


def load_yaml(cls: type[T], path: str | Path) -> T:
    """Reads a config written from :func:`dump_yaml` (or a partial one: missing keys keep defaults)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc.__class__.__name__})") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return config_from_dict(cls, data, where=path.name)
