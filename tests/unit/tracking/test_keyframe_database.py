"""Keyframe database: inverted-index scores against brute force, removal, ORB-SLAM2 candidate filters."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.config.loop import CandidateConfig
from mgslam.errors import TrackingError
from mgslam.features.vocabulary import BowVector, bow_score
from mgslam.tracking.keyframe_database import KeyframeDatabase

N_WORDS = 500


def _random_bow(rng, n=60, pool=None) -> BowVector:
    ids = np.unique(rng.choice(pool if pool is not None else N_WORDS, n))
    w = rng.random(ids.size) + 0.1
    return BowVector(ids.astype(np.int32), w / w.sum())


@pytest.mark.parametrize("merge_every", [1, 7, 1000])
def test_query_scores_equal_brute_force_and_removal_hides_keyframes(rng, merge_every):
    db = KeyframeDatabase(N_WORDS, merge_every=merge_every)
    bows = {kf: _random_bow(rng) for kf in range(0, 120, 2)}
    for kf, b in bows.items():
        db.add(kf, b)
    for kf in (4, 10, 50, 118):
        db.remove(kf)
        del bows[kf]
    db.add(10, bows.setdefault(10, _random_bow(rng)))  # re-added with another vector
    assert len(db) == len(bows) and 4 not in db and 10 in db
    for _ in range(5):
        q = _random_bow(rng)
        truth = sorted(
            ((bow_score(q, b), kf) for kf, b in bows.items() if bow_score(q, b) > 0),
            key=lambda t: (-t[0], t[1]),
        )
        hits = db.query(q, top_k=15)
        assert [h.keyframe_id for h in hits] == [kf for _, kf in truth[:15]]
        np.testing.assert_allclose([h.score for h in hits], [s for s, _ in truth[:15]], rtol=1e-12)
        for h in hits:
            assert h.common_words == np.intersect1d(q.word_ids, bows[h.keyframe_id].word_ids).size
        excluded = db.query(q, top_k=15, exclude=[hits[0].keyframe_id])
        assert hits[0].keyframe_id not in [h.keyframe_id for h in excluded]
    # the exact vector of a keyframe finds it first with score 1
    top = db.query(bows[20], top_k=1)[0]
    assert top.keyframe_id == 20 and top.score == pytest.approx(1.0)


def test_word_ids_outside_the_vocabulary_are_refused(rng):
    db = KeyframeDatabase(N_WORDS)
    with pytest.raises(TrackingError, match="another vocabulary"):
        db.add(1, BowVector(np.array([3, N_WORDS + 2], np.int32), np.array([0.5, 0.5])))
    with pytest.raises(TrackingError, match="not in the database"):
        db.bow(7)


def _place_bows(rng, n_places=6, per_place=4):
    """Keyframes in groups (places): a place's keyframes share most words with its prototype."""
    bows, place_of = {}, {}
    for p in range(n_places):
        pool = rng.choice(N_WORDS, 80, replace=False)
        for j in range(per_place):
            kf = p * 10 + j
            bows[kf] = _random_bow(rng, 60, pool)
            place_of[kf] = p
    return bows, place_of


def test_loop_candidates_skip_covisible_keyframes_and_keep_the_revisited_place(rng):
    bows, place_of = _place_bows(rng)
    db = KeyframeDatabase(N_WORDS, merge_every=5)
    for kf, b in bows.items():
        db.add(kf, b)
    # covisibility: keyframes of one place see each other, plus consecutive places overlap a little
    covis = {kf: [o for o in bows if place_of[o] == place_of[kf] and o != kf] for kf in bows}
    # keyframe 52 (place 5) revisits place 1: its vector is a copy of 11's with some noise
    revisit = bows[11]
    noisy = BowVector(revisit.word_ids, revisit.weights * (1 + 0.1 * rng.random(len(revisit))))
    noisy = BowVector(noisy.word_ids, noisy.weights / noisy.weights.sum())
    db.add(99, noisy)
    covis[99] = [50, 51]  # its covisible neighbours are in place 5
    bows[99] = noisy
    hits = db.loop_candidates(99, covis.get)
    assert hits and all(place_of[h.keyframe_id] == 1 for h in hits)
    assert hits[0].group_score >= hits[0].score
    # the minimum score comes from the neighbours: with a neighbour identical to the query, nothing passes
    db.add(98, noisy)
    assert db.loop_candidates(99, covis.get, connected=[98]) == []
    # relocalisation of the same vector (no exclusion) finds place 1 first
    reloc = db.relocalization_candidates(noisy, covis.get, settings=CandidateConfig(group_ratio=0.0))
    assert place_of.get(reloc[0].keyframe_id, 1) == 1
