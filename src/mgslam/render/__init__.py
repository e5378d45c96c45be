"""L3: differentiable rendering of the Gaussian map (``render``, ``GaussianParams``, ``RenderOutput``)."""

from mgslam.render.gaussians import GaussianParams, RenderOutput, params_from_arrays
from mgslam.render.render import BACKENDS, gsplat_available, render, resolve_backend

__all__ = [
    "BACKENDS",
    "GaussianParams",
    "RenderOutput",
    "gsplat_available",
    "params_from_arrays",
    "render",
    "resolve_backend",
]
