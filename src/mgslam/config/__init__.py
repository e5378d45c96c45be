"""Frozen, documented configuration dataclasses and their YAML round trip.

One dataclass per component; each field is declared with :func:`doc_field` (its documentation and
its rule: type from the annotation, bounds, choices), checked by :func:`validate_fields` in
``__post_init__``, with cross-field conditions through :func:`check`. Components compose into
:class:`~mgslam.config.slam.SlamConfig`; a config file is a diff applied onto a named preset.
"""

from mgslam.config.base import (
    FieldError,
    apply_diff,
    check,
    config_from_dict,
    config_to_dict,
    doc_field,
    dump_yaml,
    load_yaml,
    validate_fields,
)

__all__ = [
    "FieldError",
    "apply_diff",
    "check",
    "config_from_dict",
    "config_to_dict",
    "doc_field",
    "dump_yaml",
    "load_yaml",
    "validate_fields",
]
