"""Reading a YAML config file into a plain mapping, every failure one sentence naming the file and line.

The loader is PyYAML's safe loader (no Python objects are ever constructed) with two changes: a
scalar whose tag cannot be converted (``!!float 481,2``) is a located error instead of a bare
``ValueError``, and exponent floats without a dot (``1e-3``, YAML 1.2) are numbers, not strings.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from mgslam.errors import ConfigError

_TAG = "tag:yaml.org,2002:"


class _Loader(yaml.SafeLoader):
    """Safe loader whose scalar conversions fail with a position."""


def _located(constructor):
    def construct(loader: yaml.SafeLoader, node: yaml.Node):
        try:
            return constructor(loader, node)
        except (ValueError, TypeError, OverflowError) as exc:
            kind = node.tag.removeprefix(_TAG)
            raise yaml.constructor.ConstructorError(
                None, None, f"!!{kind} {node.value!r} is not a valid {kind} ({exc})", node.start_mark
            ) from exc

    return construct


for _kind in ("int", "float", "bool", "timestamp", "binary"):
    _Loader.add_constructor(_TAG + _kind, _located(yaml.SafeLoader.yaml_constructors[_TAG + _kind]))
_Loader.add_implicit_resolver(
    _TAG + "float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789")
)


def read_yaml_mapping(path: str | Path) -> dict:
    """The top-level mapping of the YAML file at ``path`` (an empty file is an empty mapping).

    Raises:
        ConfigError: the file is missing or unreadable, not UTF-8, not valid YAML (with its line), or
            its top level is not a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file ({exc.strerror})") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ConfigError(
            f"{path}: line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        ) from exc
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = " ".join(str(p) for p in (exc.context, exc.problem) if p)
        raise ConfigError(f"{path}: {where}not valid YAML ({problem})") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of config keys at the top level, got {data!r:.60}")
    return data
