"""The mesh stage of ``mgslam run``: mesh.ply from the finished (completed) map; a failure is a warning."""

from __future__ import annotations

import logging

from mgslam.config.slam import SlamConfig
from mgslam.io.run_dir import RunDirectory
from mgslam.mesh import MeshResult, build_meshes
from mgslam.types import Camera

logger = logging.getLogger(__name__)


def run_mesh_stage(run_dir: RunDirectory, camera: Camera, config: SlamConfig) -> dict[str, MeshResult]:
    """Builds the run's meshes (``config.mesh``) and records them in metrics.json under ``mesh``.

    Does nothing when the stage is disabled or the run has no map. Any error is logged as a warning
    and recorded as ``mesh.error``; the run's other outputs are left as they are.
    """
    if not config.mesh.enabled or not run_dir.map_ply.is_file():
        return {}
    try:
        results = build_meshes(
            run_dir.root, camera, config.mesh, background=config.mapping.background, seed=config.seed
        )
    except Exception as exc:  # the stage must never lose the run's other outputs
        logger.warning("mesh stage failed, no mesh.ply (the other outputs are intact): %s", exc)
        logger.debug("mesh stage failure", exc_info=True)
        run_dir.write_run_metrics({"mesh": {"error": str(exc)}})
        return {}
    run_dir.write_run_metrics({"mesh": {method: result.to_dict() for method, result in results.items()}})
    return results
