"""Frozen, documented configuration dataclasses and their YAML round trip.

One dataclass per component; each field carries ``metadata={"doc": ...}`` and is validated in
``__post_init__`` via :func:`check`. Components compose into :class:`~mgslam.config.slam.SlamConfig`.
"""

from mgslam.config.base import check, config_from_dict, config_to_dict, doc_field, dump_yaml, load_yaml

__all__ = ["check", "config_from_dict", "config_to_dict", "doc_field", "dump_yaml", "load_yaml"]
