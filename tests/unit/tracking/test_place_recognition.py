"""Place recognition on rendered synthetic frames with ground-truth poses (the shipped vocabulary).

The test frames (room preset, seed 0) are not among the vocabulary's training images (seeds
100-103). "Same place": camera centres < 0.5 m apart and viewing directions < 20° apart;
"different place": viewing directions > 60° apart.
"""

from __future__ import annotations

import numpy as np
import pytest
from place_views import path_views

from mgslam.config.tracking import TrackingConfig
from mgslam.features.orb import OrbExtractor
from mgslam.features.vocabulary import bow_score
from mgslam.features.vocabulary_file import default_vocabulary
from mgslam.tracking.keyframe_database import KeyframeDatabase


@pytest.fixture(scope="module")
def room_place_bows():
    greys, poses = path_views("room", 0, 48)
    vocab = default_vocabulary()
    extractor = OrbExtractor(TrackingConfig().features.orb)
    bows = [vocab.bow(extractor.extract(g).descriptors) for g in greys]
    centres, forward = poses[:, :3, 3], poses[:, :3, 2]
    dist_m = np.linalg.norm(centres[:, None] - centres[None], axis=2)
    angle_deg = np.degrees(np.arccos(np.clip(forward @ forward.T, -1, 1)))
    same = (dist_m < 0.5) & (angle_deg < 20) & ~np.eye(len(bows), dtype=bool)
    different = angle_deg > 60
    return bows, same, different


def test_the_same_place_from_two_poses_scores_above_different_places(room_place_bows):
    bows, same, different = room_place_bows
    scores = np.array([[bow_score(a, b) for b in bows] for a in bows])
    np.testing.assert_allclose(np.diag(scores), 1.0)
    np.testing.assert_allclose(scores, scores.T, atol=1e-12)
    queries = [i for i in range(len(bows)) if same[i].any() and different[i].any()]
    assert len(queries) >= 30
    for i in queries:
        assert scores[i][same[i]].max() > scores[i][different[i]].max()
    assert scores[same].mean() > 2.0 * scores[different].mean()


def test_database_finds_a_keyframe_of_the_same_place_first(room_place_bows):
    bows, same, _ = room_place_bows
    db = KeyframeDatabase(default_vocabulary().n_words)
    for kf in range(0, len(bows), 2):
        db.add(kf, bows[kf])
    for q in range(1, len(bows), 2):
        top = db.query(bows[q], 1)[0]
        assert same[q, top.keyframe_id], f"frame {q}: keyframe {top.keyframe_id} is another place"
    # removal: the best keyframe gone, the query falls back to another one of the same place or below
    q = 7
    first = db.query(bows[q], 1)[0]
    db.remove(first.keyframe_id)
    assert db.query(bows[q], 1)[0].keyframe_id != first.keyframe_id


def test_another_room_of_the_same_preset_scores_below_the_same_place(room_place_bows):
    """Seed 1 furnishes another room of the same preset: no frame of it should look like a revisit."""
    bows, same, _ = room_place_bows
    greys, _ = path_views("room", 1, 24)
    extractor = OrbExtractor(TrackingConfig().features.orb)
    other = [default_vocabulary().bow(extractor.extract(g).descriptors) for g in greys]
    cross = np.array([[bow_score(a, b) for b in other] for a in bows])
    for i in range(len(bows)):
        if same[i].any():
            assert max(bow_score(bows[i], bows[j]) for j in np.flatnonzero(same[i])) > cross[i].max()
