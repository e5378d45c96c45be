"""A keyframe database for place recognition: an inverted index from words to keyframes.

Each keyframe is stored with its :class:`~mgslam.features.vocabulary.BowVector`. A query scores
every keyframe sharing at least one word with the query vector, DBoW2's L1 score
``sum_w min(q_w, v_w)``, touching only the postings of the query's words: the index is a
word-sorted array of ``(keyframe slot, weight)`` postings (CSR) plus a small second one of the
keyframes added since the last merge; removal marks the keyframe's slot dead until the next
merge. The scoring loop is native (:func:`mgslam.ops.vocabulary.bow_index_scores`).

The candidate searches follow ORB-SLAM2 (``KeyFrameDatabase::DetectLoopCandidates`` /
``DetectRelocalizationCandidates``): keep keyframes with more than ``min_common_ratio`` of the
best candidate's shared-word count, score each with its best covisible keyframes (a group), keep
the best keyframe of every group scoring above ``group_ratio`` of the best group. For loops the
query's covisible keyframes are excluded and the lowest score between the query and them is the
minimum score a candidate must reach. The covisibility graph is an argument: a callable that
gives a keyframe's best covisible keyframe ids (the caller owns the graph).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from mgslam.config.loop import CandidateConfig
from mgslam.errors import TrackingError
from mgslam.features.vocabulary import BowVector, bow_score
from mgslam.ops.vocabulary import bow_index_scores

#: A keyframe's best covisible keyframe ids, strongest first (``Map``'s graph, or a dict's ``get``;
#: None counts as none).
Covisibility = Callable[[int], Sequence[int]]


@dataclass(frozen=True)
class DatabaseHit:
    """One keyframe a query found.

    Attributes:
        keyframe_id: the keyframe.
        score: its L1 score against the query, in [0, 1].
        common_words: words it shares with the query.
        group_score: for the candidate searches, the accumulated score of its covisibility group
            (its own score in :meth:`KeyframeDatabase.query`).
    """

    keyframe_id: int
    score: float
    common_words: int
    group_score: float


class KeyframeDatabase:
    """Inverted index of keyframes' bag-of-words vectors. Not thread-safe: one owner (a lock outside).

    Args:
        n_words: the vocabulary's word count (word ids are checked against it).
        merge_every: keyframes added (or removed) before the postings are re-sorted into the index.
    """

    def __init__(self, n_words: int, *, merge_every: int = 16) -> None:
        if n_words < 1 or merge_every < 1:
            raise TrackingError(
                f"keyframe database: need n_words >= 1 and merge_every >= 1, got {n_words}, {merge_every}"
            )
        self.n_words = int(n_words)
        self.merge_every = int(merge_every)
        self._bows: dict[int, BowVector] = {}
        self._slot_of: dict[int, int] = {}
        self._slot_ids: list[int] = []
        self._slot_id_array = np.zeros(0, np.int64)  # the same ids as an array
        self._alive = np.zeros(0, bool)
        self._pending: list[int] = []  # slots added since the last merge
        self._dirty = 0  # changes since the last merge (adds and removals)
        empty = (np.zeros(self.n_words + 1, np.int64), np.zeros(0, np.int32), np.zeros(0, np.float64))
        self._main = empty  # CSR postings of the merged keyframes: start W+1, slot P, weight P
        self._pending_index: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self._bows)

    def __contains__(self, keyframe_id: int) -> bool:
        return keyframe_id in self._bows

    def bow(self, keyframe_id: int) -> BowVector:
        """The stored vector of a keyframe."""
        if keyframe_id not in self._bows:
            raise TrackingError(f"keyframe database: keyframe {keyframe_id} is not in the database")
        return self._bows[keyframe_id]

    def add(self, keyframe_id: int, bow: BowVector) -> None:
        """Adds a keyframe (replacing it when it is already there)."""
        words = np.asarray(bow.word_ids)
        if words.size and (words.min() < 0 or words.max() >= self.n_words):
            raise TrackingError(
                f"keyframe database: keyframe {keyframe_id} has word ids outside 0 .. {self.n_words - 1} "
                "(a vector from another vocabulary?)"
            )
        if keyframe_id in self._bows:
            self.remove(keyframe_id)
        slot = len(self._slot_ids)
        self._slot_ids.append(int(keyframe_id))
        self._slot_id_array = np.r_[self._slot_id_array, int(keyframe_id)]
        self._slot_of[keyframe_id] = slot
        self._alive = np.r_[self._alive, True]
        self._bows[keyframe_id] = bow
        self._pending.append(slot)
        self._pending_index = None
        self._changed()

    def remove(self, keyframe_id: int) -> None:
        """Removes a keyframe (culled or merged); unknown ids are ignored."""
        if keyframe_id not in self._bows:
            return
        slot = self._slot_of.pop(keyframe_id)
        del self._bows[keyframe_id]
        self._alive[slot] = False
        if slot in self._pending:
            self._pending.remove(slot)
            self._pending_index = None
        self._changed()

    def _changed(self) -> None:
        self._dirty += 1
        if self._dirty >= self.merge_every:
            self._merge()

    def _merge(self) -> None:
        """Re-sorts the live postings into the main index and renumbers the slots densely."""
        ids = list(self._bows)
        self._main = self._index([self._bows[i] for i in ids], np.arange(len(ids), dtype=np.int32))
        self._slot_ids = ids
        self._slot_id_array = np.array(ids, np.int64)
        self._slot_of = {kf: s for s, kf in enumerate(ids)}
        self._alive = np.ones(len(ids), bool)
        self._pending = []
        self._pending_index = None
        self._dirty = 0

    def _index(self, bows: list[BowVector], slots: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CSR postings ``(start W+1, slot P, weight P)`` of ``bows`` (document i has slot ``slots[i]``)."""
        counts = np.array([len(b) for b in bows], np.int64)
        words = np.concatenate([b.word_ids for b in bows] or [np.zeros(0, np.int32)]).astype(np.int64)
        weights = np.concatenate([b.weights for b in bows] or [np.zeros(0)])
        order = np.argsort(words, kind="stable")
        start = np.searchsorted(words[order], np.arange(self.n_words + 1)).astype(np.int64)
        return start, np.repeat(slots.astype(np.int32), counts)[order], weights[order]

    def _score_all(self, bow: BowVector) -> tuple[np.ndarray, np.ndarray]:
        """Per slot: the L1 score against ``bow`` and the shared-word count (dead slots: 0)."""
        n_slots = len(self._slot_ids)
        words = np.asarray(bow.word_ids, np.int64)
        known = (words >= 0) & (words < self.n_words)
        words_in, q = words[known], np.asarray(bow.weights, np.float64)[known]
        scores, common = bow_index_scores(*self._main, words_in, q, n_slots)
        if self._pending:
            if self._pending_index is None:
                slots = np.array(self._pending, np.int32)
                self._pending_index = self._index([self._bows[self._slot_ids[i]] for i in slots], slots)
            more, more_common = bow_index_scores(*self._pending_index, words_in, q, n_slots)
            scores += more
            common += more_common
        scores[~self._alive] = 0.0
        common[~self._alive] = 0
        return scores, common

    def query(
        self, bow: BowVector, top_k: int = 10, *, exclude: Iterable[int] = (), min_score: float = 0.0
    ) -> list[DatabaseHit]:
        """The ``top_k`` keyframes scoring highest against ``bow`` (score > 0 and >= ``min_score``),
        best first (ties: the lower keyframe id), skipping the ids in ``exclude``."""
        scores, common = self._score_all(bow)
        for kf in exclude:
            if kf in self._slot_of:
                scores[self._slot_of[kf]] = 0.0
        keep = np.flatnonzero((scores > 0) & (scores >= min_score))
        ids = self._slot_id_array[keep]
        order = np.lexsort((ids, -scores[keep]))[: max(int(top_k), 0)]
        return [
            DatabaseHit(int(ids[i]), float(scores[keep[i]]), int(common[keep[i]]), float(scores[keep[i]]))
            for i in order
        ]

    def loop_candidates(
        self,
        keyframe_id: int,
        covisibility: Covisibility,
        *,
        connected: Iterable[int] | None = None,
        settings: CandidateConfig | None = None,
    ) -> list[DatabaseHit]:
        """Loop candidates of a keyframe in the database (ORB-SLAM2's loop detection).

        Args:
            keyframe_id: the query keyframe (stored in the database).
            covisibility: a keyframe's best covisible keyframes, strongest first.
            connected: the keyframes that count as the query's neighbours (excluded, and the
                lowest score among them is the minimum score); default ``covisibility(keyframe_id)``.
            settings: the candidate filters.

        Returns:
            The best keyframe of each retained covisibility group, best group first.
        """
        bow = self.bow(keyframe_id)
        neighbours = set((covisibility(keyframe_id) or ()) if connected is None else connected) - {
            keyframe_id
        }
        neighbour_scores = [bow_score(bow, self._bows[k]) for k in neighbours if k in self._bows]
        min_score = min(neighbour_scores) if neighbour_scores else 0.0
        return self._candidates(
            bow, covisibility, neighbours | {keyframe_id}, min_score, settings or CandidateConfig()
        )

    def relocalization_candidates(
        self, bow: BowVector, covisibility: Covisibility, *, settings: CandidateConfig | None = None
    ) -> list[DatabaseHit]:
        """Keyframes that may show the place a lost frame's ``bow`` shows (ORB-SLAM2's relocalisation
        search), best covisibility group first."""
        return self._candidates(bow, covisibility, set(), 0.0, settings or CandidateConfig())

    def _candidates(
        self,
        bow: BowVector,
        covisibility: Covisibility,
        excluded: set[int],
        min_score: float,
        settings: CandidateConfig,
    ) -> list[DatabaseHit]:
        scores, common = self._score_all(bow)
        for kf in excluded:
            if kf in self._slot_of:
                common[self._slot_of[kf]] = 0
        if common.size == 0 or common.max() == 0:
            return []
        min_common = settings.min_common_ratio * common.max()
        sharing = {self._slot_ids[s]: s for s in np.flatnonzero(common > min_common)}
        best: dict[int, tuple[float, int]] = {}  # group's best keyframe -> (group score, ...)
        for kf, slot in sharing.items():
            if scores[slot] < min_score:
                continue
            group_score, best_kf, best_score = float(scores[slot]), kf, float(scores[slot])
            for other in list(covisibility(kf) or ())[: settings.group_size]:
                s = sharing.get(other)
                if s is None or other == kf:
                    continue
                group_score += float(scores[s])
                if scores[s] > best_score:
                    best_kf, best_score = other, float(scores[s])
            if best_kf not in best or group_score > best[best_kf][0]:
                best[best_kf] = (group_score, sharing[best_kf])
        if not best:
            return []
        top = max(g for g, _ in best.values())
        hits = [
            DatabaseHit(kf, float(scores[slot]), int(common[slot]), g)
            for kf, (g, slot) in best.items()
            if g > settings.group_ratio * top or g == top
        ]
        return sorted(hits, key=lambda h: (-h.group_score, h.keyframe_id))
