"""Checks of command-line values that argparse's types do not express, as one-sentence errors.

They run after parsing, so a bad value ends as ``mgslam CMD: error: --seed: ...`` on one line with
exit code 2 (argparse's own errors print the usage too).
"""

from __future__ import annotations

from mgslam.errors import ConfigError

#: Largest seed: the run seeds NumPy's global generator, which takes 0 .. 2**32 - 1.
MAX_SEED = 2**32 - 1


def check_seed(seed: int, option: str = "--seed") -> int:
    """``seed`` when it lies in 0..:data:`MAX_SEED`, else a :class:`ConfigError` naming ``option``."""
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"{option}: must be a whole number from 0 to {MAX_SEED} (2^32 - 1), got {seed}")
    return seed


def check_at_least(value: int | None, option: str, minimum: int) -> int | None:
    """``value`` (``None`` passes) if it is >= ``minimum``, else a :class:`ConfigError` naming ``option``."""
    if value is not None and value < minimum:
        raise ConfigError(f"{option}: must be >= {minimum}, got {value}")
    return value
