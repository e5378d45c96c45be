"""Importing an optional dependency, with one sentence that says how to install it when missing."""

from __future__ import annotations

import importlib
from types import ModuleType


def missing_package(purpose: str, package: str, extra: str) -> str:
    """``"PURPOSE needs the optional package PACKAGE; install it with: pip install 'mgslam[EXTRA]'"``."""
    return f"{purpose} needs the optional package {package}; install it with: pip install 'mgslam[{extra}]'"


def import_optional(module: str, error: type[Exception], message: str) -> ModuleType:
    """The module named ``module``, or ``error(message)`` when it cannot be imported."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise error(message) from exc
