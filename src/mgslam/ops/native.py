"""Loads :mod:`mgslam._core` once and explains clearly when it is missing."""

from __future__ import annotations

import importlib.util
import os
import sys
from functools import cache
from types import ModuleType

from mgslam.errors import NativeCoreError

#: Environment variable naming another build of the extension to load instead of the installed one
#: (``make sanitize`` points it at the ASan/UBSan build in build/sanitize).
CORE_PATH_VARIABLE = "MGSLAM_CORE_PATH"


def _load_from(path: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location("mgslam._core", path)
    if spec is None or spec.loader is None or not os.path.isfile(path):
        raise NativeCoreError(f"{CORE_PATH_VARIABLE}={path}: no native core extension at that path")
    module = importlib.util.module_from_spec(spec)
    sys.modules["mgslam._core"] = module
    spec.loader.exec_module(module)
    return module


@cache
def core() -> ModuleType:
    """The native extension module; raises :class:`NativeCoreError` with the fix if it is absent."""
    override = os.environ.get(CORE_PATH_VARIABLE)
    if override:
        return _load_from(override)
    try:
        from mgslam import _core
    except ImportError as exc:  # pragma: no cover - exercised only on a broken install
        raise NativeCoreError(
            f"the native core mgslam._core is not built ({exc}); run `make setup` "
            "(or `pip install -e . --no-build-isolation`) in the repository"
        ) from exc
    return _core


def build_info() -> dict[str, str]:
    """What the native core was compiled with (SIMD baseline, OpenMP, compiler)."""
    return dict(core().build_info())
