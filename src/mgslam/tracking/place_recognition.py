"""Place recognition over the tracker's keyframes: bag-of-words vectors in a keyframe database.

Every keyframe's ORB descriptors become a :class:`~mgslam.features.vocabulary.BowVector` once,
when it joins the map (:meth:`PlaceRecognition.add`); the
:class:`~mgslam.tracking.keyframe_database.KeyframeDatabase` indexes them. Relocalisation asks
for the keyframes that may show a lost frame (:meth:`relocalisation_candidates`), loop closing
for the older keyframes that may show the place a new keyframe shows (:meth:`loop_candidates`).
Culled keyframes leave the database on the next query that meets them. The covisibility graph
the candidate searches group by is the map's (:meth:`mgslam.tracking.map.Keyframe.best_covisible`).

The tracking thread adds and queries, the local-mapping thread queries loops: one lock
serialises the database.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np

from mgslam.config.loop import LoopConfig
from mgslam.features.vocabulary import BowVector, Vocabulary
from mgslam.features.vocabulary_file import default_vocabulary, load_vocabulary
from mgslam.tracking.keyframe_database import DatabaseHit, KeyframeDatabase
from mgslam.tracking.map import Keyframe, Map


def vocabulary_of(config: LoopConfig) -> Vocabulary:
    """The vocabulary ``config.vocabulary`` names, or the one shipped in the package."""
    return load_vocabulary(config.vocabulary) if config.vocabulary else default_vocabulary()


class PlaceRecognition:
    """The map's keyframes in a bag-of-words database.

    Args:
        world_map: the tracker's map (its keyframes and covisibility graph).
        vocabulary: the words; config: the candidate filters (``config.candidates``).
    """

    def __init__(self, world_map: Map, vocabulary: Vocabulary, config: LoopConfig) -> None:
        self.map = world_map
        self.vocabulary = vocabulary
        self.config = config
        self.database = KeyframeDatabase(vocabulary.n_words)
        self._lock = threading.Lock()

    def bow(self, descriptors: np.ndarray) -> BowVector:
        """The bag-of-words vector of N×32 uint8 ORB descriptors."""
        return self.vocabulary.bow(descriptors)

    def add(self, kf: Keyframe) -> BowVector:
        """Indexes a new keyframe (its vector computed here, once) and returns the vector."""
        bow = self.bow(kf.features.points.descriptors)
        with self._lock:
            self.database.add(kf.id, bow)
        return bow

    def __len__(self) -> int:
        with self._lock:
            return len(self.database)

    def _covisible(self, kf_id: int) -> Sequence[int]:
        kf = self.map.keyframes.get(kf_id)
        return () if kf is None or kf.bad else kf.best_covisible(self.config.candidates.group_size)

    def _live(self, hits: list[DatabaseHit]) -> list[Keyframe]:
        """The hits' keyframes that are still live; culled ones leave the database (lock held)."""
        out = []
        for hit in hits:
            kf = self.map.keyframes.get(hit.keyframe_id)
            if kf is None or kf.bad:
                self.database.remove(hit.keyframe_id)
            else:
                out.append(kf)
        return out

    def relocalisation_candidates(self, bow: BowVector, limit: int) -> list[Keyframe]:
        """Up to ``limit`` live keyframes that may show the place ``bow`` shows, best group first."""
        with self.map.lock, self._lock:
            hits = self.database.relocalization_candidates(
                bow, self._covisible, settings=self.config.candidates
            )
            return self._live(hits)[:limit]

    def loop_candidates(self, kf: Keyframe) -> list[Keyframe]:
        """Live keyframes at least ``min_keyframe_gap`` ids older than ``kf`` that may show its place
        (ORB-SLAM2's loop detection: its covisible keyframes excluded and setting the minimum score)."""
        with self.map.lock, self._lock:
            if kf.id not in self.database:
                return []
            hits = self.database.loop_candidates(
                kf.id, self._covisible, connected=kf.covisible, settings=self.config.candidates
            )
            return [c for c in self._live(hits) if c.id <= kf.id - self.config.min_keyframe_gap]
