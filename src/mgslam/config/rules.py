"""Declarative per-field rules of the config dataclasses: type (from the annotation), bounds, choices.

A field declares its rule where it is declared, ``doc_field(150, "doc", ge=1)``; :func:`field_problem`
checks one value against it (:func:`mgslam.config.base.validate_fields` applies it to every field of
an instance). Types come from the annotation: ``int`` (not bool, not 1.5),
``float`` (an int is accepted, NaN is not), ``bool`` (only true / false: the string ``'no'`` is
refused), ``str``, ``X | None``, ``tuple[X, ...]`` and ``tuple[X, X, X]`` (bounds apply to each
element). Other annotations are not type-checked (bounds and choices still apply).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from typing import Any

#: Rule keywords of :func:`mgslam.config.doc_field`, stored in the field's metadata.
RULE_KEYS = ("ge", "gt", "le", "lt", "choices")


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and not math.isnan(value)


_SCALARS: dict[Any, tuple[str, Any]] = {
    int: ("an integer", _is_int),
    float: ("a number", _is_number),
    bool: ("true or false", lambda v: isinstance(v, bool)),
    str: ("a string", lambda v: isinstance(v, str)),
}


def optional_inner(annotation: Any) -> Any | None:
    """``X`` of an ``X | None`` annotation, else None."""
    if typing.get_origin(annotation) not in (typing.Union, types.UnionType):
        return None
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return args[0] if len(args) == 1 and len(typing.get_args(annotation)) == 2 else None


def tuple_shape(annotation: Any) -> tuple[Any, int | None] | None:
    """(element type, length or None for ``tuple[X, ...]``) of a homogeneous tuple annotation."""
    if typing.get_origin(annotation) is not tuple:
        return None
    args = typing.get_args(annotation)
    if len(args) == 2 and args[1] is Ellipsis:
        return args[0], None
    if args and all(a == args[0] for a in args):
        return args[0], len(args)
    return None


def _bounds_text(rules: dict) -> str:
    low = next(((k, rules[k]) for k in ("ge", "gt") if rules.get(k) is not None), None)
    high = next(((k, rules[k]) for k in ("le", "lt") if rules.get(k) is not None), None)
    if low and high:
        return f" in {'[' if low[0] == 'ge' else '('}{low[1]}, {high[1]}{']' if high[0] == 'le' else ')'}"
    words = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}
    bound = low or high
    return f" {words[bound[0]]} {bound[1]}" if bound else ""


def describe(annotation: Any, rules: dict) -> str:
    """What a valid value is, in words: ``an integer >= 1``, ``one of 'edlines', 'lsd'``."""
    inner = optional_inner(annotation)
    if inner is not None:
        return f"null or {describe(inner, rules)}"
    shape = tuple_shape(annotation)
    if shape is not None:
        element, length = shape
        noun = describe(element, rules)
        return f"a list of {length if length is not None else 'any number of'} values, each {noun}"
    if rules.get("choices") is not None:
        return "one of " + ", ".join(repr(c) for c in rules["choices"])
    noun = _SCALARS.get(annotation, ("a value", None))[0]
    return noun + _bounds_text(rules)


def _within(value: Any, rules: dict) -> bool:
    choices = rules.get("choices")
    if choices is not None and value not in choices:
        return False
    checks = (
        ("ge", lambda b: value >= b),
        ("gt", lambda b: value > b),
        ("le", lambda b: value <= b),
        ("lt", lambda b: value < b),
    )
    try:
        return all(test(rules[key]) for key, test in checks if rules.get(key) is not None)
    except TypeError:
        return False


def is_valid(value: Any, annotation: Any, rules: dict) -> bool:
    """Whether ``value`` has the annotated type and meets the bounds and choices."""
    inner = optional_inner(annotation)
    if inner is not None:
        return value is None or is_valid(value, inner, rules)
    shape = tuple_shape(annotation)
    if shape is not None:
        element, length = shape
        return (
            isinstance(value, tuple | list)
            and (length is None or len(value) == length)
            and all(is_valid(v, element, rules) for v in value)
        )
    type_test = _SCALARS.get(annotation, (None, None))[1]
    if type_test is not None and not type_test(value):
        return False
    return _within(value, rules)


def field_rules(f: dataclasses.Field) -> dict:
    """The rule keywords a field was declared with."""
    return {k: f.metadata[k] for k in RULE_KEYS if k in f.metadata}


def field_problem(value: Any, annotation: Any, f: dataclasses.Field) -> str | None:
    """``must be an integer >= 1, got 'lots'`` when ``value`` breaks the field's rule, else None."""
    rules = field_rules(f)
    if is_valid(value, annotation, rules):
        return None
    return f"must be {describe(annotation, rules)}, got {value!r}"
