"""Covisibility consistency of loop candidates across consecutive keyframes (ORB-SLAM2).

A loop candidate of one keyframe is accepted only when loop candidates of the keyframes before
it pointed at the same region: each candidate's group (itself and its covisible keyframes) is
compared with the groups kept from the previous query; a group that shares a keyframe with a
kept group continues its chain (length + 1), otherwise it starts a chain of length 0. A
candidate whose chain reaches ``consistent_detections`` is accepted. Chains are kept from one
query to the next only; a query without candidates clears them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence


class LoopConsistency:
    """The consistent groups between queries. Not thread-safe: one loop-closing thread owns it.

    Args:
        consistent_detections: chain length at which a candidate is accepted (ORB-SLAM2: 3).
    """

    def __init__(self, consistent_detections: int = 3) -> None:
        self.consistent_detections = int(consistent_detections)
        self._groups: list[tuple[frozenset[int], int]] = []

    def reset(self) -> None:
        """Forgets every chain (after a loop was closed, as ORB-SLAM2 does)."""
        self._groups = []

    def update(self, candidates: Sequence[int], group_of: Callable[[int], Iterable[int]]) -> list[int]:
        """Feeds the candidates of the next keyframe; returns those accepted, in input order.

        Args:
            candidates: keyframe ids the database proposed (``KeyframeDatabase.loop_candidates``).
            group_of: a keyframe's covisible keyframes (the candidate itself is added).
        """
        new_groups: list[tuple[frozenset[int], int]] = []
        continued = [False] * len(self._groups)
        accepted: list[int] = []
        for kf in candidates:
            group = frozenset(group_of(kf) or ()) | {kf}
            extended = False
            enough = False
            for i, (previous, length) in enumerate(self._groups):
                if group.isdisjoint(previous):
                    continue
                extended = True
                if not continued[i]:
                    new_groups.append((group, length + 1))
                    continued[i] = True
                enough |= length + 1 >= self.consistent_detections
            if enough and kf not in accepted:
                accepted.append(kf)
            if not extended:
                new_groups.append((group, 0))
        self._groups = new_groups
        return accepted
