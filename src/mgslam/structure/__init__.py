"""L5: Manhattan calibration and structure completion of a Gaussian map (paper §III-C).

``complete_structure(gaussians, lines, world_from_cam, config)`` calibrates the Manhattan frame from
3D lines (Algorithm 1), finds the floor, ceiling and walls (semantic labels or geometry), bounds the
room, detects holes on the floor and ceiling from the Gaussian density and fills them with new flat
Gaussians whose colours come from the observed surface (Algorithm 2).
"""

from mgslam.structure.completion import CompletionResult, StructureError, complete_structure

__all__ = ["CompletionResult", "StructureError", "complete_structure"]
