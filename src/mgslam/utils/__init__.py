"""Small helpers without domain knowledge: atomic file writes, timers, seeding."""

from mgslam.utils.atomic import atomic_write, atomic_write_bytes, atomic_write_text
from mgslam.utils.timing import StageTimer

__all__ = ["StageTimer", "atomic_write", "atomic_write_bytes", "atomic_write_text"]
