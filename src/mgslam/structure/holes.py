"""Holes of a horizontal surface and the new flat Gaussians that fill them (paper Algorithm 2).

The surface's Gaussians (those within a band of its plane) are cleaned of outliers with DBSCAN
(scikit-learn; run on 2 cm voxels weighted by their counts, so it stays fast on 10⁵ Gaussians).
The plane is then sampled on a 2D grid over the boundary; the density at a grid point ``p`` is
the paper's ``ν(p) = Σ α_i exp(-½ dᵀ Σ_i⁻¹ d)`` with each Gaussian's 2D in-plane covariance and
``d = p - μ_i`` on the plane, summed over the 16 nearest Gaussians (``density = "sum"``), or
its nearest-Gaussian approximation ``ν*`` (the largest single term, ``"nearest"``). Grid points
below ``T_density`` are holes; each gets one flat Gaussian on the plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from sklearn.cluster import DBSCAN

N_NEAREST = 16
VOXEL_M = 0.02


def dbscan_inliers(points_m: np.ndarray, eps_m: float, min_samples: int) -> np.ndarray:
    """N bool: the points DBSCAN keeps (not noise), clustering ``VOXEL_M`` voxels weighted by count."""
    if len(points_m) == 0:
        return np.zeros(0, bool)
    keys, inverse, counts = np.unique(
        np.floor(points_m / VOXEL_M).astype(np.int64), axis=0, return_inverse=True, return_counts=True
    )
    centres = (keys + 0.5) * VOXEL_M
    labels = DBSCAN(eps=eps_m, min_samples=min_samples).fit(centres, sample_weight=counts).labels_
    return labels[inverse.reshape(-1)] >= 0


@dataclass(frozen=True)
class SurfaceGrid:
    """The density grid of one surface.

    Attributes:
        lo_m: 2-vector, the centre of cell (0, 0) minus half a spacing (Manhattan x, y).
        spacing_m: cell size.
        density: H×W density at the cell centres (row = y, column = x).
        holes: H×W bool, density below the threshold.
    """

    lo_m: np.ndarray
    spacing_m: float
    density: np.ndarray
    holes: np.ndarray

    def centres_m(self, mask: np.ndarray | None = None) -> np.ndarray:
        """K×2 cell centres (x, y) of the cells in ``mask`` (all cells when None), row-major order."""
        rows, cols = np.nonzero(np.ones(self.density.shape, bool) if mask is None else mask)
        return self.lo_m + (np.stack([cols, rows], axis=1) + 0.5) * self.spacing_m


def surface_density(
    xy_m: np.ndarray,
    cov_xy: np.ndarray,
    opacity: np.ndarray,
    lo_m: np.ndarray,
    hi_m: np.ndarray,
    spacing_m: float,
    threshold: float,
    mode: str = "sum",
) -> SurfaceGrid:
    """The density grid of Gaussians projected onto a plane.

    Args:
        xy_m: N×2 in-plane centres.
        cov_xy: N×2×2 in-plane covariances (m²).
        opacity: N opacities.
        lo_m, hi_m: the boundary rectangle.
        spacing_m: grid spacing; the grid covers ``[lo, hi]`` with whole cells centred on it.
        threshold: T_density.
        mode: ``sum`` (ν over the nearest Gaussians) or ``nearest`` (ν*).
    """
    extent = np.asarray(hi_m, float) - lo_m
    shape = np.maximum(np.ceil(extent / spacing_m - 1e-3).astype(int), 1)  # 1e-3: rounding slack
    # The cells overhang the rectangle by less than one spacing: centred on it, every cell centre
    # lies inside the boundary (nothing is placed beyond a wall).
    lo = np.asarray(lo_m, float) - 0.5 * (shape * spacing_m - extent)
    grid = SurfaceGrid(lo, spacing_m, np.zeros((shape[1], shape[0])), np.ones((1, 1), bool))
    centres = grid.centres_m()
    density = np.zeros(len(centres))
    if len(xy_m):
        k = min(N_NEAREST, len(xy_m))
        sigma_max = np.sqrt(np.linalg.eigvalsh(cov_xy).max())
        dist, idx = cKDTree(xy_m).query(centres, k=k, distance_upper_bound=4 * sigma_max + spacing_m)
        dist, idx = dist.reshape(len(centres), k), idx.reshape(len(centres), k)
        valid = np.isfinite(dist)
        safe = np.where(valid, idx, 0)
        inv = np.linalg.inv(cov_xy + 1e-12 * np.eye(2))[safe]
        d = centres[:, None, :] - xy_m[safe]
        mahal = np.einsum("nki,nkij,nkj->nk", d, inv, d)
        terms = np.where(valid, opacity[safe] * np.exp(-0.5 * mahal), 0.0)
        density = terms.sum(axis=1) if mode == "sum" else terms.max(axis=1)
    density = density.reshape(shape[1], shape[0])
    return SurfaceGrid(grid.lo_m, spacing_m, density, density < threshold)
