"""Loop correction on the essential graph (ORB-SLAM2's ``OptimizeEssentialGraph``, SE(3) for RGB-D).

The essential graph keeps the spanning tree (each keyframe to its parent), the edges of earlier
loops, and the covisibility edges of at least ``min_covisibility_weight`` shared landmarks; the
new loop adds the edge ``candidate -> query`` measured by its verified transform. Every other
edge measures the keyframes' relative pose *before* the correction, so the optimisation keeps the
map's local shape and spreads the loop's error along the graph (:func:`mgslam.ops.pose_graph`).

Before optimising, the query keyframe and its covisible group are moved rigidly onto the loop
(their relative poses kept), as ORB-SLAM2 corrects the current keyframe's neighbourhood first;
the candidate (and any keyframe given as fixed) holds the gauge. Landmarks follow their
reference keyframe rigidly (:func:`correct_points`).

All poses are ``world_from_cam`` 4×4 float64, keyed by keyframe id; this module holds no state
and needs nothing from the tracker: the caller passes the graph.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from mgslam.config.loop import PoseGraphConfig
from mgslam.errors import TrackingError
from mgslam.geometry import invert
from mgslam.ops.pose_graph import PoseGraphStats, optimize_pose_graph


@dataclass(frozen=True)
class LoopCorrection:
    """The result of :func:`close_loop`.

    Attributes:
        world_from_cam: ``{keyframe id: corrected 4×4 pose}`` of every keyframe of the graph
            (what ``PosesUpdated`` carries).
        edges: the E essential-graph edges ``(i, j)`` that were optimised, the loop edge last.
        stats: the pose-graph solver's statistics.
    """

    world_from_cam: dict[int, np.ndarray]
    edges: list[tuple[int, int]]
    stats: PoseGraphStats


def essential_graph_edges(
    parent_of: Mapping[int, int | None],
    covisibility_weight: Mapping[tuple[int, int], int],
    *,
    loop_edges: Iterable[tuple[int, int]] = (),
    min_covisibility_weight: int = 100,
) -> list[tuple[int, int]]:
    """The essential graph's edges, each once as ``(i, j)`` with ``i < j``, sorted.

    Args:
        parent_of: each keyframe's spanning-tree parent (None for the root).
        covisibility_weight: shared-landmark counts of keyframe pairs (either order).
        loop_edges: edges of loops closed earlier.
        min_covisibility_weight: covisibility edges with fewer shared landmarks are left out
            (ORB-SLAM2: 100).
    """
    edges: set[tuple[int, int]] = set()

    def add(a: int, b: int) -> None:
        if a != b and a in parent_of and b in parent_of:
            edges.add((min(a, b), max(a, b)))

    for kf, parent in parent_of.items():
        if parent is not None:
            add(kf, parent)
    for a, b in loop_edges:
        add(a, b)
    for (a, b), weight in covisibility_weight.items():
        if weight >= min_covisibility_weight:
            add(a, b)
    return sorted(edges)


def close_loop(
    world_from_cam: Mapping[int, np.ndarray],
    edges: Iterable[tuple[int, int]],
    query_id: int,
    candidate_id: int,
    candidate_from_query: np.ndarray,
    *,
    query_group: Iterable[int] = (),
    fixed: Iterable[int] = (),
    loop_information: float = 100.0,
    config: PoseGraphConfig | None = None,
) -> LoopCorrection:
    """Corrects every keyframe pose for a verified loop ``query -> candidate``.

    Args:
        world_from_cam: the keyframes' poses before the correction.
        edges: the essential graph (:func:`essential_graph_edges`), without the new loop edge.
        query_id, candidate_id: the keyframe that closed the loop and the one it recognised.
        candidate_from_query: the verified 4×4 transform of the query camera into the candidate's.
        query_group: the query's covisible keyframes, moved with it onto the loop before the
            optimisation.
        fixed: keyframes that must not move besides the candidate (e.g. the first keyframe).
        loop_information: weight of the loop edge relative to the others (identity information);
            a verified loop rests on many 3D-3D inliers, so it is trusted far more than one
            relative pose of the drifted map (with 1 it keeps about its share of the drift).
        config: pose-graph solver settings.

    Raises:
        TrackingError: an edge or id names a keyframe without a pose.
    """
    ids = sorted(world_from_cam)
    index = {kf: i for i, kf in enumerate(ids)}
    for kf in (query_id, candidate_id, *fixed):
        if kf not in index:
            raise TrackingError(f"loop correction: keyframe {kf} has no pose")
    old = np.stack([np.asarray(world_from_cam[kf], np.float64) for kf in ids])
    graph = [
        (a, b) for a, b in edges if (a, b) != (candidate_id, query_id) and (b, a) != (candidate_id, query_id)
    ]
    missing = [e for e in graph if e[0] not in index or e[1] not in index]
    if missing:
        raise TrackingError(f"loop correction: edge {missing[0]} joins a keyframe without a pose")
    z = [invert(old[index[a]]) @ old[index[b]] for a, b in graph]
    graph.append((candidate_id, query_id))
    z.append(np.asarray(candidate_from_query, np.float64))
    information = np.ones(len(graph))
    information[-1] = loop_information
    # The query's neighbourhood moves rigidly onto the loop first (a good start for LM).
    initial = old.copy()
    query_new = old[index[candidate_id]] @ z[-1]
    delta = query_new @ invert(old[index[query_id]])
    for kf in {query_id, *query_group} - {candidate_id, *fixed}:
        if kf in index:
            initial[index[kf]] = delta @ old[index[kf]]
    fixed_mask = np.zeros(len(ids), bool)
    fixed_mask[[index[kf] for kf in (candidate_id, *fixed)]] = True
    edge_index = np.array([(index[a], index[b]) for a, b in graph], np.int32)
    poses, stats = optimize_pose_graph(initial, fixed_mask, edge_index, np.stack(z), information, config)
    return LoopCorrection({kf: poses[i] for i, kf in enumerate(ids)}, graph, stats)


def correct_points(
    points_in_world: np.ndarray,
    reference_kf: np.ndarray,
    old_world_from_cam: Mapping[int, np.ndarray],
    new_world_from_cam: Mapping[int, np.ndarray],
) -> np.ndarray:
    """Moves N×3 landmarks rigidly with their reference keyframes (N int ids): ``new @ inv(old) @ x``.

    A landmark whose reference keyframe has no new pose stays where it is.
    """
    points = np.asarray(points_in_world, np.float64)
    out = points.copy()
    refs = np.asarray(reference_kf)
    for kf in np.unique(refs):
        if int(kf) not in new_world_from_cam or int(kf) not in old_world_from_cam:
            continue
        delta = np.asarray(new_world_from_cam[int(kf)]) @ invert(np.asarray(old_world_from_cam[int(kf)]))
        rows = refs == kf
        out[rows] = points[rows] @ delta[:3, :3].T + delta[:3, 3]
    return out
