"""Loads :mod:`mgslam._core` once and explains clearly when it is missing."""

from __future__ import annotations

from functools import cache
from types import ModuleType

from mgslam.errors import NativeCoreError


@cache
def core() -> ModuleType:
    """The native extension module; raises :class:`NativeCoreError` with the fix if it is absent."""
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
