"""L3: RGB-D sequence loaders (TUM, Replica, ScanNet, ICL-NUIM, the shared layout) and synthetic scenes.

``open_sequence(path)`` detects the layout and returns a lazy, indexable, sized
:class:`~mgslam.datasets.base.Sequence` of :class:`~mgslam.types.Frame`.
"""

from mgslam.datasets.base import Sequence
from mgslam.datasets.detect import FORMATS, detect_format, open_sequence

__all__ = ["FORMATS", "Sequence", "detect_format", "open_sequence"]
