"""Matching: Hamming twins, rotation histogram, precision/recall against ground-truth poses."""

import cv2
import feature_scenes as fs
import match_truth as mt
import numpy as np
import pytest

from mgslam.config.features import FeatureConfig, OrbConfig
from mgslam.datasets import open_sequence
from mgslam.features import (
    Extractor,
    FeatureInputError,
    Matches,
    PointFeatures,
    hamming,
    hamming_matrix,
    match_lines,
    match_points,
    search_lines_by_projection,
    search_points_by_projection,
)
from mgslam.features.matching import pairs_within_radius, rotation_consistent

# Frame pairs of icl_office_kt0 (frame gap 5 and 10) and the figures they must reach.
ICL_PAIRS = [(0, 5), (100, 110), (200, 210)]


def _to_world(points_in_cam: np.ndarray, world_from_cam: np.ndarray) -> np.ndarray:
    return points_in_cam.astype(np.float64) @ world_from_cam[:3, :3].T + world_from_cam[:3, 3]


def test_hamming_matches_opencv_norm(rng):
    a = rng.integers(0, 256, (50, 32), dtype=np.uint8)
    b = rng.integers(0, 256, (40, 32), dtype=np.uint8)
    m = hamming_matrix(a, b)
    assert m.shape == (50, 40) and m.dtype == np.int32
    for i, j in [(0, 0), (7, 39), (49, 13)]:
        assert m[i, j] == cv2.norm(a[i], b[j], cv2.NORM_HAMMING)
    np.testing.assert_array_equal(hamming(a[:40], b), np.diag(m[:40]))


def test_rotation_histogram_keeps_the_dominant_bins():
    rot = np.r_[
        np.full(100, 10.0), np.full(30, 22.0), np.full(12, 180.0), np.full(5, 270.0), np.full(4, 90.0)
    ]
    keep = rotation_consistent(np.zeros_like(rot), rot, 30)
    assert keep[:142].all()  # the three largest bins hold at least a tenth of the largest
    assert not keep[142:].any()  # the fourth and fifth bins are dropped
    assert rotation_consistent(np.zeros(3), np.ones(3), 0).all()


def test_pairs_within_radius_matches_brute_force(rng):
    q = rng.uniform(0, 100, (200, 2))
    r = rng.uniform(0, 100, (300, 2))
    radius = rng.uniform(1, 6, 200)
    qi, ri = pairs_within_radius(q, radius, r)
    d = np.linalg.norm(q[:, None] - r[None], axis=2)
    expect = set(zip(*np.nonzero(d <= radius[:, None]), strict=True))
    assert set(zip(qi.tolist(), ri.tolist(), strict=True)) == expect


def test_bad_descriptors_raise():
    with pytest.raises(FeatureInputError, match="N×32 uint8"):
        match_points(np.zeros((3, 16), np.uint8), np.zeros((3, 32), np.uint8))
    assert len(match_points(np.zeros((0, 32), np.uint8), np.zeros((3, 32), np.uint8))) == 0


@pytest.fixture
def icl_pairs(shared_sequence):
    seq = open_sequence(shared_sequence("icl_office_kt0"))
    config = FeatureConfig(orb=OrbConfig(n_features=2000))
    out = []
    with Extractor(config) as ex:
        for a, b in ICL_PAIRS:
            fa_, fb_ = seq[a], seq[b]
            out.append(
                (
                    (a, b),
                    ex.extract(fa_.rgb, fa_.depth, seq.camera),
                    ex.extract(fb_.rgb, fb_.depth, seq.camera),
                    fa_,
                    fb_,
                    seq.camera,
                )
            )
    return out


def test_icl_point_matching_precision_recall(icl_pairs):
    for (a, b), fa, fb, ra, rb, cam in icl_pairs:
        t = mt.b_from_a(ra.world_from_cam, rb.world_from_cam)
        m = match_points(
            fa.points.descriptors,
            fb.points.descriptors,
            angle_a_deg=fa.points.angle_deg,
            angle_b_deg=fb.points.angle_deg,
        )
        p, r, n = mt.point_precision_recall(m, fa, fb, rb.depth, t, cam)
        print(f"icl {a}-{b} descriptor matching: {len(m)} matches, precision {p:.3f}, recall {r:.3f}")
        assert n > 300 and p > 0.9 and r > 0.4


def test_icl_point_projection_search_precision_recall(icl_pairs, rng):
    for (a, b), fa, fb, ra, rb, cam in icl_pairs:
        t = mt.b_from_a(ra.world_from_cam, rb.world_from_cam)
        idx = np.flatnonzero(fa.points.has_depth)
        world = _to_world(fa.points.points_in_cam[idx], ra.world_from_cam)
        # Predicted pose = ground truth perturbed by ~1 cm / ~0.3 degrees.
        cam_from_world = np.linalg.inv(rb.world_from_cam)
        cam_from_world[:3, 3] += rng.normal(0, 0.006, 3)
        m = search_points_by_projection(
            fb.points,
            world,
            fa.points.descriptors[idx],
            cam_from_world,
            cam,
            radius_px=10.0,
            landmark_octave=fa.points.octave[idx],
            scale_factors=fb.point_scale_factors,
            landmark_angle_deg=fa.points.angle_deg[idx],
        )
        m = Matches(idx[m.index_a].astype(np.int32), m.index_b, m.distance)
        p, r, n = mt.point_precision_recall(m, fa, fb, rb.depth, t, cam)
        print(f"icl {a}-{b} projection search: {len(m)} matches, precision {p:.3f}, recall {r:.3f}")
        assert n > 300 and p > 0.93 and r > 0.45
        assert len(np.unique(m.index_b)) == len(m)


