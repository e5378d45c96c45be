"""Covisibility consistency: a loop is accepted after consecutive detections of the same region."""

from __future__ import annotations

from mgslam.tracking.loop_consistency import LoopConsistency

# two regions of the map: keyframes 0-9 see each other in a chain, as do 20-29
GRAPH = {k: [j for j in (k - 1, k + 1) if 0 <= j <= 9] for k in range(10)}
GRAPH |= {k: [j for j in (k - 1, k + 1) if 20 <= j <= 29] for k in range(20, 30)}


def test_three_consecutive_detections_of_one_region_accept_the_candidate():
    c = LoopConsistency(3)
    assert c.update([3], GRAPH.get) == []  # chain length 0
    assert c.update([4], GRAPH.get) == []  # 1: shares keyframes 3 and 4
    assert c.update([5, 25], GRAPH.get) == []  # 2 for region A, 0 for region B
    assert c.update([6], GRAPH.get) == [6]  # 3
    assert c.update([7], GRAPH.get) == [7]  # the chain goes on


def test_a_jump_to_another_region_or_a_gap_restarts_the_chain():
    c = LoopConsistency(3)
    c.update([3], GRAPH.get)
    c.update([4], GRAPH.get)
    assert c.update([24], GRAPH.get) == []  # region B: a new chain
    assert c.update([5], GRAPH.get) == []  # region A again, but its chain was dropped
    c.update([6], GRAPH.get)
    assert c.update([], GRAPH.get) == []  # no candidate clears the chains
    assert c.update([7], GRAPH.get) == []
    c.reset()
    assert c.update([8], GRAPH.get) == []


def test_with_consistent_detections_one_the_second_detection_is_accepted():
    c = LoopConsistency(1)
    assert c.update([3], GRAPH.get) == []
    assert c.update([4], GRAPH.get) == [4]
