"""Helpers shared by every config dataclass: documented fields with declarative rules, validation,
and the dict / YAML round trip (a file is a diff applied onto a base config, usually a preset)."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from mgslam.config.rules import field_problem, optional_inner, tuple_shape
from mgslam.config.yaml_text import read_yaml_mapping
from mgslam.errors import ConfigError

T = TypeVar("T")


class FieldError(ConfigError):
    """A :class:`ConfigError` about one field; keeps its name and problem so that a loader can name
    the file and the key path instead of the class."""

    def __init__(self, owner: str, name: str, problem: str) -> None:
        super().__init__(f"config {owner}.{name}: {problem}")
        self.name = name
        self.problem = problem


def doc_field(
    default: Any = dataclasses.MISSING,
    doc: str = "",
    *,
    ge: Any = None,
    gt: Any = None,
    le: Any = None,
    lt: Any = None,
    choices: typing.Iterable | None = None,
    **kwargs,
) -> Any:
    """A dataclass field whose documentation lives in ``metadata['doc']`` and whose rule is declared.

    The type comes from the annotation; ``ge`` / ``gt`` / ``le`` / ``lt`` bound the value (each
    element of a tuple) and ``choices`` lists the allowed values. :func:`validate_fields` (called
    first in ``__post_init__``) and the YAML loader apply the rule. Mutable defaults (configs nested
    in configs) are given as a zero-argument callable through ``default_factory=``.
    """
    metadata = {"doc": doc}
    rules = {"ge": ge, "gt": gt, "le": le, "lt": lt, "choices": None if choices is None else tuple(choices)}
    metadata.update({k: v for k, v in rules.items() if v is not None})
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=metadata, **kwargs)
    return dataclasses.field(default=default, metadata=metadata, **kwargs)


def check(condition: bool, owner: str, name: str, message: str) -> None:
    """Raises a :class:`FieldError` (a :class:`ConfigError`) naming ``owner.name`` unless ``condition``."""
    if not condition:
        raise FieldError(owner, name, message)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def validate_fields(config: Any) -> None:
    """Checks every non-nested field of a config instance against its declared type and rule.

    Raises:
        ConfigError: naming the class and the field, ``must be an integer >= 1, got 'lots'``.
    """
    hints = _hints(type(config))
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if not dataclasses.is_dataclass(value):
            problem = field_problem(value, hints[f.name], f)
            check(problem is None, type(config).__name__, f.name, problem or "")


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


def _located(source: str, keys: list[str], problem: str) -> ConfigError:
    return ConfigError(f"{source}: {'.'.join(keys)}: {problem}" if keys else f"{source}: {problem}")


def _plain(value: Any, annotation: Any) -> Any:
    """A YAML value in the annotated representation: lists become tuples, integers become floats."""
    annotation = optional_inner(annotation) or annotation
    shape = tuple_shape(annotation)
    if shape is not None and isinstance(value, list):
        return tuple(_plain(v, shape[0]) for v in value)
    if annotation is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _apply(base: T, data: Any, source: str, keys: list[str]) -> T:
    if not isinstance(data, dict):
        raise _located(source, keys, f"must be a mapping of {type(base).__name__} keys, got {data!r:.60}")
    fields = {f.name: f for f in dataclasses.fields(base)}
    unknown = sorted(str(k) for k in set(data) - set(fields))
    if unknown:
        close = [
            m
            for k in unknown
            for m in ([f for f in fields if f.startswith(k)][:3] or difflib.get_close_matches(k, fields, n=1))
        ]
        hint = f"did you mean {', '.join(close)}?" if close else f"known: {', '.join(fields)}"
        raise _located(source, keys, f"unknown key(s) {', '.join(unknown)}; {hint}")
    hints = _hints(type(base))
    changes = {}
    for name, value in data.items():
        current = getattr(base, name)
        if dataclasses.is_dataclass(current):
            changes[name] = _apply(current, value, source, [*keys, name])
            continue
        value = _plain(value, hints[name])
        problem = field_problem(value, hints[name], fields[name])
        if problem is not None:
            raise _located(source, [*keys, name], problem)
        changes[name] = value
    try:
        return dataclasses.replace(base, **changes)
    except FieldError as exc:
        raise _located(source, [*keys, exc.name], exc.problem) from exc
    except ConfigError as exc:
        raise _located(source, keys, str(exc)) from exc


def apply_diff(base: T, data: dict, source: str) -> T:
    """``base`` with the values of the nested dict ``data`` put in: a diff, keys it omits keep
    ``base``'s values at every depth (``{"mapping": {"iters_per_keyframe": 60}}`` changes one field).

    Args:
        base: the config the diff applies to (a preset).
        data: nested plain dict, as read from YAML.
        source: names the origin in errors (the file path).

    Raises:
        ConfigError: ``<source>: mapping.iters_per_keyframe: must be an integer >= 0, got 'lots'``,
            or an unknown key, naming the key path.
    """
    return _apply(base, data, source, [])


def config_from_dict(cls: type[T], data: dict, where: str = "") -> T:
    """Builds ``cls`` from a nested dict applied onto ``cls()``; errors name ``where`` and the key."""
    return apply_diff(cls(), data, where or cls.__name__)


def dump_yaml(config: Any) -> str:
    """YAML text of a resolved config; callers write it atomically (``mgslam.utils.atomic``)."""
    return yaml.safe_dump(config_to_dict(config), sort_keys=False)


def load_yaml(cls: type[T], path: str | Path, base: T | None = None) -> T:
    """Reads a config file as a diff onto ``base`` (default ``cls()``); a file of :func:`dump_yaml`
    gives back the config it was written from.

    Raises:
        ConfigError: one sentence naming the file (and line or key path).
    """
    data = read_yaml_mapping(path)
    return apply_diff(base if base is not None else cls(), data, str(path))
