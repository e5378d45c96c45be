"""Helpers shared by the evaluation tests."""

import numpy as np
import pytest


def _uncorrelated_offsets(positions, rng, rms_m):
    """Offsets with zero mean and zero cross-covariance with the positions, RMS norm ``rms_m``.

    For such offsets the Umeyama cross-covariance is the positions' own (symmetric) covariance, so
    the optimal alignment is the identity and the ATE equals the offsets' norms exactly.
    """
    basis = np.column_stack([np.ones(len(positions)), positions - positions.mean(axis=0)])
    raw = rng.normal(size=positions.shape)
    offsets = raw - basis @ np.linalg.lstsq(basis, raw, rcond=None)[0]
    return offsets * rms_m / np.sqrt(np.mean(np.sum(offsets**2, axis=1)))


@pytest.fixture
def uncorrelated_offsets():
    """``f(positions N×3, rng, rms_m) -> N×3`` offsets that no alignment can absorb (see above)."""
    return _uncorrelated_offsets
