"""The error hierarchy. Every message names the file (or option) and says how to fix it.

Only :mod:`mgslam.cli` turns these into one line on stderr and exit code 2.
"""


class MgslamError(Exception):
    """Root of every error mgslam raises on purpose."""


class DatasetError(MgslamError):
    """A data set on disk is missing, malformed or inconsistent."""


class ConfigError(MgslamError):
    """A configuration value or file is invalid."""


class NativeCoreError(MgslamError):
    """The native extension ``mgslam._core`` is missing or was given bad arrays."""


class TrackingError(MgslamError):
    """Tracking could not proceed (for instance no map could be initialised)."""


class EvaluationError(MgslamError):
    """Inputs to an evaluation do not fit together (no associated timestamps, wrong shapes)."""


class OutputError(MgslamError):
    """An output cannot be written: a file where a folder should be, a read-only or full disk."""
