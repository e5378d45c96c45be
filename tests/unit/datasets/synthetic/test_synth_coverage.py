"""What the camera sees: floor coverage (partial vs room) and point features (textureless vs room)."""

from __future__ import annotations

import cv2
import numpy as np
from tests.unit.datasets.synthetic.synth_helpers import manhattan, world_points

from mgslam.datasets import open_sequence
from mgslam.datasets.synthetic import read_labelled_mesh_ply
from mgslam.types import SEMANTIC_CLASSES

CELL_M = 0.1


def _cells(xy: np.ndarray) -> set[tuple[int, int]]:
    return set(map(tuple, np.floor(xy / CELL_M).astype(int)))


def measured_floor_seen_fraction(path) -> float:
    """Floor cells (10 cm) hit by a floor pixel of some frame / floor cells of the scene mesh."""
    manhattan_from_world = np.asarray(manhattan(path)["world_from_manhattan"]).T
    vertices, triangles, labels, _ = read_labelled_mesh_ply(path / "scene" / "mesh.ply")
    corners = vertices[triangles[labels == SEMANTIC_CLASSES["floor"]]] @ manhattan_from_world.T
    areas = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    rng = np.random.default_rng(0)
    pick = rng.choice(len(corners), 40000, p=areas / areas.sum())
    r1, r2 = np.sqrt(rng.random(40000))[:, None], rng.random(40000)[:, None]
    c = corners[pick]
    samples = (1 - r1) * c[:, 0] + r1 * (1 - r2) * c[:, 1] + r1 * r2 * c[:, 2]
    floor = _cells(samples[:, :2])
    seq = open_sequence(path)
    seen = set()
    for frame in seq:
        points, flat = world_points(frame, seq.camera, stride=2)
        on_floor = frame.semantics.reshape(-1)[flat] == SEMANTIC_CLASSES["floor"]
        seen |= _cells((points[on_floor] @ manhattan_from_world.T)[:, :2])
    return len(floor & seen) / len(floor)


def test_partial_preset_never_sees_a_large_part_of_the_floor(synth, clean_room):
    partial_path, partial_summary = synth(
        "partial", preset="partial", seed=0, frames=30, noise=False, heldout_views=1
    )
    room_path, room_summary = clean_room
    partial_seen = measured_floor_seen_fraction(partial_path)
    room_seen = measured_floor_seen_fraction(room_path)
    # Eye height, pitched 5-12 deg down from the middle of the room: the floor around the camera
    # and behind furniture stays unseen (44 % of the 10 cm cells here; the generator's estimate for
    # the full 640x480, 300-frame sequence is 49 % seen).
    assert 1 - partial_seen > 0.4
    assert room_seen > partial_seen + 0.1
    # The generator's own estimate (written to scene/stats.json) agrees with this measurement.
    assert abs(partial_summary.floor_seen_fraction - partial_seen) < 0.08
    assert abs(room_summary.floor_seen_fraction - room_seen) < 0.08


def _median_orb(path) -> float:
    orb = cv2.ORB_create(nfeatures=5000)
    seq = open_sequence(path)
    return float(np.median([len(orb.detect(cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY), None)) for f in seq]))


def test_textureless_preset_yields_far_fewer_orb_keypoints(synth):
    fields = {"seed": 0, "frames": 8, "width": 320, "height": 240, "noise": False, "heldout_views": 0}
    room, _ = synth("orb_room", preset="room", texture_size_px=512, **fields)
    plain, summary = synth("orb_textureless", preset="textureless", texture_size_px=512, **fields)
    assert _median_orb(plain) < 0.3 * _median_orb(room)
    assert summary.plain_pixel_fraction > 0.95
