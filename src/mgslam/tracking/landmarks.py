"""Growable structure-of-arrays tables of point and line landmarks.

A landmark id is its row; rows are never reused (a culled landmark stays, ``alive`` False), so ids
held by frames and keyframes stay valid. Observations (keyframe id → feature index) live in one
dict per landmark. The owner (:class:`~mgslam.tracking.map.Map`) serialises writers with its lock.
"""

from __future__ import annotations

import numpy as np


class LandmarkTable:
    """Landmarks with ``dim``-vector world geometry (3: point, 6: line endpoints P, Q).

    Attributes (first ``len(self)`` rows valid):
        geometry: C×dim float64 world coordinates, metres.
        descriptors: C×32 uint8 representative descriptor.
        alive: C bool.
        first_kf: C int64 id of the keyframe that created the landmark.
        n_visible, n_found: C int64 frames the landmark projected into / was matched as an inlier.
        max_distance_m: C float64 scale-invariance distance (reference depth × scale^octave).
        normal: C×3 float64 unit viewing direction (world, from the creating camera to the landmark).
        n_obs: C int64 number of observing keyframes (kept equal to the dict sizes by
            :meth:`link`, :meth:`unlink` and :meth:`kill`; write observations only through them).
        observations: one ``{kf_id: feature_index}`` dict per landmark.
    """

    def __init__(self, dim: int, capacity: int = 4096) -> None:
        self.dim = dim
        self._n = 0
        self.geometry = np.zeros((capacity, dim))
        self.descriptors = np.zeros((capacity, 32), np.uint8)
        self.alive = np.zeros(capacity, bool)
        self.first_kf = np.zeros(capacity, np.int64)
        self.n_visible = np.zeros(capacity, np.int64)
        self.n_found = np.zeros(capacity, np.int64)
        self.max_distance_m = np.zeros(capacity)
        self.normal = np.zeros((capacity, 3))
        self.n_obs = np.zeros(capacity, np.int64)
        self.observations: list[dict[int, int]] = []

    def __len__(self) -> int:
        return self._n

    def _grow(self, needed: int) -> None:
        capacity = self.geometry.shape[0]
        if needed <= capacity:
            return
        new_cap = max(needed, 2 * capacity)
        for name in (
            "geometry",
            "descriptors",
            "alive",
            "first_kf",
            "n_visible",
            "n_found",
            "max_distance_m",
            "normal",
            "n_obs",
        ):
            old = getattr(self, name)
            new = np.zeros((new_cap, *old.shape[1:]), old.dtype)
            new[: self._n] = old[: self._n]
            setattr(self, name, new)

    def add(
        self,
        geometry: np.ndarray,
        descriptors: np.ndarray,
        kf_id: int,
        feature_index: np.ndarray,
        max_distance_m: np.ndarray,
        normal: np.ndarray,
    ) -> np.ndarray:
        """Appends K landmarks first observed by keyframe ``kf_id``; returns their K int64 ids."""
        k = int(geometry.shape[0])
        self._grow(self._n + k)
        ids = np.arange(self._n, self._n + k, dtype=np.int64)
        self.geometry[ids] = geometry
        self.descriptors[ids] = descriptors
        self.alive[ids] = True
        self.first_kf[ids] = kf_id
        self.n_visible[ids] = 1
        self.n_found[ids] = 1
        self.max_distance_m[ids] = max_distance_m
        self.normal[ids] = normal
        self.n_obs[ids] = 1
        self.observations.extend({kf_id: int(i)} for i in feature_index)
        self._n += k
        return ids

    def restore(self, arrays: dict[str, np.ndarray], observations: np.ndarray) -> None:
        """Replaces the (empty) table's rows with saved ones: ``arrays`` holds C rows of each
        per-landmark array named in the class docstring but ``n_obs``; ``observations`` is K×3
        int ``(landmark, keyframe, feature index)``."""
        n = len(arrays["geometry"])
        self._n = 0
        self._grow(n)
        for name, values in arrays.items():
            getattr(self, name)[:n] = values
        self.n_obs[:n] = 0
        self.observations = [{} for _ in range(n)]
        self._n = n
        for lm, kf, index in np.asarray(observations, np.int64).reshape(-1, 3):
            self.link(int(lm), int(kf), int(index))

    def link(self, lm_id: int, kf_id: int, feature_index: int) -> None:
        """Records that keyframe ``kf_id`` observes the landmark with feature ``feature_index``."""
        obs = self.observations[lm_id]
        if kf_id not in obs:
            self.n_obs[lm_id] += 1
        obs[kf_id] = int(feature_index)

    def unlink(self, lm_id: int, kf_id: int) -> int | None:
        """Removes keyframe ``kf_id``'s observation; returns its feature index (None if absent)."""
        index = self.observations[lm_id].pop(kf_id, None)
        if index is not None:
            self.n_obs[lm_id] -= 1
        return index

    def alive_ids(self) -> np.ndarray:
        return np.flatnonzero(self.alive[: self._n])

    def kill(self, lm_id: int) -> dict[int, int]:
        """Marks a landmark dead; returns (and clears) its observations for the caller to unlink."""
        self.alive[lm_id] = False
        obs = self.observations[lm_id]
        self.observations[lm_id] = {}
        self.n_obs[lm_id] = 0
        return obs

    def found_ratio(self, ids: np.ndarray) -> np.ndarray:
        return self.n_found[ids] / np.maximum(self.n_visible[ids], 1)