def test_icl_line_matching_precision(icl_pairs):
    for (a, b), fa, fb, ra, rb, cam in icl_pairs:
        t = mt.b_from_a(ra.world_from_cam, rb.world_from_cam)
        m = match_lines(fa.lines, fb.lines)
        correct, verifiable = mt.line_match_correct(m, fa, fb, t, cam)
        v = fa.lines.valid_3d
        world = np.concatenate(
            [
                _to_world(fa.lines.endpoints_in_cam[v, :3], ra.world_from_cam),
                _to_world(fa.lines.endpoints_in_cam[v, 3:], ra.world_from_cam),
            ],
            axis=1,
        )
        idx = np.flatnonzero(v)
        mp = search_lines_by_projection(
            fb.lines, world, fa.lines.descriptors[idx], np.linalg.inv(rb.world_from_cam), cam, 6.0
        )
        mp = Matches(idx[mp.index_a].astype(np.int32), mp.index_b, mp.distance)
        correct_p, verifiable_p = mt.line_match_correct(mp, fa, fb, t, cam)
        print(
            f"icl {a}-{b} lines: {len(fa.lines)}/{len(fb.lines)} segments; "
            f"descriptor matching {len(m)} matches precision {correct[verifiable].mean():.3f}; "
            f"projection search {len(mp)} matches precision {correct_p[verifiable_p].mean():.3f} "
            f"(recall {correct_p.sum() / max(v.sum(), 1):.3f} of 3D lines)"
        )
        assert verifiable.sum() >= 20 and correct[verifiable].mean() > 0.85
        assert verifiable_p.sum() >= 20 and correct_p[verifiable_p].mean() > 0.9


def test_synthetic_scene_matching_against_the_true_pose():
    scene = fs.office_scene()
    pose_a, pose_b = fs.look_pose(0.0), fs.look_pose(4.0, (0.1, -0.05, 0.15))
    with Extractor(FeatureConfig(orb=OrbConfig(n_features=1000))) as ex:
        fa = ex.extract(*fs.render(scene, pose_a), fs.CAMERA)
        _, depth_b = fs.render(scene, pose_b)
        fb = ex.extract(*fs.render(scene, pose_b), fs.CAMERA)
    t = mt.b_from_a(pose_a, pose_b)
    m = match_points(
        fa.points.descriptors,
        fb.points.descriptors,
        angle_a_deg=fa.points.angle_deg,
        angle_b_deg=fb.points.angle_deg,
    )
    p, r, n = mt.point_precision_recall(m, fa, fb, depth_b, t, fs.CAMERA)
    ml = match_lines(fa.lines, fb.lines)
    correct, verifiable = mt.line_match_correct(ml, fa, fb, t, fs.CAMERA)
    print(
        f"plane scene: points {len(m)} matches precision {p:.3f} recall {r:.3f}; "
        f"lines {len(ml)} matches precision {correct[verifiable].mean():.3f}"
    )
    assert n > 50 and p > 0.9
    assert verifiable.sum() >= 8 and correct[verifiable].mean() > 0.85


def test_projection_search_ignores_landmarks_behind_or_outside():
    desc = np.arange(64, dtype=np.uint8).reshape(2, 32)
    feats = PointFeatures(
        keypoints_px=np.array([[100, 100], [200, 200]], np.float32),
        octave=np.zeros(2, np.int32),
        response=np.ones(2, np.float32),
        angle_deg=np.zeros(2, np.float32),
        descriptors=desc,
        depth_m=np.ones(2, np.float32),
        points_in_cam=np.zeros((2, 3), np.float32),
    )
    cam = fs.CAMERA
    world = np.array(
        [[(100 - cam.cx) / cam.fx, (100 - cam.cy) / cam.fy, 1.0], [0.0, 0.0, -1.0], [50.0, 0.0, 1.0]]
    )
    m = search_points_by_projection(feats, world, np.stack([desc[0], desc[1], desc[1]]), np.eye(4), cam, 5.0)
    assert m.index_a.tolist() == [0] and m.index_b.tolist() == [0] and m.distance.tolist() == [0]
    with pytest.raises(FeatureInputError, match="landmarks"):
        search_points_by_projection(feats, world[:2], desc[:1], np.eye(4), cam, 5.0)


def test_no_descriptor_pair_passes_the_ratio_test_gives_no_matches(rng):
    # Every descriptor of b is equidistant from a's one descriptor: the ratio test rejects all.
    desc_a = np.zeros((1, 32), np.uint8)
    desc_b = np.zeros((3, 32), np.uint8)
    matches = match_points(desc_a, desc_b)
    assert len(matches.index_a) == 0 and len(matches.index_b) == 0
